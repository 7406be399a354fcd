"""Plain-text tables."""

from __future__ import annotations

import math


def table(headers: list[str], rows: list[list], align: str | None = None) -> str:
    """A fixed-width text table; ``align`` has one letter per column, 'l' or 'r'."""
    cells = [[str(h) for h in headers]] + [[_cell(v) for v in row] for row in rows]
    widths = [max(len(r[i]) for r in cells) for i in range(len(headers))]
    align = align or "l" * len(headers)

    def line(r):
        return "  ".join(c.rjust(w) if a == "r" else c.ljust(w)
                         for c, w, a in zip(r, widths, align, strict=True)).rstrip()

    return "\n".join([line(cells[0]), line(["-" * w for w in widths])]
                     + [line(r) for r in cells[1:]])


def _cell(value) -> str:
    if isinstance(value, float):
        return number(value)
    return str(value)


def number(value: float, spec: str = ".6g") -> str:
    """``format(value, spec)`` without a sign on zero: a value that rounds to zero prints as
    ``0`` (or ``0.000``), never ``-0``."""
    if not math.isfinite(value):
        return str(value)
    text = format(value, spec)
    if text.startswith("-") and float(text) == 0.0:
        text = text[1:]
    return text
