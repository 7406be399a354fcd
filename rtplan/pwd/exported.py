"""A compiled PwD model as an explicit model for outside checkers (:mod:`rtplan.mdp.io`): the
episodic form unrolled (the reachable (round, state) pairs, ``stopped``, ``ended``), or the
stationary form as it is, with every reward structure of :mod:`rtplan.pwd.structures` (each
reward set and its components, ``rounds``, the good-moment count, ``bad``).

Labels are the compiled model's: ``stopped``, ``ended``, the model's rules (``bad`` among them),
``<factor>_<level>`` for every level, ``forced``; ``reachable`` on the stationary form. Choice
labels are the actions.
"""

from __future__ import annotations

import numpy as np

from ..mdp.explicit import ExplicitModel, RewardStructure
from ..model import PwdModel
from .forms import CompiledModel, EpisodicModel, compile_model
from .structures import structure, structure_names


def explicit_model(model: PwdModel, form: str = "episodic",
                   reward_set: str | None = None) -> ExplicitModel:
    """The explicit model of ``model`` in ``form``, with every reward structure (see the
    module docstring), or with ``reward_set`` as the only reward set (and its components);
    transitions and labels do not depend on the rewards."""
    names = structure_names(model, reward_set)
    base = compile_model(model, names[0], form)     # the first set is the nameless R=?'s
    mdp, rows = _explicit(base)
    rewards = {name: RewardStructure(choice=structure(base, name)[rows]) for name in names}
    return ExplicitModel(mdp=mdp, rewards=rewards, kind="mdp",
                         source=f"{model.source} ({form} form)", default=names[0])


def _explicit(aug: CompiledModel):
    """The explicit MDP of a compiled form and, per row, the compiled row it copies."""
    if isinstance(aug, EpisodicModel):
        return aug.unroll_with_rows()
    return aug.mdp, np.arange(aug.mdp.n_rows)
