"""Monte Carlo sessions of a compiled episodic model under a given strategy.

It samples from the compiled kernel's own arrays (``indptr``, ``indices``, ``data``,
``entry_reward``), so it can only agree with exact evaluation if both read the dynamics
correctly: the tests compare the two. It takes any strategy given as kernel rows, time-dependent
ones included; the learners' compiled loops (:mod:`rtplan.ql.loops`) samples the same arrays
for strategies over PwD states.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .compile import EpisodicModel


@dataclass(frozen=True)
class Sessions:
    """Per simulated session: discounted and undiscounted return, rounds, whether it stopped."""

    returns: np.ndarray
    returns_undiscounted: np.ndarray
    rounds: np.ndarray
    stopped: np.ndarray


def simulate(aug: EpisodicModel, rows: np.ndarray, n: int, seed: int) -> Sessions:
    """Run ``n`` sessions from the start with the strategy ``rows`` (per state, or per round
    and state), all vectorised over sessions.

    Parameters
    ----------
    aug : EpisodicModel
    rows : ndarray of int, shape (n_states,) or (horizon, n_states)
        The kernel row taken in each state (and round).
    n : int
        Sessions.
    seed : int
        Seed of numpy's default generator.

    Returns
    -------
    Sessions
    """
    mdp, T = aug.mdp, aug.horizon
    rows = np.asarray(rows)
    rng = np.random.default_rng(seed)
    cum = np.cumsum(mdp.data)          # cumulative probability over all entries, row after row
    before = np.concatenate([[0.0], cum])[mdp.indptr[:-1]]
    x = np.full(n, mdp.initial)
    disc, undisc = np.zeros(n), np.zeros(n)
    rounds = np.zeros(n, dtype=np.int64)
    terminal = aug.terminal
    for t in range(T):
        alive = ~terminal[x]
        if not alive.any():
            break
        r = (rows[t] if rows.ndim == 2 else rows)[x[alive]]
        u = rng.random(alive.sum())
        # the entry of row r whose cumulative interval holds u (row mass is 1 up to rounding,
        # so clip to the row's last entry)
        j = np.searchsorted(cum, before[r] + u * (cum[mdp.indptr[r + 1] - 1] - before[r]),
                            side="right")
        j = np.minimum(j, mdp.indptr[r + 1] - 1)
        reward = mdp.entry_reward[j]
        disc[alive] += mdp.gamma ** t * reward
        undisc[alive] += reward
        rounds[alive] += 1
        x[alive] = mdp.indices[j]
    return Sessions(returns=disc, returns_undiscounted=undisc, rounds=rounds,
                    stopped=x == aug.stopped)
