"""The session of a robot that perceives the PwD through noisy classifiers, as a model of
pairs (true state, perceived state) compiled by the one compiler.

Semantics (docs/reference/perception.md says the same):

* the PwD moves as the model says, from its true state; after each prompt the robot perceives
  a state o' with probability ``perception.matrix[s', o']``;
* rewards follow the true state (what the PwD lives through);
* the bad-moment run, the forced choice and the strategy's input follow the perceived state;
* the PwD's answer to the choice is heard right, and its probabilities are those of the true
  state; after ``continue`` the robot keeps its last perception;
* the start, and a change of trigger, put the PwD in a state the robot knows (it perceives the
  true state).

All of it is one :class:`~rtplan.model.PwdModel` over the pairs p = (s, o) (:func:`paired_model`),
whose rule ``bad`` reads the perceived half and everything else the true half; its compiled
form is the product chain of the true and perceived sessions, exact for any strategy. The
robot observes, in each augmented pair state (p, k, m), the augmented state (o, k, m) of the
model itself: :class:`PerceivedSession` maps strategies on the model to the product.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from types import MappingProxyType

import numpy as np

from ..model import Factor, PwdModel, Space, State
from ..model.kinds import whole_space
from ..model.perception import Perception, exact_perception
from ..pwd.forms import EpisodicModel, augmented_index, compile_episodic

PERCEIVED = "perceived_"        # the prefix of the perceived factors' names


@dataclass(frozen=True, eq=False)
class Pairs:
    """The pair states of a model: pair p is (true state ``true[p]``, perceived state
    ``seen[p]``), both indices into the model's states; kind by kind, then true, then
    perceived."""

    true: np.ndarray
    seen: np.ndarray
    space: Space
    base: Space

    @property
    def n(self) -> int:
        return self.true.size


def pairs_of(model: PwdModel) -> Pairs:
    """The pair states of ``model`` (within a trigger kind: the kind is known)."""
    kinds = model.kinds
    base = model.factor_space
    n = base.n_states
    true_b, seen_b = np.divmod(np.arange(n * n), n)
    seen_factors = tuple(Factor(PERCEIVED + f.name, f.levels) for f in base.factors)
    taken = {f.name for f in base.factors}
    clash = [f.name for f in seen_factors if f.name in taken]
    if clash:
        raise ValueError(f"factor {clash[0]!r}: names starting {PERCEIVED!r} are the "
                         "perceived factors of a model with perception")
    levels = base.levels
    pair_base = Space((*base.factors, *seen_factors), tuple(
        State(f"{base.names[s]}-{base.names[o]}", (*levels[s], *levels[o]))
        for s, o in zip(true_b, seen_b, strict=True)))
    J = 1 if kinds is None else kinds.n_kinds
    offset = np.repeat(np.arange(J) * n, n * n)
    space = pair_base if kinds is None else whole_space(pair_base, kinds.names)
    return Pairs(true=offset + np.tile(true_b, J), seen=offset + np.tile(seen_b, J),
                 space=space, base=pair_base)


def perception_of(model: PwdModel, perception: Perception | None) -> Perception:
    """``perception``, else the model's own, else exact perception."""
    return perception or model.perception or exact_perception(model.factor_space)


