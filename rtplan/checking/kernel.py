"""Properties on the episodic form checked on its per-round kernel, without unrolling it.

The unrolled MDP (what :mod:`rtplan.pwd.exported` writes and Storm checks) has a state for each
(round t, kernel state x) a session reaches, and sends every round-T successor to ``ended``.
Backward induction over the rounds of the kernel computes the same values at once for every
(t, x), reached or not, at the cost of the kernel's rows per round instead of the unrolled
model's: a property on the bundled model costs a few milliseconds. The semantics is exactly
the unrolled one (a test compares the two on random models, every property form):

* ``P [ψ U<=k φ]``: ``V_t(x) = 1`` where φ holds, 0 where neither ψ nor φ does, else
  ``opt_r P_r V_{t+1}``, over rounds ``t < H = min(k, T)``; at H, ``[φ]`` when k < T, and
  otherwise what the session's end is worth (``[φ(ended)]`` for a live state, ``[φ(stopped)]``
  for ``stopped``). ``G`` and ``X`` as in :mod:`rtplan.mdp.props.check`.
* ``R [C<=k]`` and ``R [Cdiscount=g]``: rewards summed over ``min(k, T)`` rounds, or
  discounted over T (after the session nothing is earned).
* ``R [F φ]``: infinite where φ may be missed (a Boolean backward induction of "every path
  reaches φ" for max, "some strategy makes every path reach φ" for min), elsewhere the
  reward until φ, over the rows that keep φ sure.

The other forms (nested queries, ``S``/``LRA``, ``I=k``, ``C``, ``filter``) are checked on the
unrolled form itself (:meth:`KernelModel.unrolled`) by the engine's checker.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from ..mdp.explicit import ExplicitModel, RewardStructure
from ..mdp.props.ast import (
    Const,
    Cumulative,
    Discounted,
    Filter,
    Globally,
    Next,
    Not,
    Query,
    ReachReward,
    Until,
)
from ..mdp.props.check import CheckResult, bounded_in, check, direction, holds, states, validate
from ..pwd.forms import EpisodicModel, compile_episodic
from ..pwd.structures import structure, structure_names


@dataclass(frozen=True, eq=False)
class KernelModel:
    """The episodic form as the checker sees it: the compiled model and its reward structures
    per kernel row (:mod:`rtplan.pwd.structures`), built when asked for."""

    aug: EpisodicModel
    default: str

    def explicit(self) -> ExplicitModel:
        """The kernel as an explicit model, for the labels and the validation of queries
        (its rewards are the structures' names; the values come from :meth:`reward`)."""
        names = structure_names(self.aug.model)
        zero = RewardStructure()
        return ExplicitModel(mdp=self.aug.mdp, rewards={n: zero for n in names},
                             default=self.default, source=self.aug.model.source)

    def reward(self, name: str) -> np.ndarray:
        """The structure ``name`` per kernel row."""
        return structure(self.aug, name)

    @cached_property
    def unrolled(self) -> tuple[ExplicitModel, np.ndarray]:
        """The unrolled episodic form with every reward structure (what the exports write),
        and the kernel row each of its rows copies."""
        import dataclasses

        from ..pwd.exported import explicit_model
        explicit = explicit_model(self.aug.model, "episodic")
        _, kernel_row = self.aug.unroll_with_rows()
        return dataclasses.replace(explicit, default=self.default), kernel_row

    def on_unrolled(self, strategy: np.ndarray | None) -> np.ndarray | None:
        """A kernel strategy (rows per state or per round and state, or row weights) as one
        of the unrolled form."""
        if strategy is None:
            return None
        from ..strategies.named import rows_on_explicit
        explicit, kernel_row = self.unrolled
        strategy = np.asarray(strategy)
        if strategy.dtype.kind == "f":
            return strategy[kernel_row]
        return rows_on_explicit(self.aug, explicit, strategy)


def on_unrolled(query: Query) -> bool:
    """Whether a query is checked on the unrolled form rather than the kernel: a nested
    query, a long-run, instantaneous or unbounded total reward."""
    from ..mdp.props.ast import Instantaneous, LongRun, Total
    return (query.kind == "S" or isinstance(query.path, (Instantaneous, Total, LongRun))
            or bool(bounded_in(query.path)))


def check_kernel(model: KernelModel, query: Query, strategy: np.ndarray | None = None
                 ) -> CheckResult:
    """:func:`rtplan.mdp.props.check.check` of the unrolled episodic form, on its kernel
    (:mod:`rtplan.mdp.props.finite` over the rounds of :attr:`EpisodicModel.finite`).
    ``strategy``: kernel rows per state or per round and state, or row weights."""
    from ..mdp.props import finite
    h, aug = model.aug.finite, model.aug
    if on_unrolled(query):
        import dataclasses

        from ..strategies.named import kernel_policy
        unrolled, _ = model.unrolled
        found = check(unrolled, query, model.on_unrolled(strategy))
        policy = None if found.policy is None or strategy is not None else \
            kernel_policy(aug, unrolled, found.policy)
        return dataclasses.replace(found, policy=policy)
    explicit = model.explicit()
    validate(explicit, query, strategy)
    if strategy is not None:
        strategy = np.asarray(strategy)
    maximise = direction(query) != "min"
    path = query.path
    method, algorithm = "backward induction over the rounds of the kernel", \
        "backward-induction"
    flip = False
    if query.kind == "P" and isinstance(path, Next):
        values, policy = finite.next_step(h, states(explicit, path.operand, query), maximise,
                                          strategy)
        method, algorithm = "one step (exact)", "one-step"
    elif query.kind == "P":
        if isinstance(path, Globally):
            path, flip, maximise = Until(Const(True), Not(path.operand), path.bound), True, \
                not maximise
        assert isinstance(path, Until)
        right = states(explicit, path.right, query)
        avoid = ~states(explicit, path.left, query) & ~right
        values, policy = finite.until(h, right, avoid, maximise, strategy, path.bound)
    elif isinstance(path, Cumulative):
        values, policy = finite.total(h, model.reward(query.reward or model.default), 1.0,
                                      maximise, strategy, path.bound)
    elif isinstance(path, Discounted):
        values, policy = finite.total(h, model.reward(query.reward or model.default),
                                      path.gamma, maximise, strategy)
    else:
        assert isinstance(path, ReachReward)
        values, policy = finite.reach_reward(h, model.reward(query.reward or model.default),
                                             states(explicit, path.target, query), maximise,
                                             strategy)
    value = float(values[aug.mdp.initial])
    value = 1.0 - value if flip else value
    return CheckResult(query=query, value=value, holds=holds(query, value),
                       values=np.array([value]), method=method, algorithm=algorithm,
                       iterations=policy.shape[0],
                       policy=None if strategy is not None else policy,
                       lower=value, upper=value)


def kernel_model(model, reward_set: str | None = None) -> KernelModel:
    """The checker's view of ``model``'s episodic form."""
    name = model.reward_set(reward_set)
    return KernelModel(aug=compile_episodic(model, name), default=name)



def check_kernel_filter(model: KernelModel, flt: Filter, strategy: np.ndarray | None = None):
    """A filter on the episodic form: on its unrolled form (its states are the reachable
    (round, state) pairs; the initial state is round 0's)."""
    from ..mdp.props.filters import check_filter
    unrolled, _ = model.unrolled
    return check_filter(unrolled, flt, model.on_unrolled(strategy))
