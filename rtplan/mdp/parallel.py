"""Worker threads for the compiled loops (which release the GIL), stopped promptly on an
interrupt: a plain ``with ThreadPoolExecutor()`` would run every queued task to the end before
a Ctrl-C could take effect."""

from __future__ import annotations

from collections.abc import Iterator
from concurrent.futures import ThreadPoolExecutor
from contextlib import contextmanager


@contextmanager
def worker_pool(workers: int) -> Iterator[ThreadPoolExecutor]:
    """A thread pool of ``workers`` threads. On success it waits for its tasks, as usual; when
    the block raises (an interrupt, an error), the queued tasks are cancelled and it does not
    wait for the running ones (a running compiled loop cannot be stopped; the process is about
    to report the fault and exit)."""
    pool = ThreadPoolExecutor(max_workers=max(1, workers))
    try:
        yield pool
    except BaseException:
        pool.shutdown(wait=False, cancel_futures=True)
        raise
    pool.shutdown(wait=True)
