"""The explorer's background computations (the Pareto front, the readable rule: seconds, not
milliseconds), each in a process of its own so that a newer change can cancel it.

A job belongs to a page (its ``tab``, a random id each page makes) and a kind; starting a job
of the same tab and kind terminates the one still running, whose request then answers that
it was superseded. Jobs of other tabs, or other kinds, run on. The server keeps nothing else:
when a job ends, its process and its entry are gone. The processes are forked from a fork
server (:mod:`multiprocessing`), the model and the answer pickled across.
"""

from __future__ import annotations

import multiprocessing
import threading
from collections.abc import Callable
from typing import Any

MAX_RUNNING = 8         # processes at once, over every tab: more are refused (a 429)
PRELOAD = ("rtplan.explore.api", "rtplan.checking.pareto", "rtplan.explain.report")


class Superseded(Exception):
    """A newer job of the same tab and kind took this one's place (or the server stopped)."""


class Busy(Exception):
    """Too many jobs run at once."""


def _run(send, compute: Callable[..., Any], args: tuple) -> None:
    """In the job's process: the answer, or the fault it raised, back through the pipe."""
    try:
        send.send(("done", compute(*args)))
    except Exception as exc:        # the parent re-raises it: a fault of the request
        send.send(("raised", exc))
    finally:
        send.close()


class Jobs:
    """The jobs running, one per (tab, kind) (see the module docstring)."""

    def __init__(self):
        self._lock = threading.Lock()
        self._running: dict[tuple[str, str], multiprocessing.process.BaseProcess] = {}
        # not fork: the server has threads, and a child forked while one of them holds a lock
        # (malloc's, a logger's) can hang on it. A fork server is one clean process that
        # has imported the jobs' modules once; each job is forked from it.
        self._context = multiprocessing.get_context("forkserver")
        self._context.set_forkserver_preload(list(PRELOAD))

    def run(self, tab: str, kind: str, compute: Callable[..., Any], *args) -> Any:
        """``compute(*args)`` in a process of its own; blocks until it answers (then its
        answer, or the exception it raised) or a newer job of ``(tab, kind)`` cancels it
        (:class:`Superseded`)."""
        receive, send = self._context.Pipe(duplex=False)
        process = self._context.Process(target=_run, args=(send, compute, args), daemon=True)
        key = (tab, kind)
        with self._lock:
            older = self._running.pop(key, None)
            if older is not None:
                older.terminate()
            elif len(self._running) >= MAX_RUNNING:
                raise Busy(f"{MAX_RUNNING} computations are running")
            process.start()
            self._running[key] = process
        send.close()
        try:
            status, result = receive.recv()
        except EOFError:                # terminated before it answered
            raise Superseded() from None
        finally:
            receive.close()
            with self._lock:
                if self._running.get(key) is process:
                    del self._running[key]
            process.join()
        if status == "raised":
            raise result
        return result

    def cancel(self, tab: str, kind: str) -> None:
        """Terminate the job of ``(tab, kind)``, if one runs (its page went away)."""
        with self._lock:
            process = self._running.pop((tab, kind), None)
        if process is not None:
            process.terminate()

    def stop(self) -> None:
        """Terminate every job (the server is shutting down)."""
        with self._lock:
            for process in self._running.values():
                process.terminate()
            self._running.clear()
