"""Compiled loops of the engine (numba), over the MDP's CSR rows; each is the plain loop of a
numpy function it replaces, which documents it."""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True, nogil=True)
def scalarised_pass(row_start, indptr, indices, data, reward, cost, gamma, horizon, active,
                    lam, cheapest, tie, initial):  # pragma: no cover - compiled
    """Backward induction of ``max V_R - lam V_C`` (``cheapest``: of ``max -V_C``) with the
    lexicographic tie-break of :func:`rtplan.mdp.constrained._best`: among the rows within
    ``tie * max(1, max |best|)`` of the round's best, the lower cost (the higher reward).
    Returns the chosen rows (horizon, n), V_R, V_C at ``initial`` and a range of multipliers
    for which those rows stay optimal: where each beats the other rows of its state on the
    strategy's own values, in every state of every round the start can reach (whatever the
    strategy; the check of backward induction, so it proves optimality)."""
    n = row_start.size - 1
    rows = np.empty((horizon, n), dtype=np.int64)
    for t in range(horizon):
        rows[t] = row_start[:-1]
    v_r, v_c = np.zeros(n), np.zeros(n)
    n_r, n_c = np.zeros(n), np.zeros(n)
    q_r, q_c = np.empty(row_start[-1]), np.empty(row_start[-1])
    best = np.empty(n)
    lo, hi = -np.inf, np.inf
    for t in range(horizon - 1, -1, -1):
        g = gamma ** t
        biggest = 0.0
        for x in range(n):
            if not active[t, x]:
                continue
            b = -np.inf
            for r in range(row_start[x], row_start[x + 1]):
                a, c = g * reward[r], cost[r]
                for e in range(indptr[r], indptr[r + 1]):
                    a += data[e] * v_r[indices[e]]
                    c += data[e] * v_c[indices[e]]
                q_r[r], q_c[r] = a, c
                q = -c if cheapest else a - lam * c
                if q > b:
                    b = q
            best[x] = b
            biggest = max(biggest, abs(b))
        scale = tie * max(1.0, biggest)
        n_r[:] = 0.0
        n_c[:] = 0.0
        for x in range(n):
            if not active[t, x]:
                continue
            pick, key = -1, -np.inf
            for r in range(row_start[x], row_start[x + 1]):
                q = -q_c[r] if cheapest else q_r[r] - lam * q_c[r]
                if q >= best[x] - scale:
                    k = q_r[r] if cheapest else -q_c[r]
                    if pick < 0 or k > key:
                        pick, key = r, k
            rows[t, x] = pick
            n_r[x], n_c[x] = q_r[pick], q_c[pick]
            low, high = multiplier_range(q_r[row_start[x]:row_start[x + 1]],
                                         q_c[row_start[x]:row_start[x + 1]], q_r[pick],
                                         q_c[pick])
            lo, hi = max(lo, low), min(hi, high)
        v_r, n_r = n_r, v_r
        v_c, n_c = n_c, v_c
    return rows, v_r[initial], v_c[initial], lo, hi


@njit(cache=True, nogil=True, inline="always")
def multiplier_range(q_r, q_c, r, c):  # pragma: no cover - compiled
    """The multipliers lam for which the row of values (r, c) is at least as good as every
    row of ``q_r, q_c`` by ``Q_R - lam Q_C``, all values held fixed: an interval (empty,
    lo > hi, if a row of the same cost earns more)."""
    lo, hi = -np.inf, np.inf
    for a in range(q_r.size):
        dr, dc = q_r[a] - r, q_c[a] - c
        if dc > 0:
            lo = max(lo, dr / dc)
        elif dc < 0:
            hi = min(hi, dr / dc)
        elif dr > 0:
            lo = np.inf
    return lo, hi
