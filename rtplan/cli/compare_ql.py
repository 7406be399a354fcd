"""``rtplan compare-ql``: Q-learning (the paper's protocol) against the exact optimum."""

from __future__ import annotations

import argparse

from ..ql.contract import VARIANTS
from .common import (
    add_model_option,
    add_output_folder,
    add_output_options,
    add_reward_option,
    load,
    progress_enabled,
    read_line,
    wrote_lines,
)


def add_parser(sub) -> None:
    """Add the subcommand to the subparsers ``sub``."""
    p = sub.add_parser(
        "compare-ql", help="Q-learning (the paper's protocol) against the exact optimum",
        description=(
            "Train the Q-learning variants with the paper's protocol (epochs x episodes, "
            "epsilon 0.1, alpha 0.05) and evaluate, exactly on the episodic model, the "
            "strategies they end with beside the exact optimum, the stationary optimum, the "
            "random strategy, always-easy and a clinician's rule. With --out, also the "
            "paper's Fig. 1 and Fig. 2, the exact value of the greedy strategy per epoch, and "
            "the Table-2 sessions of pi*' (CSV and Markdown)."))
    add_model_option(p)
    add_reward_option(p)
    p.add_argument("--variant", choices=(*VARIANTS, "all"), default="all",
                   help="which learner(s): revised (the paper's Algorithm 1), standard (the "
                        "forced step credited to no one), counter-aware (Q over (s, k)); "
                        "default all")
    p.add_argument("--seed", type=int, default=0, metavar="S",
                   help="first seed (default 0; the same seed gives the same numbers)")
    p.add_argument("--seeds", type=int, default=1, metavar="N",
                   help="independent runs, seeds SEED..SEED+N-1 (default 1)")
    p.add_argument("--epochs", type=int, default=1500, help="epochs (default 1500)")
    p.add_argument("--episodes", type=int, default=30, help="episodes per epoch (default 30)")
    p.add_argument("--threads", type=int, default=2, help="seeds run in parallel (default 2)")
    p.add_argument("--perception", action="store_true",
                   help="the robot perceives through the model's [perception] section: the "
                        "learners train on what it perceives, every row is scored acting on "
                        "perceptions, beside bounds on the best such strategy")
    p.add_argument("--accuracy", metavar="FACTOR=A,...", default=None,
                   help="with --perception: these factors perceived with one accuracy each "
                        "(replacing the model's matrix for them)")
    p.add_argument("--time-limit", type=float, default=10.0, metavar="SECONDS",
                   help="with --perception: seconds to refine the bounds (default 10)")
    p.add_argument("--bootstrap-ended", action="store_true",
                   help="bootstrap the target when the triggers run out, as at the round limit "
                        "(default: it is terminal, like a stop)")
    add_output_folder(p, "folder for figures and tables")
    add_output_options(p)
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """Compare, write the outputs as one set, print the table or the JSON."""
    from ..output.files import OutputFolder
    from ..output.jsonout import dumps
    from ..output.progress import Progress
    from ..paper.figures import output_files, output_names
    from ..ql.compare import compare
    from ..ql.protocol import ProtocolSettings
    model = load(args)
    variants = tuple(VARIANTS) if args.variant == "all" else (args.variant,)
    settings = ProtocolSettings(epochs=args.epochs, episodes=args.episodes,
                                last_n=min(600, args.epochs * args.episodes),
                                greedy_after=min(10, args.episodes),
                                boot_ended=args.bootstrap_ended)
    settings.validate()
    seeds = seed_range(args.seed, args.seeds)
    perception = _perception(args, model)
    out = OutputFolder(args.out, output_names(variants)) if args.out is not None else None
    with Progress(2 * len(variants) * len(seeds), "Q-learning runs and exact curves",
                  enabled=progress_enabled(args)) as bar:
        from ..output import numba_note
        from ..ql import loops
        note = numba_note.first_call_note((loops.train_epochs, loops.evaluate_epochs, loops.play),
                                   "the Q-learning loops")
        if note:
            bar.note(note)
        comparison = compare(model, args.reward, variants, seeds, settings,
                             threads=args.threads, progress=bar, perception=perception,
                             time_limit=args.time_limit)
    files = []
    if out is not None:
        with out:
            for name, content in output_files(comparison).items():
                out.add(name, content)
            files = out.commit()
    report = result_data(comparison, files)
    print(dumps(report) if args.json else render(report))
    return 0


