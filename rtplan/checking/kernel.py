"""Properties on the episodic form checked on its per-round kernel, without unrolling it.

The unrolled MDP (what :mod:`rtplan.pwd.explicit` writes and Storm checks) has a state for each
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
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..mdp.explicit import ExplicitModel, RewardStructure
from ..mdp.graph import rows_into
from ..mdp.props.ast import (
    Const,
    Cumulative,
    Discounted,
    Globally,
    Next,
    Not,
    Query,
    ReachReward,
    Until,
)
from ..mdp.props.check import CheckResult, direction, holds, states, validate
from ..pwd.forms import ABSORB, EpisodicModel, compile_episodic


@dataclass(frozen=True, eq=False)
class KernelModel:
    """The episodic form as the checker sees it: the compiled model and its reward structures
    per kernel row (each reward set, ``rounds``, ``rr``, ``bad``), built when asked for."""

    aug: EpisodicModel
    default: str

    def explicit(self) -> ExplicitModel:
        """The kernel as an explicit model, for the labels and the validation of queries
        (its rewards are the structures' names; the values come from :meth:`reward`)."""
        names = (*self.aug.model.relevance_reward, "rounds", "rr", "bad")
        zero = RewardStructure()
        return ExplicitModel(mdp=self.aug.mdp, rewards={n: zero for n in names},
                             default=self.default, source=self.aug.model.source)

    def reward(self, name: str) -> np.ndarray:
        """The structure ``name`` per kernel row."""
        aug = self.aug
        if name == "rounds":
            return (aug.mdp.row_action != ABSORB).astype(float)
        if name in ("rr", "bad"):
            return aug.row_measures[name]
        if name == aug.reward_set:
            return aug.mdp.reward
        return compile_episodic(aug.model, name).mdp.reward


def _combine(mdp, q: np.ndarray, strategy, t: int, maximise: bool):
    """Per state: the best row value (and row), or the strategy's."""
    if strategy is None:
        return mdp.group_max(q, minimise=not maximise)
    if strategy.dtype.kind == "f":
        return np.bincount(mdp.row_state, weights=strategy * q, minlength=mdp.n_states), None
    rows = strategy[t] if strategy.ndim == 2 else strategy
    return q[rows], rows


def check_kernel(model: KernelModel, query: Query, strategy: np.ndarray | None = None
                 ) -> CheckResult:
    """:func:`rtplan.mdp.props.check.check` of the unrolled episodic form, on its kernel.
    ``strategy``: kernel rows per state or per round and state, or row weights."""
    aug, mdp = model.aug, model.aug.mdp
    explicit = model.explicit()
    validate(explicit, query, strategy)
    if strategy is not None:
        strategy = np.asarray(strategy)
    maximise = direction(query) != "min"
    T = aug.horizon
    ended = aug.ended
    policy = np.tile(mdp.row_start[:-1], (T, 1))
    path = query.path
    flip = False
    if query.kind == "P":
        if isinstance(path, Globally):
            path, flip, maximise = Until(Const(True), Not(path.operand), path.bound), True, \
                not maximise
        if isinstance(path, Next):
            target = states(explicit, path.operand, query).astype(float)
            v, rows = _combine(mdp, mdp.expect(target), strategy, 0, maximise)
            return _result(query, float(v[mdp.initial]), "one step (exact)", policy, rows,
                           strategy)
        assert isinstance(path, Until)
        right = states(explicit, path.right, query)
        avoid = ~states(explicit, path.left, query) & ~right
        H = T if path.bound is None else min(path.bound, T)
        end = np.where(right, 1.0, 0.0)
        if H == T:                  # the session's end: a live state's successor is `ended`
            end = np.where(aug.terminal, end, end[ended])
        v = end
        for t in range(H - 1, -1, -1):
            best, rows = _combine(mdp, mdp.expect(v), strategy, t, maximise)
            v = np.where(right, 1.0, np.where(avoid, 0.0, best))
            if rows is not None:
                policy[t] = rows
        value = float(v[mdp.initial])
        return _result(query, 1.0 - value if flip else value, "backward induction over the "
                       "rounds of the kernel", policy, None, strategy)
    reward = model.reward(query.reward or model.default)
    if isinstance(path, Cumulative | Discounted):
        gamma = path.gamma if isinstance(path, Discounted) else 1.0
        H = T if isinstance(path, Discounted) else min(path.bound, T)
        v = np.zeros(mdp.n_states)
        for t in range(H - 1, -1, -1):
            v, rows = _combine(mdp, reward + gamma * mdp.expect(v), strategy, t, maximise)
            if rows is not None:
                policy[t] = rows
        return _result(query, float(v[mdp.initial]), "backward induction over the rounds "
                       "of the kernel", policy, None, strategy)
    assert isinstance(path, ReachReward)
    target = states(explicit, path.target, query)
    # sure[x]: phi is reached on every path (max) / under some strategy (min), from round t
    sure = np.where(aug.terminal, target, target[ended])
    v = np.zeros(mdp.n_states)
    reward = np.where(target[mdp.row_state], 0.0, reward)
    for t in range(T - 1, -1, -1):
        keeps = ~rows_into(mdp, ~sure)
        if strategy is None:
            any_keep = np.logical_or.reduceat(keeps, mdp.row_start[:-1])
            all_keep = np.logical_and.reduceat(keeps, mdp.row_start[:-1])
            new_sure = target | (all_keep if maximise else any_keep)
            q = np.where(keeps, reward + mdp.expect(np.where(sure, v, 0.0)),
                         -np.inf if maximise else np.inf)
            best, rows = mdp.group_max(q, minimise=not maximise)
            policy[t] = rows
        else:
            if strategy.dtype.kind == "f":
                used = strategy > 0
                new_sure = target | np.logical_and.reduceat(keeps | ~used, mdp.row_start[:-1])
            else:
                chosen = strategy[t] if strategy.ndim == 2 else strategy
                new_sure = target | keeps[chosen]
            best, _ = _combine(mdp, reward + mdp.expect(np.where(sure, v, 0.0)), strategy, t,
                               maximise)
        v = np.where(target, 0.0, np.where(new_sure, best, 0.0))
        sure = np.where(aug.terminal, sure, new_sure)
    value = float(v[mdp.initial]) if sure[mdp.initial] else float("inf")
    return _result(query, value, "backward induction over the rounds of the kernel", policy,
                   None, strategy)


def _result(query, value, method, policy, rows, strategy) -> CheckResult:
    if rows is not None:
        policy = policy.copy()
        policy[0] = rows
    return CheckResult(query=query, value=value, holds=holds(query, value),
                       values=np.array([value]), method=method,
                       algorithm="one-step" if method.startswith("one step")
                       else "backward-induction", iterations=policy.shape[0],
                       policy=None if strategy is not None else policy,
                       lower=value, upper=value)


def kernel_model(model, reward_set: str | None = None) -> KernelModel:
    """The checker's view of ``model``'s episodic form."""
    name = model.reward_set(reward_set)
    return KernelModel(aug=compile_episodic(model, name), default=name)

