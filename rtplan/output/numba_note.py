"""What a user should know about the numba-compiled functions: whether the first call will
compile them (tens of seconds, once per installation) or load them from numba's disk cache."""

from __future__ import annotations

import os
import sys
from pathlib import Path


def cached_on_disk(dispatcher) -> bool:
    """Whether numba's cache index of ``dispatcher`` (an ``@njit(cache=True)`` function) is on
    disk beside its module or in ``NUMBA_CACHE_DIR``: if not, its first call compiles it."""
    code = dispatcher.py_func.__code__
    source = Path(code.co_filename)
    index = (f"{source.stem}.{dispatcher.py_func.__qualname__}-{code.co_firstlineno}"
             f".py{sys.version_info.major}{sys.version_info.minor}.nbi")
    places = [source.parent / "__pycache__"]
    if os.environ.get("NUMBA_CACHE_DIR"):
        places += list(Path(os.environ["NUMBA_CACHE_DIR"]).rglob(source.parent.name))
    return any((place / index).exists() for place in places)


def first_call_note(dispatchers, what: str) -> str | None:
    """A note for the progress display if some of ``dispatchers`` will compile first."""
    if all(cached_on_disk(d) for d in dispatchers):
        return None
    return (f"compiling {what} (numba; once per installation, about 20 s; later runs load "
            "them from the disk cache)")
