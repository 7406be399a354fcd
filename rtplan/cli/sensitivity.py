"""``rtplan sensitivity``: which probabilities matter, how far they may be wrong, and what the
strategy is worth if they are."""

from __future__ import annotations

import argparse

from .common import (
    add_model_option,
    add_output_folder,
    add_output_options,
    add_reward_option,
    add_seed_option,
    load,
    progress_enabled,
    read_line,
    wrote_lines,
)


def add_parser(sub) -> None:
    """Add the subcommand to the subparsers ``sub``."""
    p = sub.add_parser(
        "sensitivity", help="sensitivity of the optimum to the transition probabilities",
        description=(
            "Exact sensitivity report: derivatives of the optimal value and of P(stop) with "
            "respect to every knob and transition probability (adjoint formula), decision "
            "margins, switching points (exact re-solves and bisection), the distribution of "
            "the optimum over models drawn from Dirichlet(C x nominal row), and robust "
            "values over L1 balls. Writes DIR/report.md, DIR/report.html, DIR/report.json "
            "and PNG figures; prints the headline table."))
    add_model_option(p)
    add_reward_option(p)
    p.add_argument("--samples", type=int, default=1000, metavar="N",
                   help="models drawn for the uncertainty section (default 1000; 0: none)")
    p.add_argument("--posterior", action="store_true",
                   help="draw the models from the posterior a fitted model records (rtplan "
                        "fit), and rank rows by their share of the value's posterior variance")
    p.add_argument("--concentration", type=float, default=50.0, metavar="C",
                   help="Dirichlet concentration: each row as if estimated from C observations "
                        "(default 50)")
    p.add_argument("--radius", type=float, nargs="+", default=[0.05, 0.1, 0.2], metavar="RHO",
                   help="L1 radii for the robust values (default 0.05 0.1 0.2)")
    add_seed_option(p, "seed of the draws")
    p.add_argument("--no-switching", action="store_true",
                   help="skip the switching points (the slowest section)")
    add_output_folder(p, "folder for the report: report.md, report.html, report.json and the "
                         "PNG figures", default="sensitivity_report")
    add_output_options(p)
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """Analyse, write the report as one set, print the headline table or report.json."""
    from ..output.files import OutputFolder
    from ..output.jsonout import dumps
    from ..output.progress import Progress
    from ..sensitivity import render as report
    from ..sensitivity.analysis import analyse, check_settings, progress_total
    model = load(args)
    radii = tuple(args.radius)
    check_settings(args.samples, args.concentration, radii, args.seed)
    out = OutputFolder(args.out, report.FILES)
    work = progress_total(model, args.samples, not args.no_switching)
    with Progress(work, "sensitivity", enabled=progress_enabled(args), counts=False) as bar:
        if args.samples:
            from ..mdp.tabular import sweep_many
            from ..output import numba_note
            note = numba_note.first_call_note((sweep_many,),
                                              "the batched solver of the drawn models")
            if note:
                bar.note(note)
        result = analyse(model, args.reward, args.samples, args.concentration, radii,
                         args.seed, not args.no_switching, progress=bar,
                         posterior=args.posterior)
    with out:
        for name, content in report.files(result).items():
            out.add(name, content)
        files = out.commit()
    data = {"read": [model.source], "wrote": [str(f) for f in files], **result.data}
    print(dumps(data) if args.json else render(data))
    return 0


def render(data: dict) -> str:
    """The headline table and the summary."""
    from ..output.tables import number, table
    lines = [f"rtplan sensitivity: {read_line(*data['read'])} (model {data['model']}), reward "
             f"{data['reward']}; optimal value "
             f"{data['nominal']['value']:.4f}, P(stop) {data['nominal']['p_stop']:.4f}", ""]
    lines.append(table(["action", "state", "from", "to", "dV/dp", "dP(stop)/dp"],
                       [[d["action"], d["state"], d["from"], d["to"], number(d['dvalue'], ".3f"),
                         number(d['dp_stop'], ".4f")] for d in data["top_directions"][:10]],
                       "llllrr"))
    if "posterior" in data:
        lines += ["", "share of the optimal value's posterior variance, by row:",
                  table(["action", "state", "observations (C + N)", "share"],
                        [[r["action"], r["state"], number(r["concentration"], ".6g"),
                          f"{100 * r['share']:.1f} %"] for r in data["posterior"]["rows"][:10]],
                        "llrr")]
    if "samples" in data:
        s = data["samples"]
        drawn = "the posterior" if s["concentration"] == "posterior" \
            else f"C = {s['concentration']:g}"
        lines += ["", f"over {s['n']} models ({drawn}): optimal value "
                  f"median {s['value'][2]:.3f} "
                  f"(90 % in [{s['value'][0]:.3f}, {s['value'][4]:.3f}]),"
                  f" mean regret of the nominal strategy {s['regret']['mean']:.3f}"]
    lines += ["", data["summary"], "", *wrote_lines(data["wrote"])]
    return "\n".join(lines)
