"""``rtplan sensitivity``: which probabilities matter, how far they may be wrong, and what the
strategy is worth if they are."""

from __future__ import annotations

import argparse

from ..errors import ModelError
from .common import add_model_option, add_reward_option, load, out_folder


def add_parser(sub) -> None:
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
    p.add_argument("--concentration", type=float, default=50.0, metavar="C",
                   help="Dirichlet concentration: each row as if estimated from C observations "
                        "(default 50)")
    p.add_argument("--radius", type=float, nargs="+", default=[0.05, 0.1, 0.2], metavar="RHO",
                   help="L1 radii for the robust values (default 0.05 0.1 0.2)")
    p.add_argument("--seed", type=int, default=0, help="seed of the draws (default 0)")
    p.add_argument("--no-switching", action="store_true",
                   help="skip the switching points (the slowest section)")
    p.add_argument("--out", default="sensitivity_report", metavar="DIR",
                   help="folder for the report (default sensitivity_report)")
    p.add_argument("--json", action="store_true", help="print report.json instead of the table")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from ..progress import Progress
    from ..report import dumps
    from ..sensitivity import report as sensitivity
    model = load(args)
    if args.samples < 0:
        raise ModelError("--samples", str(args.samples), "must be 0 or more")
    if not args.concentration > 0:
        raise ModelError("--concentration", str(args.concentration), "must be positive")
    if any(not r >= 0 for r in args.radius):
        raise ModelError("--radius", " ".join(map(str, args.radius)), "radii must be >= 0")
    out = out_folder(args.out)
    steps = args.samples + (0 if args.no_switching else len(model.knobs) + 5)
    with Progress(steps, "sensitivity", enabled=False if args.quiet else None) as bar:
        report = sensitivity.build(model, args.reward, args.samples, args.concentration,
                                   tuple(args.radius), args.seed, not args.no_switching,
                                   progress=bar)
    files = sensitivity.write(report, out)
    if args.json:
        print(dumps(report.data))
        return 0
    print(render(report.data, files))
    return 0


def render(data: dict, files) -> str:
    from ..report import table
    lines = [f"rtplan sensitivity: model {data['model']}, reward {data['reward']}; optimal value "
             f"{data['nominal']['value']:.4f}, P(stop) {data['nominal']['p_stop']:.4f}", ""]
    lines.append(table(["action", "state", "from", "to", "dV/dp", "dP(stop)/dp"],
                       [[d["action"], d["state"], d["from"], d["to"], f"{d['dvalue']:.3f}",
                         f"{d['dp_stop']:.4f}"] for d in data["top_directions"][:10]],
                       "llllrr"))
    if "samples" in data:
        s = data["samples"]
        lines += ["", f"over {s['n']} models (C = {s['concentration']:g}): optimal value "
                  f"median {s['value'][2]:.3f} (90 % in [{s['value'][0]:.3f}, {s['value'][4]:.3f}]),"
                  f" mean regret of the nominal strategy {s['regret']['mean']:.3f}"]
    lines += ["", data["summary"], "", "wrote " + ", ".join(str(f) for f in files)]
    return "\n".join(lines)
