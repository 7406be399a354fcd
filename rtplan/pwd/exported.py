"""A compiled PwD model as an explicit model for outside checkers (:mod:`rtplan.mdp.io`): the
episodic form unrolled (the reachable (round, state) pairs, ``stopped``, ``ended``), or the
stationary form as it is, with every reward structure rtplan knows:

* each reward set of the model (``R1``, ``R2``, ...): the expected reward of each choice;
* ``rounds``: 1 for every robot action (every choice of a state that is not absorbing);
* ``rr``: the probability that a learnable action gets a relevant response;
* ``bad``: the probability that the next moment is a bad one.

Labels are the compiled model's (``stopped``, ``ended``, ``bad``, ``confused``, ``negative``,
``relevant``, ``forced``; ``reachable`` on the stationary form), choice labels its actions.
"""

from __future__ import annotations

import numpy as np

from ..mdp.explicit import ExplicitModel, RewardStructure
from ..model import PwdModel
from .forms import ABSORB, CompiledModel, EpisodicModel, compile_model

MEASURES = ("rounds", "rr", "bad")


def explicit_model(model: PwdModel, form: str = "episodic",
                   reward_set: str | None = None) -> ExplicitModel:
    """The explicit model of ``model`` in ``form``, with every reward structure (see the
    module docstring), or with ``reward_set`` as the only reward set; transitions and labels
    do not depend on the rewards."""
    # the chosen (or the model's default) set first: it is the nameless R=?'s
    first = model.reward_set(reward_set)
    sets = [first] if reward_set is not None else \
        [first, *(name for name in model.relevance_reward if name != first)]
    base = compile_model(model, sets[0], form)
    mdp, rows = _explicit(base)
    rewards = {}
    for name in sets:
        aug = base if name == base.reward_set else compile_model(model, name, form)
        rewards[name] = RewardStructure(choice=aug.mdp.reward[rows])
    measures = base.row_measures
    rewards["rounds"] = RewardStructure(
        choice=(base.mdp.row_action[rows] != ABSORB).astype(float))
    rewards["rr"] = RewardStructure(choice=measures["rr"][rows])
    rewards["bad"] = RewardStructure(choice=measures["bad"][rows])
    return ExplicitModel(mdp=mdp, rewards=rewards, kind="mdp",
                         source=f"{model.source} ({form} form)", default=sets[0])


def _explicit(aug: CompiledModel):
    """The explicit MDP of a compiled form and, per row, the compiled row it copies."""
    if isinstance(aug, EpisodicModel):
        return aug.unroll_with_rows()
    return aug.mdp, np.arange(aug.mdp.n_rows)
