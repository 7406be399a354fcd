"""A progress bar on stderr: shown only when stderr is a terminal and not ``--quiet``."""

from __future__ import annotations

import sys
import threading
import time


class Progress:
    """A bar of ``total`` steps labelled ``label``; call it with the steps done. ``enabled``
    None means: when the stream is a terminal."""

    def __init__(self, total: int, label: str, enabled: bool | None = None, stream=None):
        self.stream = sys.stderr if stream is None else stream
        self.enabled = (self.stream.isatty() if enabled is None else enabled) and total > 0
        self.total, self.label, self.done = total, label, 0
        self.start = time.monotonic()
        self._lock = threading.Lock()
        self._draw()

    def __call__(self, n: int = 1) -> None:
        with self._lock:
            self.done = min(self.total, self.done + n)
            self._draw()

    def _draw(self) -> None:
        if not self.enabled:
            return
        width = 30
        filled = int(width * self.done / self.total)
        elapsed = time.monotonic() - self.start
        self.stream.write(f"\r{self.label} [{'#' * filled}{'.' * (width - filled)}] "
                          f"{self.done}/{self.total} {elapsed:5.1f}s")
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
