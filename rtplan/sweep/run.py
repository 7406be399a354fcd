"""Run a study into its folder: the tasks not yet done, then the results table and summary."""

from __future__ import annotations

import os
import sys
import time
from dataclasses import dataclass
from pathlib import Path

from ..mdp.errors import OptionError, check_int
from .analyses import columns, rows_per_point
from .store import StudyFolder, table_bytes
from .study_file import Study
from .summary import figure_names, summary

FORMATS = ("csv", "parquet")       # the default first: what a run writes does not depend on
                                   # what happens to be installed

@dataclass(frozen=True)
class StudyRun:
    """What a run did: ``computed`` tasks now, ``resumed`` found done, the rows written."""

    points: int
    tasks: int
    computed: int
    resumed: int
    rows: int
    failed_rows: int
    seconds: float
    files: list[Path]


def check_options(workers: int, scheduler: str | None, fmt: str | None) -> str:
    """Validate the executor options; returns the table format (CSV unless ``fmt`` says
    otherwise)."""
    import importlib.util
    check_int("workers", workers, 1, 4096)
    if scheduler is not None and scheduler != "local-dask" and "://" not in scheduler:
        raise OptionError("scheduler", scheduler, "is not a scheduler address "
                          "(tcp://HOST:PORT) or local-dask")
    fmt = FORMATS[0] if fmt is None else fmt
    if fmt not in FORMATS:
        raise OptionError("format", fmt, f"is not a format (use {', '.join(FORMATS)})")
    if fmt == "parquet" and importlib.util.find_spec("pyarrow") is None:
        raise OptionError("format", fmt, "needs pyarrow, which is not installed: "
                          "pip install 'rtplan[parquet]'")
    return fmt


def output_names(study: Study, fmt: str) -> list[str]:
    """The files a run in format ``fmt`` writes into the study's folder (beside ``parts/``):
    the table of the other format, if an earlier run wrote one, is left alone."""
    return [f"results.{fmt}", "summary.md", *figure_names(study)]


def run_study(study: Study, out: str | Path, workers: int | None = None,
              scheduler: str | None = None, fmt: str | None = None,
              progress_enabled: bool | None = None) -> StudyRun:
    """Run what ``out`` lacks of ``study`` and write its results and summary there.

    Parameters
    ----------
    workers : int, optional
        Local worker processes (default: every core); 1 runs the tasks in this process.
        With ``scheduler="local-dask"``, the LocalCluster's workers.
    scheduler : str, optional
        A Dask scheduler's address, or ``local-dask``.
    fmt : {"csv", "parquet"}, optional
        The results table's format (default CSV; Parquet needs pyarrow, the extra
        ``[parquet]``).

    Raises
    ------
    ModelError
        For options out of their domain or a folder that cannot take the study, before any
        work.
    """
    from ..output.files import OutputFolder
    from ..output.progress import Progress
    workers = (os.cpu_count() or 1) if workers is None else workers
    fmt = check_options(workers, scheduler, fmt)
    folder = StudyFolder(out, study)
    table_name = f"results.{fmt}"
    outputs = OutputFolder(out, output_names(study, fmt))
    cols = columns(study)
    per_point = rows_per_point(study)
    finished = folder.done(cols, lambda c: len(study.chunk(c)) * per_point)
    todo = [c for c in range(study.n_chunks) if c not in finished]
    bar = Progress(study.n_points, f"sweep {study.name}", enabled=progress_enabled)
    bar(sum(len(study.chunk(c)) for c in finished))
    start = time.monotonic()
    count = {"done": 0}

    def done(chunk: int, rows: list[dict]) -> None:
        folder.write_part(chunk, rows, cols)
        count["done"] += 1
        bar(len(study.chunk(chunk)))

    try:
        if not todo:
            pass
        elif scheduler is not None:
            from .executors import run_dask
            run_dask(study, todo, done, scheduler, workers)
        elif workers == 1 or len(todo) == 1:
            from .executors import run_here
            run_here(study, todo, done)
        else:
            from .executors import run_local
            run_local(study, todo, done, min(workers, len(todo)), folder.parts)
    except BaseException as exc:
        if isinstance(exc, Exception):
            raise
        bar.close()          # an interrupt (Ctrl-C, SIGTERM): say what is kept
        have = len(finished) + count["done"]
        print(f"rtplan sweep: {have} of {study.n_chunks} tasks are in {folder.parts}; run "
              "the same command to resume", file=sys.stderr, flush=True)
        raise
    bar.close()
    seconds = time.monotonic() - start
    # the table is always read back from the parts, so a resumed run and a fresh one write
    # the same bytes (the parts hold each value exactly)
    rows = list(folder.rows())
    with outputs:
        outputs.add(table_name, table_bytes(rows, cols, fmt))
        text, figures = summary(study, rows, table_name, seconds if todo else None)
        outputs.add("summary.md", text)
        for name, data in figures.items():
            outputs.add(name, data)
        files = outputs.commit()
    return StudyRun(points=study.n_points, tasks=study.n_chunks, computed=count["done"],
                    resumed=len(finished), rows=len(rows),
                    failed_rows=sum(1 for r in rows if r.get("error")), seconds=seconds,
                    files=files)
