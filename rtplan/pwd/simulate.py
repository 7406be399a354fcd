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

from dataclasses import dataclass

import numpy as np

from ..mdp.sampling import Runs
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


def _runs(aug: EpisodicModel, strategy: np.ndarray, n: int, seed: int,
          record: bool) -> Runs:
    strategy = np.asarray(strategy)
    mdp = aug.mdp
    if strategy.dtype.kind == "f" and strategy.shape != (mdp.n_rows,):
        raise ValueError(f"row weights need shape ({mdp.n_rows},), not {strategy.shape}")
    return aug.sampler.runs(strategy, n, seed, mdp.initial, aug.terminal, aug.horizon,
                            mdp.gamma, record=record, stand=aug.stand_ins)


def simulate(aug: EpisodicModel, rows: np.ndarray, n: int, seed: int) -> Sessions:
    """Run ``n`` sessions from the start with the strategy ``rows`` (per state, or per round
    and state; or row weights), by the engine's sampler (:mod:`rtplan.mdp.sampleloops`:
    session i of seed s draws from its own stream).

    Parameters
    ----------
    aug : EpisodicModel
    rows : ndarray
        The kernel row taken in each state (and round), or row weights.
    n : int
        Sessions.
    seed : int
        The run's seed.

    Returns
    -------
    Sessions
    """
    got = _runs(aug, rows, n, seed, record=False)
    return Sessions(returns=got.returns[:, 1], returns_undiscounted=got.returns[:, 0],
                    rounds=got.steps, stopped=got.last == aug.stopped)


def record(aug: EpisodicModel, rows: np.ndarray, n: int, seed: int) -> Rounds:
    """The same sessions as :func:`simulate` with the same seed, every round kept."""
    mdp = aug.mdp
    got = _runs(aug, rows, n, seed, record=True)
    assert got.session is not None and got.step is not None and got.row is not None \
        and got.entry is not None
    return Rounds(session=got.session, step=got.step, state=mdp.row_state[got.row],
                  row=got.row, entry=got.entry, next_state=mdp.indices[got.entry])
