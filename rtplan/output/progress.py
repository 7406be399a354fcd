"""A progress bar on stderr: shown only when stderr is a terminal and not ``--quiet``.

Its units should reflect time: a caller whose steps cost very different amounts gives each
its weight (e.g. its expected seconds), so that the bar and the time-left estimate move at the
pace of the work. Redrawing is limited to ten times a second, so a loop may tick it every
step.
"""

from __future__ import annotations

import sys
import threading
import time

REDRAW_SECONDS = 0.1


class Progress:
    """A bar of ``total`` units labelled ``label``; call it with the units done.

    Parameters
    ----------
    total : float
        The work, in any unit (steps, or expected seconds).
    label : str
    enabled : bool, optional
        None: when the stream is a terminal.
    stream : text stream, optional
        Default ``sys.stderr``.
    counts : bool
        Show ``done/total`` as whole steps (True), or a percentage (False, for weights).
    """

    def __init__(self, total: float, label: str, enabled: bool | None = None, stream=None,
                 counts: bool = True):
        self.stream = sys.stderr if stream is None else stream
        self.enabled = (self.stream.isatty() if enabled is None else enabled) and total > 0
        self.total, self.label, self.done, self.counts = total, label, 0.0, counts
        self.start = time.monotonic()
        self._drawn = -1.0
        self._lock = threading.Lock()
        self._draw(force=True)

    def __call__(self, n: float = 1) -> None:
        with self._lock:
            self.done = min(self.total, self.done + n)
            self._draw(force=self.done >= self.total)

    def grow(self, n: float) -> None:
        """Add ``n`` units to the total: for work that finds more of itself as it goes (each
        edge of a Pareto front split makes two more to try)."""
        with self._lock:
            self.total += n
            self._draw()

    def note(self, text: str) -> None:
        """A line of its own above the bar (e.g. what is slow the first time)."""
        if self.enabled:
            with self._lock:
                self.stream.write(f"\r{text}\n")
                self._draw(force=True)

    def _draw(self, force: bool = False) -> None:
        if not self.enabled:
            return
        now = time.monotonic()
        if not force and now - self._drawn < REDRAW_SECONDS:
            return
        self._drawn = now
        width = 30
        share = self.done / self.total
        filled = int(width * share)
        elapsed = now - self.start
        amount = (f"{self.done:.0f}/{self.total:.0f}" if self.counts
                  else f"{100 * share:.0f}%")
        left = ""
        if 0 < share < 1 and elapsed > 1.0:
            left = f", ~{elapsed * (1 - share) / share:.0f}s left"
        self.stream.write(f"\r{self.label} [{'#' * filled}{'.' * (width - filled)}] "
                          f"{amount} {elapsed:5.1f}s{left}")
        self.stream.flush()

    def close(self) -> None:
        """End the bar's line."""
        if self.enabled:
            self.stream.write("\n")
            self.stream.flush()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
