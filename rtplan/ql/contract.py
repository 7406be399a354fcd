"""What the compiled loops (:mod:`rtplan.ql.loops`) and the Python side agree on, in one place:
the arrays they read (:class:`Env`), the state kinds, the variants' codes and the record
layouts. numba reads these constants when it compiles.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from ..mdp.sampling import StandIns
from ..model import ChoiceOutcome

IDX = np.int32          # the dtype of every index array the loops read

# state kinds (Env.kind)
LIVE, STOPPED, ENDED = 0, 1, 2

# the learners (Env-independent): their codes in the loops, by name
REVISED, STANDARD, COUNTER = 0, 1, 2
VARIANTS = {"revised": REVISED, "standard": STANDARD, "counter-aware": COUNTER}

# the PwD's answer to the choice in a recorded round (-1: no choice that round)
OUT_STOP, OUT_CONTINUE, OUT_CHANGE = (int(o) for o in ChoiceOutcome)

# one recorded round of a fixed-strategy session (outcome: OUT_*, or -1)
TRAJ_FIELDS = ("step", "pwd", "k", "action", "outcome")
# one logged training round; (q, a): the Q entry updated, or -1
LOG_FIELDS = ("step", "pwd", "k", "action", "q", "a")
N_TRAJ, N_LOG = len(TRAJ_FIELDS), len(LOG_FIELDS)


class Env(NamedTuple):
    """The arrays of one compiled episodic model that the loops sample (all from the same
    :class:`~rtplan.pwd.forms.EpisodicModel`; see :class:`rtplan.ql.arrays.SimArrays`).

    Attributes
    ----------
    indptr, indices : ndarray of IDX
        The kernel's CSR rows.
    keep, alias : ndarray
        Walker's alias tables of the rows (float64, IDX): the engine's sampler's
        (:class:`rtplan.mdp.sampling.Sampler`).
    reward : ndarray of float64
        The reward of each entry.
    action_rows : ndarray of IDX, shape (n_states, n_actions)
        The row sampled when action a is taken in state x (the forced row where the choice
        is due; -1 where x is absorbing).
    forced_row : ndarray of IDX, shape (n_states,)
        The row of the forced choice, or -1.
    row_action : ndarray of IDX, shape (n_rows,)
        Each row's action (``n_actions`` for the forced choice).
    pwd, k, kind : ndarray of IDX, shape (n_states,)
        PwD state index, bad-moment run and kind (LIVE, STOPPED, ENDED) of each state.
    row_start : ndarray of IDX, shape (n_states + 1,)
        Each state's rows.
    row_state : ndarray of IDX, shape (n_rows,)
        Each row's state.
    random_keep, random_alias : ndarray
        The alias tables of the uniformly random strategy over each state's rows (each
        learnable action alike; the forced choice where it is due).
    over : ndarray of bool, shape (n_states,)
        Where a session is over (``stopped``, ``ended``).
    opening : int
        The opening state where the first trigger's kind is drawn or chosen
        (:class:`rtplan.pwd.forms.Opening`), else -1.
    starts : ndarray of IDX, shape (J,)
        The opening's start state per kind (the initial state where there is no opening).
    open_actions : ndarray of int64, shape (O, J)
        Per opening row, its action under each kind (-1: a kind it does not take).
    chooses_first : bool
        Whether the robot chooses the first kind (else it is drawn, or given).
    stand : StandIns
        The opening's rows as the sampler resolves them (:class:`rtplan.mdp.sampling.StandIns`).
    """

    indptr: np.ndarray
    indices: np.ndarray
    keep: np.ndarray
    alias: np.ndarray
    reward: np.ndarray
    action_rows: np.ndarray
    forced_row: np.ndarray
    row_action: np.ndarray
    pwd: np.ndarray
    k: np.ndarray
    kind: np.ndarray
    row_start: np.ndarray
    row_state: np.ndarray
    random_keep: np.ndarray
    random_alias: np.ndarray
    over: np.ndarray
    opening: int
    starts: np.ndarray
    open_actions: np.ndarray
    chooses_first: bool
    stand: StandIns
