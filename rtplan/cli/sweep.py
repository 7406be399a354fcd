"""``rtplan sweep STUDY.toml --out DIR``: a study of many points (rtplan.sweep)."""

from __future__ import annotations

import argparse

from .common import add_output_folder, add_output_options, read_line, wrote_lines


def add_parser(sub) -> None:
    """Add the subcommand to the subparsers ``sub``."""
    p = sub.add_parser(
        "sweep", help="run a study: many points, resumable, locally or on Dask",
        description=(
            "Run the study file's points (a grid, or Latin-hypercube/Sobol' draws over ranges) "
            "x seeds x analyses (solve, constrained, check, compare-ql, sensitivity). Each "
            "finished task is written under DIR/parts/ at once; rerunning the same command "
            "resumes. DIR gets results.csv (results.parquet with --format parquet), "
            "summary.md and its figures."))
    p.add_argument("study", metavar="STUDY.toml", help="the study file")
    add_output_folder(p, "the study's folder", required=True)
    p.add_argument("--workers", type=int, default=None,
                   help="local worker processes (default: every core; 1: this process)")
    p.add_argument("--scheduler", metavar="ADDRESS", default=None,
                   help="a Dask scheduler (tcp://HOST:8786) or local-dask (a LocalCluster of "
                        "--workers processes); needs the extra [dask]")
    p.add_argument("--format", choices=("csv", "parquet"), default="csv",
                   help="the results table: csv (default) or parquet (needs the extra "
                        "[parquet], pyarrow)")
    add_output_options(p)
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """Read the study, run what its folder lacks, report."""
    from ..output.files import OutputFolder
    from ..output.jsonout import dumps
    from ..output.tables import table
    from ..sweep.run import check_options, output_names, run_study
    from ..sweep.store import StudyFolder
    from ..sweep.study_file import read_study
    from .common import progress_enabled
    fmt = check_options(1 if args.workers is None else args.workers, args.scheduler,
                        args.format)
    study = read_study(args.study)
    StudyFolder(args.out, study)                # the folder, checked before any output
    OutputFolder(args.out, output_names(study, fmt))
    read = [study.source, *study.model_files]
    if not args.json:
        print(f"rtplan sweep: {read_line(*read)}; {study.n_points} points, {study.n_chunks} "
              f"task{'s' if study.n_chunks != 1 else ''}", flush=True)
    done = run_study(study, args.out, args.workers, args.scheduler, fmt,
                     progress_enabled(args))
    wrote = [str(p) for p in done.files]
    data = {"read": read, "wrote": wrote,
            "study": study.source, "digest": study.digest, "points": done.points,
            "tasks": done.tasks, "computed": done.computed, "resumed": done.resumed,
            "rows": done.rows, "failed_rows": done.failed_rows,
            "seconds": round(done.seconds, 3)}
    if args.json:
        print(dumps(data))
    else:
        print(table(["", ""], [["tasks computed now", done.computed],
                               ["tasks found done (resumed)", done.resumed],
                               ["rows", done.rows], ["rows with an error", done.failed_rows],
                               ["seconds", f"{done.seconds:.1f}"]], align="lr"))
        print("\n".join(wrote_lines(wrote)))
    return 0
