"""The compiled loops of the finite-horizon engine (:mod:`rtplan.mdp.horizon`), over the
kernel's CSR rows (their own module: importing it imports numba). Each is the plain loop of a
numpy computation of :class:`~rtplan.mdp.horizon.FiniteHorizon`, which documents it:

* :func:`forward_values`: :meth:`FiniteHorizon.values_of`, the forward pass of many
  strategies;
* :func:`distribution_pass`: :meth:`FiniteHorizon.distributions` of a deterministic
  strategy, round by round;
* :func:`scalarised_pass`: :meth:`FiniteHorizon.scalarised`, the backward induction of
  ``V_R - lam V_C`` with its tie-break and the range of multipliers it proves;
* :func:`fixed_pass`: :meth:`FiniteHorizon.optimum_within`, the backward induction of many
  partly fixed strategies (the bounds and exact values of the rule search);
* :func:`total_pass`: the optimum of a reward over k steps from a terminal value (the
  properties ``R [C<=k]``, ``R [I=k]``);
* :func:`optimum_pass`: :meth:`FiniteHorizon.optimum` over every state (no ``active``);
* :func:`acyclic_pass`: a model whose only cycles are absorbing states, solved in one pass
  over its states, successors first (the unbounded properties of :mod:`rtplan.mdp.props`);
* :func:`multiplier_range`, shared with the tabular fast path (:mod:`rtplan.mdp.tabular`).
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange


@njit(parallel=True, cache=True, nogil=True, error_model="numpy")
def forward_values(csr, row_reward, rows, initial, horizon, gamma):  # pragma: no cover - compiled
    """Per strategy b (``rows[b, x]``: its kernel row in state x, every round): the
    discounted and undiscounted expected reward of ``horizon`` rounds from ``initial``, by the
    forward pass of state distributions (parallel over strategies)."""
    indptr, indices, data = csr.indptr, csr.indices, csr.data
    B, n = rows.shape
    out = np.zeros((B, 2))
    for b in prange(B):
        # two distributions, this round's and the next, by parity (swapping arrays inside a
        # parallel loop does not compile to what it says)
        d = np.zeros((2, n))
        d[0, initial] = 1.0
        disc = 1.0
        for t in range(horizon):
            now, nxt = t % 2, (t + 1) % 2
            d[nxt, :] = 0.0
            got = 0.0
            for x in range(n):
                mass = d[now, x]
                if mass == 0.0:
                    continue
                r = rows[b, x]
                got += mass * row_reward[r]
                for e in range(indptr[r], indptr[r + 1]):
                    d[nxt, indices[e]] += mass * data[e]
            out[b, 0] += disc * got
            out[b, 1] += got
            disc *= gamma
    return out


@njit(cache=True, nogil=True)
def distribution_pass(csr, rows, initial, out):  # pragma: no cover - compiled
    """``out[t]`` (zeroed by the caller, shape (horizon + 1, n)): the distribution of the
    state after t rounds from ``initial``, each state taking row ``rows[t, x]``."""
    indptr, indices, data = csr.indptr, csr.indices, csr.data
    out[0, initial] = 1.0
    for t in range(out.shape[0] - 1):
        for x in range(out.shape[1]):
            mass = out[t, x]
            if mass == 0.0:
                continue
            r = rows[t, x]
            for e in range(indptr[r], indptr[r + 1]):
                out[t + 1, indices[e]] += mass * data[e]


@njit(cache=True, nogil=True)
def scalarised_pass(csr, reward, cost, gamma, horizon, active, lam, cheapest, tie,
                    initial):  # pragma: no cover - compiled
    """Backward induction of ``max V_R - lam V_C`` (``cheapest``: of ``max -V_C``) with the
    lexicographic tie-break of :meth:`rtplan.mdp.horizon.FiniteHorizon.scalarised`: among
    the rows within ``tie * max(1, max |best|)`` of the round's best, the lower cost (the
    higher reward).
    Returns the chosen rows (horizon, n), V_R, V_C at ``initial`` and a range of multipliers
    for which those rows stay optimal: where each beats the other rows of its state on the
    strategy's own values, in every state of every round the start can reach (whatever the
    strategy; the check of backward induction, so it proves optimality)."""
    row_start, indptr, indices, data = csr.row_start, csr.indptr, csr.indices, csr.data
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


@njit(parallel=True, cache=True, nogil=True)
def fixed_pass(csr, reward, cost, gamma, horizon, active, lam, fixed,
               initial):  # pragma: no cover - compiled
    """Per strategy b, the backward induction of ``max V_R - lam V_C`` in which the rows
    ``fixed[b, t, x] >= 0`` are imposed and every other (t, x) is free (parallel over b).
    Returns (B, 2): V_R and V_C at ``initial`` of the scalarised optimum (ties to the first
    row). With every deciding (t, x) fixed it is the exact evaluation of that strategy."""
    row_start, indptr, indices, data = csr.row_start, csr.indptr, csr.indices, csr.data
    n = row_start.size - 1
    B = fixed.shape[0]
    out = np.zeros((B, 2))
    for b in prange(B):
        # this round's and the next round's values, by parity (see forward_values)
        v_r, v_c = np.zeros((2, n)), np.zeros((2, n))
        for t in range(horizon - 1, -1, -1):
            g = gamma ** t
            now, nxt = t % 2, (t + 1) % 2
            for x in range(n):
                if not active[t, x]:
                    continue
                first, last = row_start[x], row_start[x + 1]
                if fixed[b, t, x] >= 0:
                    first, last = fixed[b, t, x], fixed[b, t, x] + 1
                best, best_r, best_c = -np.inf, 0.0, 0.0
                for r in range(first, last):
                    a, c = g * reward[r], cost[r]
                    for e in range(indptr[r], indptr[r + 1]):
                        a += data[e] * v_r[nxt, indices[e]]
                        c += data[e] * v_c[nxt, indices[e]]
                    q = a - lam * c
                    if q > best:
                        best, best_r, best_c = q, a, c
                v_r[now, x], v_c[now, x] = best_r, best_c
        out[b, 0], out[b, 1] = v_r[0, initial], v_c[0, initial]
    return out


@njit(parallel=True, cache=True, nogil=True)
def total_pass(csr, reward, gamma, steps, terminal, maximise, policy):  # pragma: no cover
    """``steps`` rounds of ``v <- opt_r reward[r] + gamma * sum_j P(j | r) v(j)`` from
    ``terminal``, the first best row of each state in each round written into ``policy``
    (shape (>= steps, n)); returns the values after them (:func:`rtplan.mdp.props.finite.total`
    without a strategy: ``R [C<=k]``, ``R [Cdiscount=g]``, ``R [I=k]``)."""
    row_start, indptr, indices, data = csr.row_start, csr.indptr, csr.indices, csr.data
    n = row_start.size - 1
    v = terminal.copy()
    nxt = np.empty(n)
    for t in range(steps - 1, -1, -1):
        for x in prange(n):
            best, pick = -np.inf if maximise else np.inf, row_start[x]
            for r in range(row_start[x], row_start[x + 1]):
                q = 0.0
                for e in range(indptr[r], indptr[r + 1]):
                    q += data[e] * v[indices[e]]
                q = reward[r] + gamma * q
                if (q > best) if maximise else (q < best):
                    best, pick = q, r
            nxt[x] = best
            policy[t, x] = pick
        v, nxt = nxt, v
    return v


@njit(parallel=True, cache=True, nogil=True)
def optimum_pass(csr, reward, gamma, minimise, values, policy):  # pragma: no cover
    """:meth:`FiniteHorizon.optimum` without ``active``: ``values[t] = opt_r reward[r] +
    gamma * sum_j P(j | r) values[t + 1, j]`` for t = T-1 .. 0 (``values[T]`` given), the
    first best row of each state in each round written into ``policy`` (shape (T, n))."""
    row_start, indptr, indices, data = csr.row_start, csr.indptr, csr.indices, csr.data
    n = row_start.size - 1
    for t in range(policy.shape[0] - 1, -1, -1):
        v = values[t + 1]
        for x in prange(n):      # the states of a round are independent
            best, pick = np.inf if minimise else -np.inf, row_start[x]
            for r in range(row_start[x], row_start[x + 1]):
                q = 0.0
                for e in range(indptr[r], indptr[r + 1]):
                    q += data[e] * v[indices[e]]
                q = reward[r] + gamma * q
                if (q < best) if minimise else (q > best):
                    best, pick = q, r
            values[t, x] = best
            policy[t, x] = pick


@njit(cache=True, nogil=True)
def acyclic_pass(csr, order, fixed, fixed_value, reward, gamma, maximise):  # pragma: no cover
    """``v[s] = fixed_value[s]`` where ``fixed``, else ``opt_r reward[r] + gamma sum_j
    P(j | r) v[j]``, for the states in ``order`` (each after its successors), and the first
    row that attains it (the state's first row where fixed). Entries of probability 0 are
    skipped, so that an infinite value spreads only along real transitions."""
    row_start, indptr, indices, data = csr.row_start, csr.indptr, csr.indices, csr.data
    n = fixed.size
    v = np.zeros(n)
    rows = row_start[:-1].copy()
    for s in order:
        if fixed[s]:
            v[s] = fixed_value[s]
            continue
        best = -np.inf if maximise else np.inf
        for r in range(row_start[s], row_start[s + 1]):
            acc = 0.0
            for j in range(indptr[r], indptr[r + 1]):
                if data[j] > 0.0:
                    acc += data[j] * v[indices[j]]
            q = reward[r] + gamma * acc
            if (q > best) if maximise else (q < best):
                best = q
                rows[s] = r
        v[s] = best
    return v, rows
