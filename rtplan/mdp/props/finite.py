"""The property semantics on a :class:`~rtplan.mdp.horizon.FiniteHorizon`: a kernel applied
for T rounds (truncated into ``end`` at the horizon, or not), checked by backward induction
over its rounds, exactly up to rounding, without unrolling it.

Per round, a state's value is its best row's (over all strategies), or the given strategy's
(a row per state or per round and state, or row weights): :meth:`FiniteHorizon.step`.

* ``P [ψ U<=k φ]``: ``V_H = [φ]`` at what each state is at the end (itself, or ``end``
  where the horizon truncates), ``V_t(x) = 1`` where φ holds, 0 where neither ψ nor φ
  does, else ``opt_r P_r V_{t+1}``, over ``H = min(k, T)`` rounds (the end counts only
  when H = T). ``G`` is ¬F¬ (one minus the opposite optimum), ``X`` one step.
* ``R [C<=k]``: rewards summed over ``H = min(k, T)`` rounds from ``terminal``.
* ``R [Cdiscount=g]``: discounted over the T rounds from ``terminal``.
* ``R [F φ]``: infinite where φ may be missed (a Boolean backward induction of "every path
  reaches φ" for max, "some strategy makes every path reach φ" for min, at the end as at
  each round), elsewhere the reward until φ, over the rows that keep φ sure.

What each absorbing state earns after the horizon is the caller's ``terminal`` (the
closed form of its own self-loop's reward: :mod:`rtplan.mdp.props.check`).

Each function returns the values in every state at round 0 and the strategy, per round and
state, that attains them (the given strategy's rows, or the first row on ties).
"""

from __future__ import annotations

import numpy as np

from ..graph import rows_into
from ..horizon import FiniteHorizon


def next_step(h: FiniteHorizon, target: np.ndarray, maximise: bool,
              strategy: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """``P [X φ]``: the probability that the next state is in ``target``."""
    values, rows = h.step(h.kernel.expect(target.astype(float)), 0, strategy, not maximise)
    policy = _policy(h)
    if rows is not None:
        policy[0] = rows
    return values, policy


def until(h: FiniteHorizon, target: np.ndarray, avoid: np.ndarray, maximise: bool,
          strategy: np.ndarray | None = None, steps: int | None = None
          ) -> tuple[np.ndarray, np.ndarray]:
    """``P [ψ U<=steps φ]`` (``steps`` None: the whole horizon), ``avoid`` the states where
    neither ψ nor φ holds."""
    mdp = h.kernel
    H = h.horizon if steps is None else min(steps, h.horizon)
    v = np.where(target, 1.0, 0.0)
    if H == h.horizon:
        v = h.at_end(v)
    policy = _policy(h)
    for t in range(H - 1, -1, -1):
        best, rows = h.step(mdp.expect(v), t, strategy, not maximise)
        v = np.where(target, 1.0, np.where(avoid, 0.0, best))
        if rows is not None:
            policy[t] = rows
    return v, policy


def total(h: FiniteHorizon, reward: np.ndarray, gamma: float, maximise: bool,
          strategy: np.ndarray | None = None, steps: int | None = None,
          terminal: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """The reward over ``steps`` rounds (None: the horizon), discounted by ``gamma``, from
    ``terminal`` (0) after them: ``R [C<=k]`` (gamma 1) and ``R [Cdiscount=g]``."""
    mdp = h.kernel
    H = h.horizon if steps is None else min(steps, h.horizon)
    v = np.zeros(mdp.n_states) if terminal is None else terminal
    # filled here, in one sequential pass, not page by page inside the parallel pass (10^6
    # states, I=100: 2.1-2.4 s against 3.6-3.7 s so, back to back)
    policy = _policy(h)
    if strategy is None and h.active is None:
        from ..horizonloops import total_pass
        v = total_pass(mdp.csr_arrays, np.asarray(reward, dtype=float), float(gamma), H,
                       np.asarray(v, dtype=float), maximise, policy)
        return v, policy
    for t in range(H - 1, -1, -1):
        v, rows = h.step(reward + gamma * mdp.expect(v), t, strategy, not maximise)
        if rows is not None:
            policy[t] = rows
    return v, policy


def reach_reward(h: FiniteHorizon, reward: np.ndarray, target: np.ndarray, maximise: bool,
                 strategy: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """``R [F φ]``: infinite where φ may be missed with positive probability (under some
    strategy, for max; under every one, for min; or under ``strategy``), else the expected
    reward until φ (nothing is earned in φ)."""
    mdp = h.kernel
    # sure[x]: φ is reached on every path (max) / under some strategy (min), from round t
    sure = h.at_end(target)
    v = np.zeros(mdp.n_states)
    reward = np.where(target[mdp.row_state], 0.0, reward)
    policy = _policy(h)
    for t in range(h.horizon - 1, -1, -1):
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
            best, _ = h.step(reward + mdp.expect(np.where(sure, v, 0.0)), t, strategy,
                             not maximise)
        v = np.where(target, 0.0, np.where(new_sure, best, 0.0))
        sure = np.where(h.absorbing, sure, new_sure)
    return np.where(sure, v, np.inf), policy


def _policy(h: FiniteHorizon) -> np.ndarray:
    """A strategy per round and state: each state's first row, until a round fills it in
    (a property of fewer steps than the horizon leaves the later rounds so). Rows as int32
    where they fit: the table is rounds x states, and a pass writes all of it (10^6
    states, I=100: 0.8 GB as int64)."""
    mdp = h.kernel
    return np.tile(mdp.row_start[:-1].astype(row_dtype(mdp)), (max(h.horizon, 1), 1))


def row_dtype(mdp) -> type:
    """The integer type of a step-by-step strategy's rows: int32 where the rows fit."""
    return np.int32 if mdp.n_rows < 2**31 else np.int64
