"""Monte Carlo sessions of a compiled episodic model under a given strategy.

It samples from the compiled kernel's own arrays (``indptr``, ``indices``, ``data``,
``entry_reward``), so it can only agree with exact evaluation if both read the dynamics
correctly: the tests compare the two. It takes any strategy given as kernel rows, time-dependent
ones included, or as row weights (a randomised stationary strategy such as
:func:`rtplan.pwd.evaluate.uniform_random`); the learners' compiled loops (:mod:`rtplan.ql.loops`)
sample the same arrays for strategies over PwD states.

:func:`simulate` sums each session up; :func:`record` keeps every round (what a session log
holds). Both run the same rounds (:func:`_rounds`), vectorised over sessions: the same seed
gives the same sessions.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np

from .forms import EpisodicModel


@dataclass(frozen=True)
class Sessions:
    """Per simulated session: discounted and undiscounted return, rounds, whether it stopped."""

    returns: np.ndarray
    returns_undiscounted: np.ndarray
    rounds: np.ndarray
    stopped: np.ndarray


@dataclass(frozen=True)
class Rounds:
    """Every round of every session, session after session, each in round order.

    Attributes
    ----------
    session, step : ndarray of int
    state, next_state : ndarray of int
        Augmented states before and after the round.
    row, entry : ndarray of int
        The kernel row taken and the entry drawn (its reward is ``entry_reward[entry]``).
    """

    session: np.ndarray
    step: np.ndarray
    state: np.ndarray
    row: np.ndarray
    entry: np.ndarray
    next_state: np.ndarray


def _rounds(aug: EpisodicModel, strategy: np.ndarray, n: int,
            seed: int) -> Iterator[tuple[int, np.ndarray, np.ndarray, np.ndarray]]:
    """Per round t: (t, the sessions still going, the row each takes, the entry it draws).

    ``strategy``: kernel rows per state or per round and state (int), or row weights (float,
    per row). One generator draws, per round, first the rows (weights only), then the
    entries."""
    mdp, T = aug.mdp, aug.horizon
    strategy = np.asarray(strategy)
    rng = np.random.default_rng(seed)
    cum = np.cumsum(mdp.data)          # cumulative probability over all entries, row after row
    before = np.concatenate([[0.0], cum])[mdp.indptr[:-1]]
    weighted = strategy.dtype.kind == "f"
    if weighted:
        if strategy.shape != (mdp.n_rows,):
            raise ValueError(f"row weights need shape ({mdp.n_rows},), not {strategy.shape}")
        cum_w = np.cumsum(strategy)
        before_w = np.concatenate([[0.0], cum_w])[mdp.row_start[:-1]]
    x = np.full(n, mdp.initial)
    terminal = aug.terminal
    for t in range(T):
        alive = np.flatnonzero(~terminal[x])
        if not alive.size:
            return
        here = x[alive]
        if weighted:
            u = rng.random(alive.size)
            last = mdp.row_start[here + 1] - 1
            r = np.searchsorted(cum_w, before_w[here] + u * (cum_w[last] - before_w[here]),
                                side="right")
            r = np.minimum(r, last)
        else:
            r = (strategy[t] if strategy.ndim == 2 else strategy)[here]
        u = rng.random(alive.size)
        # the entry of row r whose cumulative interval holds u (row mass is 1 up to rounding,
        # so clip to the row's last entry)
        j = np.searchsorted(cum, before[r] + u * (cum[mdp.indptr[r + 1] - 1] - before[r]),
                            side="right")
        j = np.minimum(j, mdp.indptr[r + 1] - 1)
        yield t, alive, r, j
        x[alive] = mdp.indices[j]


def simulate(aug: EpisodicModel, rows: np.ndarray, n: int, seed: int) -> Sessions:
    """Run ``n`` sessions from the start with the strategy ``rows`` (per state, or per round
    and state; or row weights), all vectorised over sessions.

    Parameters
    ----------
    aug : EpisodicModel
    rows : ndarray
        The kernel row taken in each state (and round), or row weights.
    n : int
        Sessions.
    seed : int
        Seed of numpy's default generator.

    Returns
    -------
    Sessions
    """
    mdp = aug.mdp
    disc, undisc = np.zeros(n), np.zeros(n)
    rounds = np.zeros(n, dtype=np.int64)
    x = np.full(n, mdp.initial)
    for t, alive, _, j in _rounds(aug, rows, n, seed):
        reward = mdp.entry_reward[j]
        disc[alive] += mdp.gamma ** t * reward
        undisc[alive] += reward
        rounds[alive] += 1
        x[alive] = mdp.indices[j]
    return Sessions(returns=disc, returns_undiscounted=undisc, rounds=rounds,
                    stopped=x == aug.stopped)


def record(aug: EpisodicModel, rows: np.ndarray, n: int, seed: int) -> Rounds:
    """The same sessions as :func:`simulate` with the same seed, every round kept."""
    mdp = aug.mdp
    parts = [(np.full(alive.size, t), alive, mdp.row_state[r], r, j)
             for t, alive, r, j in _rounds(aug, rows, n, seed)]
    if not parts:
        empty = np.zeros(0, dtype=np.int64)
        return Rounds(*(empty,) * 6)
    step, session, state, row, entry = (np.concatenate(c) for c in zip(*parts, strict=True))
    # session-major order: each session's rounds are consecutive, in round order
    length = np.bincount(session, minlength=n)
    offset = np.concatenate([[0], np.cumsum(length)[:-1]])
    where = offset[session] + step
    order = np.empty_like(where)
    order[where] = np.arange(where.size)
    return Rounds(session=session[order], step=step[order], state=state[order],
                  row=row[order], entry=entry[order], next_state=mdp.indices[entry[order]])
