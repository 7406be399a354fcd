"""Who runs a study's tasks: this process, local worker processes, or a Dask cluster.

Each executor calls ``done(chunk, rows)`` in the calling process as each task returns, in
whatever order they finish; the rows of a task do not depend on who ran it, so the results
are the same bit for bit. A task whose worker dies is run again elsewhere: the local pool
starts new workers and re-runs the tasks that were running (marked by a file each one
touches when it starts), Dask re-runs it on another worker (the scheduler's
``allowed-failures``). A task that takes its worker down :data:`MAX_ATTEMPTS` times becomes
rows that carry the error, so that one bad point cannot stop a study.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

from ..mdp.errors import OptionError
from .analyses import failed_rows, run_chunk
from .study_file import Study

MAX_ATTEMPTS = 3
Done = Callable[[int, list[dict[str, Any]]], None]


def run_here(study: Study, todo: list[int], done: Done) -> None:
    """Every task in this process, in order (``--workers 1``)."""
    for c in todo:
        done(c, run_chunk(study, c))


def _ignore_interrupts() -> None:
    """In a local worker: Ctrl-C reaches the whole process group, but only the process that
    runs the study acts on it (it stops the pool and keeps the whole parts)."""
    import signal
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _run_marked(study: Study, chunk: int, marks: str) -> list[dict[str, Any]]:
    """:func:`run_chunk`, with a file that says the task started (and in which process)."""
    mark = Path(marks) / f".started-{chunk:06d}"
    mark.write_text(str(os.getpid()))
    try:
        return run_chunk(study, chunk)
    finally:          # a worker that dies leaves the mark: that is how its task is known
        mark.unlink(missing_ok=True)


def run_local(study: Study, todo: list[int], done: Done, workers: int, marks: Path) -> None:
    """The tasks on ``workers`` local processes (forkserver: no state inherited from this
    process's threads), re-running those whose worker died."""
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor, as_completed
    from concurrent.futures.process import BrokenProcessPool

    attempts = dict.fromkeys(todo, 0)
    pending = list(todo)
    context = multiprocessing.get_context("forkserver")
    while pending:
        for m in marks.glob(".started-*"):
            m.unlink()
        broken = []
        pool = ProcessPoolExecutor(max_workers=workers, mp_context=context,
                                   initializer=_ignore_interrupts)
        try:
            futures = {pool.submit(_run_marked, study, c, str(marks)): c for c in pending}
            for f in as_completed(futures):
                c = futures[f]
                try:
                    rows = f.result()
                except BrokenProcessPool:
                    broken.append(c)
                    continue
                done(c, rows)
        finally:
            pool.shutdown(wait=True, cancel_futures=True)
        started = {int(m.name.split("-")[1]) for m in marks.glob(".started-*")}
        pending = []
        for c in sorted(broken):
            if c in started:          # it was running when the worker died
                attempts[c] += 1
            if attempts[c] >= MAX_ATTEMPTS:
                done(c, failed_rows(study, c, f"the worker running this task died "
                                              f"{attempts[c]} times"))
            else:
                pending.append(c)


def run_dask(study: Study, todo: list[int], done: Done, scheduler: str, workers: int) -> None:
    """The tasks on a Dask cluster: ``scheduler`` is a scheduler's address
    (``tcp://host:8786``) or ``local-dask`` (a ``LocalCluster`` of ``workers`` processes)."""
    try:
        from distributed import Client, LocalCluster, as_completed
    except ImportError:
        raise OptionError("scheduler", scheduler, "needs dask.distributed, which is not "
                          "installed: pip install 'rtplan[dask]'") from None
    cluster = None
    try:
        if scheduler == "local-dask":
            cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                                   dashboard_address=None)
            client = Client(cluster)
        else:
            client = Client(scheduler, timeout="10s")
    except OSError as exc:
        raise OptionError("scheduler", scheduler, f"cannot be reached ({exc})") from None
    try:
        shared = client.scatter(study, broadcast=True)
        futures = {client.submit(run_chunk, shared, c, key=f"rtplan-{study.digest[:16]}-{c}",
                                 pure=False, retries=MAX_ATTEMPTS - 1): c for c in todo}
        for f in as_completed(futures):
            c = futures[f]
            try:
                rows = f.result()
            except Exception as exc:        # a task the cluster gave up on (KilledWorker, ...)
                rows = failed_rows(study, c, f"the cluster could not run this task "
                                             f"({type(exc).__name__}: {exc})")
            done(c, rows)
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
