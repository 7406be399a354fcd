"""``rtplan pareto``: the exact front between a session quantity and the optimal value."""

from __future__ import annotations

import argparse

from .common import (
    add_model_option,
    add_output_folder,
    add_output_options,
    add_reward_option,
    read_line,
    wrote_lines,
)


def add_parser(sub) -> None:
    """Add the subcommand to the subparsers ``sub``."""
    p = sub.add_parser(
        "pareto", help="the exact front between P(stop) (or a session total) and the value",
        description=(
            "The exact Pareto front between --x (P [F \"stopped\"], or a session total such as "
            "R{\"bad\"} [C<=50]) and the optimal value of the reward set, on the episodic "
            "form: its vertices are deterministic strategies, its edges their mixtures. The "
            "unconstrained optimum, the clinician rule, always-easy (and revised QL's pi*' "
            "with --with-ql) are marked. Writes DIR/pareto.png, pareto.csv, pareto.json."))
    add_model_option(p)
    add_reward_option(p)
    p.add_argument("--x", default='P [F "stopped"]', metavar="PROPERTY",
                   help="the quantity on the x axis (default: P [F \"stopped\"])")
    p.add_argument("--y", default="value", choices=("value",),
                   help="the y axis: the optimal value of the reward set")
    p.add_argument("--with-ql", action="store_true", help="mark revised QL's pi*' (seed --seed)")
    p.add_argument("--seed", type=int, default=0, metavar="S",
                   help="the QL seed (default 0; the same seed gives the same numbers)")
    add_output_folder(p, "folder for the figure, CSV and JSON", default="pareto")
    add_output_options(p)
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """Check the folder, compute the front, write it, print it."""
    from ..checking import pareto
    from ..output.files import OutputFolder
    from ..output.jsonout import dumps
    from ..output.progress import Progress
    from ..output.tables import number, table
    from ..ql.protocol import check_seed
    from .common import load, progress_enabled
    check_seed(args.seed)
    out = OutputFolder(args.out, pareto.FILES)
    model = load(args)
    # two solves for the ends, one for the first edge; each split adds two edges
    with Progress(3, "pareto: strategies tried", enabled=progress_enabled(args)) as bar:
        marked = {}
        if args.with_ql:
            from ..ql.protocol import run_protocol
            marked["revised QL pi*'"] = \
                lambda aug: run_protocol(aug, "revised", args.seed).best.policy
        found = pareto.front(model, args.reward, args.x, marked, bar)
    with out:
        for name, content in pareto.files(found).items():
            out.add(name, content)
        written = out.commit()
    d = {"read": [model.source], "wrote": [str(p) for p in written], **pareto.data(found)}
    if args.json:
        print(dumps(d))
        return 0
    vertices = list(enumerate(d["vertices"]))
    if len(vertices) > 12:              # the ends and every n-th between; the CSV has all
        step = -(-len(vertices) // 10)
        vertices = vertices[:-1:step] + vertices[-1:]
    rows = [[i, number(v["x"], ".6g"), number(v["y"], ".6g")] for i, v in vertices]
    rows += [[name, number(m["x"], ".6g"), number(m["y"], ".6g")]
             for name, m in d["markers"].items()]
    print("\n".join([f"rtplan pareto: {read_line(model.source)} (model {d['model']}), x = "
                     f"{d['x']}, y = {d['y']}; {len(d['vertices'])} vertices", "",
                     table(["vertex / strategy", "x", "y"], rows, "lrr"), "",
                     *wrote_lines(d["wrote"])]))
    return 0
