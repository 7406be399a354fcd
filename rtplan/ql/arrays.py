"""The simulator's view of a compiled episodic model: plain arrays for the numba kernel.

Everything the learners need is derived here from the :class:`~rtplan.compile.AugmentedMDP`
(the same arrays the exact solvers read), so the dynamics exist once.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..compile import AugmentedMDP

LIVE, STOPPED, ENDED = 0, 1, 2


@dataclass(frozen=True, eq=False)
class SimArrays:
    """Attributes
    ----------
    indptr, indices, entry_reward : the kernel's CSR rows.
    keep, alias : ndarray, shape (nnz,)
        Walker's alias tables of the rows (:func:`rtplan.ql.kernel.alias_tables`): sampling an
        entry costs one uniform draw whatever the row's length.
    row_of : ndarray, shape (n_states, n_actions)
        Row of learnable action a in state x (-1 where the choice is forced or x is absorbing).
    forced_row : ndarray, shape (n_states,)
        The row of the forced choice, or -1.
    pwd, k : ndarray, shape (n_states,)
        PwD state index and bad-moment run (0 for absorbing states).
    kind : ndarray, shape (n_states,)
        LIVE, STOPPED or ENDED.
    """

    indptr: np.ndarray
    indices: np.ndarray
    keep: np.ndarray
    alias: np.ndarray
    entry_reward: np.ndarray
    row_of: np.ndarray
    forced_row: np.ndarray
    pwd: np.ndarray
    k: np.ndarray
    kind: np.ndarray
    initial: int
    horizon: int
    gamma: float
    n_pwd: int
    n_actions: int
    choice_after: int
    reset: int


def sim_arrays(aug: AugmentedMDP) -> SimArrays:
    if aug.form != "episodic":
        raise ValueError("the learners run on the episodic form")
    from .kernel import alias_tables
    mdp, model = aug.mdp, aug.model
    indptr = mdp.indptr.astype(np.int64)
    keep, alias = alias_tables(indptr, mdp.data.astype(np.float64))
    A = model.n_actions
    row_of = np.full((mdp.n_states, A), -1, dtype=np.int64)
    forced_row = np.full(mdp.n_states, -1, dtype=np.int64)
    rows = np.arange(mdp.n_rows)
    learnable = (mdp.row_action >= 0) & (mdp.row_action < A)
    row_of[mdp.row_state[learnable], mdp.row_action[learnable]] = rows[learnable]
    forced = mdp.row_action == A
    forced_row[mdp.row_state[forced]] = rows[forced]
    kind = np.full(mdp.n_states, LIVE, dtype=np.int64)
    kind[aug.stopped], kind[aug.ended] = STOPPED, ENDED
    return SimArrays(
        indptr=indptr, indices=mdp.indices.astype(np.int64), keep=keep, alias=alias,
        entry_reward=mdp.entry_reward.astype(np.float64), row_of=row_of, forced_row=forced_row,
        pwd=np.maximum(aug.pwd, 0).astype(np.int64), k=aug.k.astype(np.int64), kind=kind,
        initial=int(mdp.initial), horizon=int(aug.horizon), gamma=float(mdp.gamma),
        n_pwd=model.n_states, n_actions=A, choice_after=aug.choice_after, reset=model.reset)