def _perception(args: argparse.Namespace, model):
    """``--perception`` (with ``--accuracy``): the perception the learners act under, or
    None."""
    from ..mdp.errors import OptionError
    from ..model.perception import with_accuracies
    if not args.perception:
        if args.accuracy is not None:
            raise OptionError("accuracy", args.accuracy, "needs --perception")
        return None
    if not args.time_limit > 0:
        raise OptionError("time-limit", args.time_limit, "must be positive")
    base = model.factor_space
    if args.accuracy is not None:
        return with_accuracies(base, model.perception, args.accuracy)
    if model.perception is None:
        raise OptionError("perception", model.source, "the model has no [perception] "
                          "section; give --accuracy FACTOR=A,...")
    return model.perception


def seed_range(first: int, count: int) -> list[int]:
    """Seeds ``first .. first + count - 1``, checked (``--seed``, ``--seeds``)."""
    from ..mdp.errors import check_int
    from ..ql.protocol import check_seed
    check_seed(first)
    check_int("seeds", count, 1, 100_000)
    check_seed(first + count - 1)
    return list(range(first, first + count))


def result_data(c, files) -> dict:
    """What ``compare-ql --json`` prints."""
    return {
        "read": [c.model.source], "wrote": [str(f) for f in files],
        "model": c.model.name, "source": c.model.source, "reward": c.reward_set,
        "good_measure": c.model.good_measure, "settings": vars(c.settings).copy(),
        "seeds": [r.seed for r in next(iter(c.runs.values()))] if c.runs else [],
        "rows": [r.as_dict() for r in c.rows],
        "within_one_percent_epoch": {v: c.within_one_percent(v) for v in c.curves},
        "exact_value_curve": {v: {"epochs": c.curve_epochs,
                                  "mean": c.curves[v][:, :, 0].mean(axis=0)}
                              for v in c.curves},
        "distinct_greedy_strategies_last": {v: [r.distinct_last for r in runs]
                                            for v, runs in c.runs.items()},
        "notes": c.notes,
    }


def render(r: dict) -> str:
    """The report as a text table and a few lines."""
    from ..output.tables import number, table
    head = (f"rtplan compare-ql: {read_line(*r['read'])} (model {r['model']}), reward "
            f"{r['reward']}, "
            f"{r['settings']['epochs']} epochs x {r['settings']['episodes']} episodes, "
            f"seeds {r['seeds']}; every number is an exact evaluation on the episodic model")

    def cell(row, key, fmt):
        text = format(row[key], fmt) if row[key] is not None else "-"
        if row.get("sd") and key in row["sd"] and row.get("seeds", 1) > 1:
            text += " ± " + format(row["sd"][key], fmt)
        return text

    rows = [[row["name"], cell(row, "value_undiscounted", ".2f"), cell(row, "value", ".3f"),
             number(row['gap_pct'], ".2f"), cell(row, "p_stop", ".3f"),
             cell(row, "expected_rounds", ".2f"), cell(row, f"expected_{r['good_measure']}", ".2f"),
             cell(row, "bad_share", ".3f"),
             cell(row, "differs", ".1f") if row["differs"] is not None else "-"]
            for row in r["rows"]]
    lines = [head, "", table(["strategy", "return", "value (disc.)", "gap %", "P(stop)",
                              "rounds", "RR" if r["good_measure"] == "rr" else "good",
                              "bad share", "differs"], rows, "lrrrrrrrr")]
    lines.append("")
    for v, epochs in r["within_one_percent_epoch"].items():
        lines.append(f"{v}: the exact value of the greedy strategy first comes within 1 % of "
                     f"its final value at epoch {epochs}; distinct greedy strategies in the "
                     f"last {r['settings']['last_n']} sessions: "
                     f"{r['distinct_greedy_strategies_last'][v]}")
    lines += [f"note: {note}" for note in r["notes"]]
    if r["wrote"]:
        lines += ["", *wrote_lines(r["wrote"])]
    return "\n".join(lines)
