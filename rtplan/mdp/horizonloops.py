"""The compiled loop of :func:`rtplan.pwd.evaluate.values_of_strategies` (its own module: importing
it imports numba)."""

from __future__ import annotations

import numpy as np
from numba import njit, prange


@njit(parallel=True, cache=True, nogil=True, error_model="numpy")
def forward_values(indptr, indices, data, row_reward, rows, initial, horizon,
                   gamma):  # pragma: no cover - compiled
    """Per strategy b (``rows[b, x]``: its kernel row in state x, every round): the
    discounted and undiscounted expected reward of ``horizon`` rounds from ``initial``, by the
    forward pass of state distributions (parallel over strategies)."""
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