def paired_model(model: PwdModel, perception: Perception | None = None) -> PwdModel:
    """The model over (true, perceived) pairs whose compiled form is the session of a robot
    that perceives through ``perception`` (default: the model's; none is exact).

    Raises
    ------
    ValueError
        For a perception matrix of the wrong size, or a factor name that clashes with the
        perceived factors'.
    """
    kinds = model.kinds
    base = model.factor_space
    C = perception_of(model, perception).matrix
    if C.shape != (base.n_states,) * 2:
        raise ValueError(f"the perception matrix is {C.shape}, the model has "
                         f"{base.n_states} states (without the trigger kind)")
    pairs = pairs_of(model)
    n = base.n_states
    t, o = pairs.true, pairs.seen
    # P((s', o') | (s, o), a) = P(s' | s, a) C(o' | s'): the PwD moves, then the robot looks
    seen_given_true = C[t % n, o % n] * (t // n == o // n)             # over pair p'
    transitions = model.transitions[:, t[:, None], t[None, :]] * seen_given_true[None, None, :]
    terms = model.reward_terms
    reward_terms = terms.replaced(tables={name: table[:, t] for name, table in
                                          terms.tables.items()})
    rules = {name: mask[t] for name, mask in model.rules.items()}
    rules["bad"] = model.rules["bad"][o]
    diagonal = np.flatnonzero(t == o)                      # the pairs the robot knows
    known = np.empty(model.n_states, dtype=np.int64)
    known[t[diagonal]] = diagonal                          # model state -> its known pair
    paired_kinds = None if kinds is None else replace(
        kinds, base=pairs.base, change_to=known[kinds.change_to])
    for a in (transitions, *rules.values()):
        a.setflags(write=False)
    clinician = None if model.clinician is None else model.clinician[o]
    return replace(
        model, name=f"{model.name} (perceived)", space=pairs.space,
        initial=int(known[model.initial]), transitions=transitions,
        choice=model.choice[t], reward_terms=reward_terms, rules=MappingProxyType(rules),
        change_to=int(known[model.change_to]), clinician=clinician, kinds=paired_kinds,
        family=None, knobs=MappingProxyType({}), posterior=None, perception=None)


@dataclass(frozen=True, eq=False)
class PerceivedSession:
    """A model's session as the robot sees it (``seen``: the model compiled as is) and as it
    runs under noisy perception (``product``: the paired model compiled; the model itself
    where the perception is exact).

    Attributes
    ----------
    seen : EpisodicModel
        The model itself: its augmented states (o, k, m) are what the robot observes.
    product : EpisodicModel
        The product chain over ((s, o), k, m).
    observation : ndarray of int, shape (product.n_states,)
        Per product state, the state of ``seen`` the robot observes.
    perception : Perception
    """

    seen: EpisodicModel
    product: EpisodicModel
    observation: np.ndarray
    perception: Perception

    def product_rows(self, rows: np.ndarray) -> np.ndarray:
        """A strategy on ``seen`` (chosen rows, shape (n_seen,) or (horizon, n_seen), or row
        weights) as the strategy on the product that takes, in every state, the row the
        robot's observation takes (its position among the state's rows)."""
        rows = np.asarray(rows)
        if rows.dtype.kind == "f":      # row weights (a randomised strategy): the same per row
            prod = self.product.mdp
            position = np.arange(prod.n_rows) - prod.row_start[prod.row_state]
            return rows[self.seen.mdp.row_start[self.observation[prod.row_state]] + position]
        position = rows - self.seen.mdp.row_start[:-1]     # among the observed state's rows
        # C order, as the model's own strategies: the sums then run in the same order
        return np.ascontiguousarray(self.product.mdp.row_start[:-1]
                                    + position[..., self.observation])


def observation_of(product: EpisodicModel, seen: EpisodicModel, pairs: Pairs) -> np.ndarray:
    """Per state of ``product`` (the paired model compiled), the state of ``seen`` whose
    (perceived state, k, m) it shows the robot."""
    obs = np.empty(product.n_states, dtype=np.int64)
    live = (product.pwd >= 0) & (product.k <= product.choice_after)
    perceived = pairs.seen[product.pwd[live]]
    obs[live] = augmented_index(perceived, product.k[live], product.m[live], seen.model.n_states,
                                seen.choice_after)
    obs[product.stopped], obs[product.ended] = seen.stopped, seen.ended
    if product.opening is not None:
        assert seen.opening is not None
        obs[product.opening.state] = seen.opening.state
    return obs


def perceived_session(model: PwdModel, perception: Perception | None = None,
                      reward_set: str | None = None) -> PerceivedSession:
    """:class:`PerceivedSession` of ``model`` under ``perception`` (default: the model's).
    Perception that is exact is the model itself (its numbers bit for bit)."""
    perception = perception_of(model, perception)
    seen = compile_episodic(model, reward_set)
    if perception.exact:
        return PerceivedSession(seen=seen, product=seen, observation=np.arange(seen.n_states),
                                perception=perception)
    product = compile_episodic(paired_model(model, perception), reward_set)
    return PerceivedSession(seen=seen, product=product,
                            observation=observation_of(product, seen, pairs_of(model)),
                            perception=perception)
