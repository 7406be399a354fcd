"""CSV text from columns of small vocabularies, written by a compiled loop.

Each column is given as integer codes into a list of strings (-1: an empty field). Every
vocabulary entry is encoded once; a numba loop then copies each row's entries into one byte
array, so no Python object is made per row (4·10^6 rows of a session log: ~0.4 s in the
loop, ~1.8 s for :func:`rtplan.data.simulated.log_csv` in all, measured here).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

Column = tuple[np.ndarray, Sequence[str]]    # codes, vocabulary


def csv_bytes(header: Sequence[str], columns: Sequence[Column]) -> bytes:
    """The CSV text (UTF-8) of ``columns`` under ``header``. Vocabulary entries must not need
    quoting (no comma, quote or line break): they are names and numbers."""
    if len(header) != len(columns):
        raise ValueError("one header name per column")
    n = len(columns[0][0]) if columns else 0
    chars, starts = [], [0]
    entries = np.empty((len(columns), n), dtype=np.int32)     # into one table of all entries
    length = np.full(n, len(columns), dtype=np.int64)         # the commas and the newline
    for c, (column, vocabulary) in enumerate(columns):
        words = [w.encode() for w in vocabulary]
        if any(b"," in w or b'"' in w or b"\n" in w or b"\r" in w for w in words):
            raise ValueError("a vocabulary entry needs quoting")
        first = len(starts) - 1
        chars += [*words, b""]                                  # the last: an empty field
        sizes = np.array([len(w) for w in words] + [0], dtype=np.int64)
        starts += list(starts[-1] + np.cumsum(sizes))
        column = np.asarray(column)
        entries[c] = np.where(column < 0, len(words), column) + first
        length += sizes[entries[c] - first]
    table = np.frombuffer(b"".join(chars), dtype=np.uint8)
    bounds = np.array(starts, dtype=np.int64)
    out = np.empty(int(length.sum()), dtype=np.uint8)
    from .csvloop import write_rows  # numba: imported only when a log is written
    write_rows(out, table, bounds, entries)
    return (",".join(header) + "\n").encode() + out.tobytes()
