"""Compiled loops of the POMDP bounds (:mod:`rtplan.mdp.pomdp`) on an MDP's CSR arrays
(:class:`~rtplan.mdp.core.CSR`): a round of row values, of a strategy's values, and of the
fast informed bound. Each is parallel over rows or states and linear in the entries read."""

from __future__ import annotations

import numpy as np
from numba import njit, prange


@njit(cache=True, nogil=True, parallel=True)
def row_values(csr, reward, gamma, v):
    """``q[r] = reward[r] + gamma * sum_j P(j | r) v[j]`` for every row."""
    indptr, indices, data = csr.indptr, csr.indices, csr.data
    n_rows = indptr.size - 1
    q = np.empty(n_rows)
    for r in prange(n_rows):
        total = 0.0
        for e in range(indptr[r], indptr[r + 1]):
            total += data[e] * v[indices[e]]
        q[r] = reward[r] + gamma * total
    return q


@njit(cache=True, nogil=True, parallel=True)
def strategy_values(csr, reward, gamma, rows, horizon):
    """The values ``v[t, x]`` (shape (horizon + 1, n), ``v[horizon] = 0``) of the strategy
    that takes row ``rows[t, x]``."""
    indptr, indices, data = csr.indptr, csr.indices, csr.data
    n = rows.shape[1]
    v = np.zeros((horizon + 1, n))
    for t in range(horizon - 1, -1, -1):
        for x in prange(n):
            r = rows[t, x]
            total = 0.0
            for e in range(indptr[r], indptr[r + 1]):
                total += data[e] * v[t + 1, indices[e]]
            v[t, x] = reward[r] + gamma * total
    return v


@njit(cache=True, nogil=True, parallel=True)
def informed_round(row_segments, segment_entries, target, prob, reward, gamma, row_state,
                   row_position, alpha_next, alpha):
    """One round of the fast informed bound, into ``alpha``: for every row r,
    ``alpha[state, position] = reward[r] + gamma * sum over its segments of max_j' sum_e
    p_e alpha_next[target_e, j']``. A segment is the entries of one row into one next
    observation: row r's are ``row_segments[r]:row_segments[r + 1]``, segment k's entries
    ``segment_entries[k]:segment_entries[k + 1]`` of ``target`` and ``prob``."""
    width = alpha_next.shape[1]
    n_rows = row_segments.size - 1
    for r in prange(n_rows):
        total = 0.0
        for k in range(row_segments[r], row_segments[r + 1]):
            best = -np.inf
            for j in range(width):
                acc = 0.0
                for e in range(segment_entries[k], segment_entries[k + 1]):
                    acc += prob[e] * alpha_next[target[e], j]
                if acc > best:
                    best = acc
            total += best
        alpha[row_state[r], row_position[r]] = reward[r] + gamma * total
