"""The reward structures of a compiled PwD model, one namespace for checking and exporting.

Per row of a compiled form, by name:

* each reward set of the model (``R1``, ``R2``, ...): the row's expected reward;
* each component of a set's reward (:meth:`~rtplan.model.PwdModel.reward_components`: a
  per-level factor term such as ``emotion``, a per-action term ``<set>_<factor>``, an explicit
  table ``<set>_table``), compiled as a reward of its own (no stop reward), so that the
  components of a set plus ``stop_reward`` at the stop rows sum to the set;
* ``rounds``: 1 for every robot action (every row of a state that is not absorbing);
* the good-moment count (``good``; ``rr`` in the paper's model, a relevant response): the
  probability that a learnable action leads to a state of the model's ``good_rule``;
* ``bad``: the probability that the next moment is a bad one.
"""

from __future__ import annotations

import dataclasses
from types import MappingProxyType

import numpy as np

from ..model import PwdModel
from ..model.rewards import RewardTerms
from .forms import ABSORB, CompiledModel, compile_model


def structure_names(model: PwdModel, reward_set: str | None = None) -> tuple[str, ...]:
    """Every structure of ``model`` (or, with ``reward_set``, of that set only), the default
    set first."""
    first = model.reward_set(reward_set)
    sets = [first] if reward_set is not None else \
        [first, *(name for name in model.reward_sets if name != first)]
    components = [c for name in sets for c in model.reward_components(name)]
    return (*sets, *dict.fromkeys(components), "rounds", model.good_measure, "bad")


def structure(aug: CompiledModel, name: str) -> np.ndarray:
    """The structure ``name`` per row of the compiled model ``aug``.

    Raises ``KeyError`` for a name that is no structure of the model."""
    model = aug.model
    if name == "rounds":
        return (aug.mdp.row_action != ABSORB).astype(float)
    if name == model.good_measure:
        return aug.row_measures["good"]
    if name == "bad":
        return aug.row_measures["bad"]
    if name == aug.reward_set:
        return aug.mdp.reward
    if name in model.reward_sets:
        return compile_model(model, name, aug.form).mdp.reward
    for reward_set in model.reward_sets:
        components = model.reward_components(reward_set)
        if name in components:
            return compile_model(_component_model(model, name, components[name]), name,
                                 aug.form).mdp.reward
    raise KeyError(name)


def _component_model(model: PwdModel, name: str, table: np.ndarray) -> PwdModel:
    """``model`` whose only reward is one component (stopping earns nothing)."""
    table = np.array(table)
    table.setflags(write=False)
    terms = RewardTerms(per_level=MappingProxyType({}), per_action=MappingProxyType({}),
                        tables=MappingProxyType({name: table}), sets=(name,))
    return dataclasses.replace(model, reward_terms=terms, default_reward=name, stop_reward=0.0)
