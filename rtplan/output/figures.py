"""Figures: matplotlib is imported only when a figure is drawn (the command line's start-up never
pays for it), always with the non-interactive Agg backend; a figure is rendered to PNG bytes so
that it is written with the rest of its output set (:mod:`rtplan.output.files`)."""

from __future__ import annotations

import io
from typing import Any


def pyplot() -> Any:
    """``matplotlib.pyplot`` on the Agg backend."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def png(fig: Any, dpi: int = 120, tight: bool = True) -> bytes:
    """The figure as PNG bytes, the figure then closed: cropped to what is drawn
    (``tight``), or at exactly its size times ``dpi`` (a figure laid out for one width)."""
    buffer = io.BytesIO()
    try:
        fig.savefig(buffer, format="png", dpi=dpi, bbox_inches="tight" if tight else None)
    finally:
        pyplot().close(fig)
    return buffer.getvalue()
