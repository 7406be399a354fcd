"""The compiled MDP: an explicit, sparse, state-action-pair structure.

As in QuantEcon's ``DiscreteDP`` (its ``s_indices``/``a_indices`` form) and Storm's row groups,
state ``i`` owns the consecutive *rows* ``row_start[i] .. row_start[i+1]-1``, one per action
available there. Row ``r`` is a distribution over next states held in CSR arrays: the entries
``indptr[r] .. indptr[r+1]-1`` with targets ``indices`` and probabilities ``data``. Each entry
carries the reward of that transition (``entry_reward``); the reward of a row is its expectation

    reward[r] = sum_j data[j] * entry_reward[j]   over the entries j of r,

which is what solvers read, while simulators read ``entry_reward``. The Bellman operator is

    (T v)(i) = max_{r in rows(i)} reward[r] + gamma * sum_j data[j] v[indices[j]].

The arrays are plain numpy so that the command line need not import scipy; ``csr()`` gives a
``scipy.sparse`` matrix for the solvers that factorise it. Expectations run on a padded copy of
the rows (ELLPACK: every row widened to the widest with zero-probability entries), where a
row's sum is one contiguous dot product.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import InitVar, dataclass, field
from functools import cached_property
from types import MappingProxyType
from typing import NamedTuple

import numpy as np


class CSR(NamedTuple):
    """An MDP's rows as the compiled loops read them, in one argument: state i owns rows
    ``row_start[i]:row_start[i+1]``, row r the entries ``indptr[r]:indptr[r+1]`` (targets
    ``indices``, probabilities ``data``)."""

    row_start: np.ndarray
    indptr: np.ndarray
    indices: np.ndarray
    data: np.ndarray


@dataclass(frozen=True, eq=False)
class MDP:
    """A finite MDP in state-action-pair form.

    Attributes
    ----------
    row_start : ndarray of int, shape (n_states + 1,)
        Rows of state i are ``row_start[i]:row_start[i+1]``; every state has at least one.
    row_action : ndarray of int, shape (n_rows,)
        The action id of each row (an index into ``action_names``; -1 for the self-loop of an
        absorbing state).
    indptr, indices, data : ndarray
        CSR form of the row -> next-state probabilities, shape (n_rows, n_states).
    entry_reward : ndarray, shape (nnz,)
        Reward of each transition.
    gamma : float
        Discount factor.
    initial : int
        The initial state.
    labels : mapping str -> bool ndarray, shape (n_states,)
        Atomic propositions, as a model checker's labelling.
    state_names, action_names : tuple of str
    row_tolerance : float
        How far a row's probabilities may sum from 1 (nothing is renormalised); a model read
        from a file that rounds its numbers (Storm writes 10 digits) needs more than 1e-9.
    derived : bool, keyword only, not kept
        True where the arrays were made from a checked MDP by a transformation that keeps
        them valid (:func:`rtplan.mdp.reach.absorbing_at`, ``collapsed``): the checks of the
        arrays are skipped (on 10^5 states they cost ~3 ms, a sixth of a ``Pmin`` query).
    """

    row_start: np.ndarray
    row_action: np.ndarray
    indptr: np.ndarray
    indices: np.ndarray
    data: np.ndarray
    entry_reward: np.ndarray
    gamma: float
    initial: int
    labels: Mapping[str, np.ndarray] = field(default_factory=dict)
    state_names: Sequence[str] = ()
    action_names: Sequence[str] = ()
    row_tolerance: float = 1e-9
    derived: InitVar[bool] = False

    def __post_init__(self, derived: bool):
        # labels are part of the frozen model: a read-only copy, so no caller can change them
        frozen = {}
        for name, mask in self.labels.items():
            mask = np.array(mask, dtype=bool)
            if mask.shape != (self.n_states,):
                raise ValueError(f"label {name!r} needs one value per state")
            mask.setflags(write=False)
            frozen[name] = mask
        object.__setattr__(self, "labels", MappingProxyType(frozen))
        if derived:
            return
        n_rows = self.row_action.shape[0]
        if self.row_start[0] != 0 or self.row_start[-1] != n_rows or \
                np.any(np.diff(self.row_start) < 1):
            raise ValueError("row_start must start at 0, end at n_rows and give every state a row")
        if self.indptr.shape != (n_rows + 1,) or np.any(np.diff(self.indptr) < 1):
            raise ValueError("indptr must give every row at least one entry")
        if self.indices.shape != self.data.shape or self.data.shape != self.entry_reward.shape:
            raise ValueError("indices, data and entry_reward must have one value per entry")
        if self.indices.size and (self.indices.min() < 0 or self.indices.max() >= self.n_states):
            raise ValueError("a transition leads outside the state space")
        if not 0.0 < self.gamma <= 1.0:
            raise ValueError(f"gamma must lie in (0, 1], not {self.gamma}")
        sums = np.add.reduceat(self.data, self.indptr[:-1])
        if np.any(self.data < 0) or np.max(np.abs(sums - 1.0), initial=0.0) > self.row_tolerance:
            raise ValueError("every row must be a probability distribution")

    # -- sizes and derived indices ------------------------------------------------------------
    @property
    def n_states(self) -> int:
        """Number of states."""
        return self.row_start.shape[0] - 1

    @property
    def n_rows(self) -> int:
        """Number of rows (state-action pairs)."""
        return self.row_action.shape[0]

    @cached_property
    def is_chain(self) -> bool:
        """Whether every state has exactly one row: a Markov chain."""
        return bool(np.all(np.diff(self.row_start) == 1))

    @cached_property
    def csr_arrays(self) -> CSR:
        """The rows as the compiled loops take them (:class:`CSR`)."""
        return CSR(self.row_start, self.indptr, self.indices, self.data)

    @cached_property
    def row_state(self) -> np.ndarray:
        """The state that owns each row."""
        return np.repeat(np.arange(self.n_states), np.diff(self.row_start))

    @cached_property
    def absorbing_states(self) -> np.ndarray:
        """The states whose every row is a self-loop of probability 1 (bool, shape
        (n_states,)); made once per MDP, in numpy (the command line's checks need no
        compiler)."""
        first = self.indptr[:-1]
        loop = (self.indptr[1:] - first == 1) & (self.indices[first] == self.row_state)
        # a count per state, not ``logical_and.reduceat``: that is slower by half on many states
        return np.bincount(self.row_state[loop], minlength=self.n_states) == \
            np.diff(self.row_start)

    @cached_property
    def entry_row(self) -> np.ndarray:
        """The row of each entry."""
        return np.repeat(np.arange(self.n_rows), np.diff(self.indptr))

    @cached_property
    def reward(self) -> np.ndarray:
        """Expected reward of each row."""
        return np.add.reduceat(self.data * self.entry_reward, self.indptr[:-1])

    @cached_property
    def rows_into_index(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The rows with a positive-probability entry into each state: ``(offsets, into,
        source)``, those into state j being ``into[offsets[j]:offsets[j+1]]`` (a row once
        per such entry) and ``source`` their states (for the backward searches of the graph
        pre-computation; made once per MDP)."""
        from .graphloops import rows_by_target
        # 32-bit where it fits: half the memory traffic of the searches
        like = np.zeros(0, dtype=np.int32 if self.indices.size < 2**31 else np.int64)
        return rows_by_target(self.n_states, self.row_state, self.csr_arrays, like)

    @cached_property
    def _padded_width(self) -> int:
        return int(np.diff(self.indptr).max())

    @cached_property
    def _padded_place(self) -> np.ndarray:
        """Each entry's place in the flattened padded rows (one index, not a row and a column:
        a flat scatter is several times faster)."""
        shift = np.arange(self.n_rows) * self._padded_width - self.indptr[:-1]
        return np.arange(self.indices.size) + np.repeat(shift, np.diff(self.indptr))

    def padded(self, per_entry: np.ndarray) -> np.ndarray:
        """A value per entry laid out as the padded rows.

        Parameters
        ----------
        per_entry : ndarray, shape (nnz,)
            One value per transition.

        Returns
        -------
        ndarray, shape (n_rows, longest row)
            Row r's entries in its first columns; padding is 0.
        """
        out = np.zeros(self.n_rows * self._padded_width, dtype=per_entry.dtype)
        out[self._padded_place] = per_entry
        return out.reshape(self.n_rows, self._padded_width)

    @cached_property
    def padded_rows(self) -> tuple[np.ndarray, np.ndarray]:
        """(targets, probabilities) as :meth:`padded` rows: padding is probability 0 on
        state 0."""
        return self.padded(self.indices.astype(np.intp)), self.padded(self.data)

    @cached_property
    def padded_groups(self) -> tuple[np.ndarray, np.ndarray]:
        """(rows, valid), shape (n_states, most rows of a state): the rows of each state,
        padded with row 0 where ``valid`` is False."""
        counts = np.diff(self.row_start)
        position = np.arange(self.n_rows) - np.repeat(self.row_start[:-1], counts)
        rows = np.zeros((self.n_states, int(counts.max())), dtype=np.intp)
        valid = np.zeros(rows.shape, dtype=bool)
        rows[self.row_state, position] = np.arange(self.n_rows)
        valid[self.row_state, position] = True
        return rows, valid

    # -- the operators the solvers share ------------------------------------------------------
    def expect(self, v: np.ndarray, rows: np.ndarray | None = None) -> np.ndarray:
        """Expected next value of each row: ``(P v)[r] = sum_j P(j | r) v[j]``.

        Parameters
        ----------
        v : ndarray, shape (n_states,)
        rows : ndarray of int, optional
            Only these rows (default: all).

        Returns
        -------
        ndarray, shape (n_rows,) or (len(rows),)
        """
        targets, probs = self.padded_rows
        if rows is not None:
            targets, probs = targets[rows], probs[rows]
        return np.einsum("ij,ij->i", probs, v[targets])

    def q_values(self, v: np.ndarray, reward: np.ndarray | None = None) -> np.ndarray:
        r"""The value of every row: :math:`Q(r) = \text{reward}[r] + \gamma\,(P v)[r]`.

        Parameters
        ----------
        v : ndarray, shape (n_states,)
            The next states' values.
        reward : ndarray, shape (n_rows,), optional
            The reward per row (default: the MDP's expected reward of each row).

        Returns
        -------
        ndarray, shape (n_rows,)
        """
        return (self.reward if reward is None else reward) + self.gamma * self.expect(v)

    def group_max(self, q: np.ndarray, minimise: bool = False,
                  states: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Per state, the best row value and the first row that attains it.

        Parameters
        ----------
        q : ndarray
            A value per row (all rows), or, with ``states``, per row of those states in order.
        minimise : bool
            Smallest instead of largest.
        states : ndarray of int, optional

        Returns
        -------
        (ndarray, ndarray)
            The best value and the row attaining it (the first, on ties), per state.
        """
        rows, valid = self.padded_groups
        if states is None:
            table = q[rows]
        else:
            rows, valid = rows[states], valid[states]
            table = np.empty(rows.shape)
            table[valid] = q
        table[~valid] = np.inf if minimise else -np.inf
        pick = table.argmin(axis=1) if minimise else table.argmax(axis=1)
        line = np.arange(rows.shape[0])
        return table[line, pick], rows[line, pick]

    def rows_of(self, states: np.ndarray) -> np.ndarray:
        """The rows of the given states.

        Parameters
        ----------
        states : ndarray of int

        Returns
        -------
        ndarray of int
            Their rows, state by state, each state's in order.
        """
        rows, valid = self.padded_groups
        return rows[states][valid[states]]

    def bellman(self, v: np.ndarray, reward: np.ndarray | None = None,
                minimise: bool = False) -> tuple[np.ndarray, np.ndarray]:
        r"""One application of the Bellman optimality operator.

        .. math::

            (T v)(i) = \max_{r \in \text{rows}(i)} \text{reward}[r] + \gamma\,(P v)[r]

        Parameters
        ----------
        v : ndarray, shape (n_states,)
            The values it is applied to.
        reward : ndarray, shape (n_rows,), optional
            The reward per row (default: the MDP's).
        minimise : bool
            Take the minimum instead.

        Returns
        -------
        (ndarray, ndarray)
            ``T v`` and the greedy row of each state (the first, on ties).
        """
        return self.group_max(self.q_values(v, reward), minimise)

    # -- restricted views -----------------------------------------------------------------------
    def select_rows(self, rows: np.ndarray) -> Rows:
        """The CSR slices of the given rows (e.g. one row per state: a policy).

        Parameters
        ----------
        rows : ndarray of int

        Returns
        -------
        Rows
            Their ``indptr``, ``indices``, ``data`` and ``entry_reward``, in the given order.
        """
        rows = np.asarray(rows)
        lengths = self.indptr[rows + 1] - self.indptr[rows]
        indptr = np.concatenate([[0], np.cumsum(lengths)])
        offsets = np.repeat(self.indptr[rows] - indptr[:-1], lengths)
        take = np.arange(indptr[-1]) + offsets
        return Rows(indptr, self.indices[take], self.data[take], self.entry_reward[take])

    def chain(self, rows: np.ndarray) -> MDP:
        """The Markov chain of a stationary strategy.

        Parameters
        ----------
        rows : ndarray of int, shape (n_states,)
            The row each state takes.

        Returns
        -------
        MDP
            A single row in every state: the chosen one.
        """
        sub = self.select_rows(rows)
        return MDP(row_start=np.arange(self.n_states + 1), row_action=self.row_action[rows],
                   indptr=sub.indptr, indices=sub.indices, data=sub.data,
                   entry_reward=sub.entry_reward, gamma=self.gamma, initial=self.initial,
                   labels=self.labels, state_names=self.state_names,
                   action_names=self.action_names, row_tolerance=self.row_tolerance)

    def mixture(self, weights: np.ndarray) -> MDP:
        """The Markov chain of a stochastic stationary strategy.

        Parameters
        ----------
        weights : ndarray, shape (n_rows,)
            The probability of each row, summing to 1 over each state's rows.

        Returns
        -------
        MDP
            A single row in every state, the rows mixed by their weights (rewards kept in
            expectation; the row has no action, -1).

        Raises
        ------
        ValueError
            For negative weights or weights that do not sum to 1 in a state.
        """
        sums = np.add.reduceat(weights, self.row_start[:-1])
        if np.any(weights < 0) or np.max(np.abs(sums - 1.0)) > 1e-9:
            raise ValueError("row weights must be non-negative and sum to 1 in every state")
        return MDP.from_rows(np.arange(self.n_states), np.full(self.n_states, -1),
                             self.row_state[self.entry_row], self.indices,
                             self.data * weights[self.entry_row], self.entry_reward,
                             self.n_states, gamma=self.gamma, initial=self.initial,
                             labels=self.labels, state_names=self.state_names,
                             action_names=self.action_names, row_tolerance=self.row_tolerance)

    def csr(self, rows: np.ndarray | None = None):
        """The row -> next-state matrix as a sparse array.

        ``scipy.sparse`` is imported here: the command line's fast path never needs it.

        Parameters
        ----------
        rows : ndarray of int, optional
            Only these rows, in this order (default: all).

        Returns
        -------
        scipy.sparse.csr_array, shape (n_rows or len(rows), n_states)
        """
        from scipy import sparse
        if rows is None:
            return sparse.csr_array((self.data, self.indices, self.indptr),
                                    shape=(self.n_rows, self.n_states))
        sub = self.select_rows(rows)
        return sparse.csr_array((sub.data, sub.indices, sub.indptr),
                                shape=(len(rows), self.n_states))

    def policy_rows(self, actions_by_state: np.ndarray) -> np.ndarray:
        """The row of the given action in each state.

        Parameters
        ----------
        actions_by_state : ndarray of int, shape (n_states,)
            An action id per state; ``-1``: the state's first row.

        Returns
        -------
        ndarray of int, shape (n_states,)

        Raises
        ------
        ValueError
            If a state has no row of its action.
        """
        actions_by_state = np.asarray(actions_by_state)
        rows = self.row_start[:-1].copy()
        match = self.row_action == actions_by_state[self.row_state]
        chosen = np.minimum.reduceat(np.where(match, np.arange(self.n_rows), self.n_rows),
                                     self.row_start[:-1])
        missing = (chosen == self.n_rows) & (actions_by_state != -1)
        if missing.any():
            i = int(np.flatnonzero(missing)[0])
            raise ValueError(f"action {actions_by_state[i]} is not available in state "
                             f"{self.state_names[i] if self.state_names else i}")
        return np.where(chosen == self.n_rows, rows, chosen)

    @classmethod
    def from_rows(cls, row_state: np.ndarray, row_action: np.ndarray, entry_row: np.ndarray,
                  entry_target: np.ndarray, entry_prob: np.ndarray, entry_reward: np.ndarray,
                  n_states: int, **kwargs) -> MDP:
        """Build from rows sorted by state and their entries (in any order). Zero entries are
        dropped; entries of one row with the same target are merged into one (probabilities
        summed, rewards averaged by probability: every expectation is kept), and each row's
        entries are put in target order, as model checkers expect."""
        keep = entry_prob > 0
        if not keep.all():
            entry_row, entry_target = entry_row[keep], entry_target[keep]
            entry_prob, entry_reward = entry_prob[keep], entry_reward[keep]
        # sort what is out of order (a full sort dominates a large build); equal neighbours
        # are merged below
        descending = (entry_row[1:] == entry_row[:-1]) & (entry_target[1:] < entry_target[:-1])
        at = None
        if np.any(entry_row[1:] < entry_row[:-1]):
            at = np.arange(entry_row.size)                    # rows interleaved: sort all
        elif descending.any():                                # sort within the rows that need it
            at = np.flatnonzero(np.isin(entry_row, entry_row[1:][descending]))
        if at is not None:
            order = at[np.lexsort((entry_target[at], entry_row[at]))]
            entry_row, entry_target = entry_row.copy(), entry_target.copy()
            entry_prob, entry_reward = entry_prob.copy(), entry_reward.copy()
            for a in (entry_row, entry_target, entry_prob, entry_reward):
                a[at] = a[order]
        first = np.ones(entry_row.size, dtype=bool)
        first[1:] = (entry_row[1:] != entry_row[:-1]) | (entry_target[1:] != entry_target[:-1])
        if not first.all():
            starts = np.flatnonzero(first)
            mass = np.add.reduceat(entry_prob, starts)
            entry_reward = np.add.reduceat(entry_prob * entry_reward, starts) / mass
            entry_row, entry_target, entry_prob = entry_row[starts], entry_target[starts], mass
        row_start = np.concatenate([[0], np.cumsum(np.bincount(row_state, minlength=n_states))])
        indptr = np.concatenate([[0], np.cumsum(np.bincount(entry_row,
                                                            minlength=len(row_action)))])
        return cls(row_start=row_start, row_action=np.asarray(row_action), indptr=indptr,
                   indices=np.asarray(entry_target), data=np.asarray(entry_prob, dtype=float),
                   entry_reward=np.asarray(entry_reward, dtype=float), **kwargs)

    @classmethod
    def from_dense(cls, P: np.ndarray, R: np.ndarray, gamma: float, initial: int = 0,
                   available: np.ndarray | None = None, **kwargs) -> MDP:
        """From dense ``P[s, a, s']`` and ``R[s, a]`` (QuantEcon's layout); ``available[s, a]``
        marks the actions a state has (all, by default)."""
        n, m, _ = P.shape
        available = np.ones((n, m), dtype=bool) if available is None else available
        row_state, row_action = np.nonzero(available)
        probs = P[row_state, row_action]                              # (n_rows, n)
        entry_row, entry_target = np.nonzero(probs > 0)
        return cls.from_rows(row_state, row_action, entry_row, entry_target,
                             probs[entry_row, entry_target],
                             R[row_state, row_action][entry_row], n, gamma=gamma,
                             initial=initial, **kwargs)


@dataclass(frozen=True)
class Rows:
    """Some rows of an MDP in CSR form (:meth:`MDP.select_rows`): row i of the selection has
    the entries ``indptr[i] .. indptr[i+1]-1``."""

    indptr: np.ndarray
    indices: np.ndarray
    data: np.ndarray
    entry_reward: np.ndarray

    @property
    def reward(self) -> np.ndarray:
        """Expected reward of each selected row."""
        return np.add.reduceat(self.data * self.entry_reward, self.indptr[:-1])


def concatenated_ranges(lengths: np.ndarray) -> np.ndarray:
    """``concatenate([arange(n) for n in lengths])``, vectorised: each entry's place within
    its row, given the rows' lengths."""
    ends = np.cumsum(lengths)
    return np.arange(ends[-1] if ends.size else 0) - np.repeat(ends - lengths, lengths)
