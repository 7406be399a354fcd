"""The compiled loop of :mod:`rtplan.output.csvcodes` (its own module: importing it imports
numba, which only writing a log needs)."""

from __future__ import annotations

from numba import njit


@njit(cache=True, nogil=True)
def write_rows(out, table, bounds, entries):  # pragma: no cover - compiled
    """Copy entry ``entries[c, i]`` (bytes ``table[bounds[e]:bounds[e + 1]]``) of every row
    i and column c into ``out``, with commas between columns and a newline after each row."""
    at = 0
    n_columns, n = entries.shape
    for i in range(n):
        for c in range(n_columns):
            e = entries[c, i]
            for k in range(bounds[e], bounds[e + 1]):
                out[at] = table[k]
                at += 1
            out[at] = 10 if c == n_columns - 1 else 44          # newline, comma
            at += 1
