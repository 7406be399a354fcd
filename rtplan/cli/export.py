"""``rtplan export``: a compiled model (or a DRN file) as DRN or JSON, for Storm, PRISM's
explicit tools or any other checker."""

from __future__ import annotations

import argparse

from .common import add_model_option

FORMATS = ("drn", "prism", "json", "dot")


def add_parser(sub) -> None:
    """Add the subcommand to the subparsers ``sub``."""
    p = sub.add_parser(
        "export", help="write a model as DRN (Storm), PRISM, JSON, or a chain as DOT",
        description=(
            "Write the explicit model: the episodic form unrolled (the reachable (round, "
            "state) pairs, stopped, ended) or the stationary form, with its labels, its "
            "choice labels and its reward structures (each reward set, or the one --reward "
            "names, and rounds, rr, bad). --from-drn converts a DRN file instead."))
    add_model_option(p)
    p.add_argument("--reward", metavar="SET", default=None,
                   help="export only this reward set (with rounds, rr, bad); default: every "
                        "set")
    p.add_argument("--form", choices=("episodic", "stationary"), default="episodic",
                   help="which form (default episodic)")
    p.add_argument("--from-drn", metavar="FILE", default=None,
                   help="convert this DRN file (an MDP or DTMC) instead of a PwD model")
    p.add_argument("--format", choices=FORMATS, default="drn",
                   help="drn (default), prism (a PRISM-language program of the episodic form, "
                        "which PRISM and Storm build), json, or dot (the chain a strategy "
                        "induces; -o x.svg or x.png renders it with Graphviz)")
    p.add_argument("--policy", default="optimal", choices=("optimal", "clinician-rule"),
                   help="dot: the strategy whose chain is drawn (default optimal)")
    p.add_argument("--prune", type=float, default=0.05, metavar="P",
                   help="dot: leave out edges of probability below P (default 0.05)")
    p.add_argument("--rounds", type=int, default=3, metavar="N",
                   help="dot, episodic form: the first N rounds (default 3)")
    p.add_argument("-o", "--output", required=True, metavar="FILE", help="file to write")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """Check the target, build or read the model, write it."""
    from .. import __version__
    from ..errors import OptionError
    from ..output.files import OutputFile
    out = OutputFile(args.output)
    if args.format == "dot":
        return _dot(args, out)
    if args.format == "prism":
        if args.from_drn is not None or args.form != "episodic":
            raise OptionError("format", "prism", "writes a PwD model's episodic form (not "
                              "--from-drn, not --form stationary)")
        from ..checking.prism import to_prism
        from .common import load
        model = load(args)
        out.write(to_prism(model))
        print(f"wrote {out.path}: the episodic form of {model.name} as a PRISM MDP program")
        return 0
    model = _source(args)
    if args.format == "drn":
        from ..mdp.io.drn import write_drn
        text = write_drn(model, header=f"written by rtplan {__version__} from {model.source}")
    else:
        from ..mdp.io.jsonio import to_json
        from ..output.jsonout import dumps
        text = dumps(to_json(model))
    out.write(text)
    mdp = model.mdp
    print(f"wrote {out.path}: {model.kind.upper()} with {mdp.n_states} states, {mdp.n_rows} "
          f"choices, reward structures {', '.join(repr(n) for n in model.rewards) or 'none'}")
    return 0


def _source(args):
    if args.from_drn is not None:
        from ..mdp.io.drn import load_drn
        return load_drn(args.from_drn)
    from ..checking.explicit import explicit_model
    from .common import load
    model = load(args)
    return explicit_model(model, args.form, args.reward)


def _dot(args, out) -> int:
    from ..checking.dot import chain_dot, render
    from ..compile import EpisodicModel, compile_model
    from ..errors import check_float, check_int
    from ..evaluate import strategy_rows
    from ..mdp import backward_induction, policy_iteration
    from .common import load
    check_float("prune", args.prune, 0.0, 1.0)
    check_int("rounds", args.rounds, 1, 50)
    if args.from_drn is not None:
        from ..errors import OptionError
        raise OptionError("format", "dot", "draws a PwD model's chain (not --from-drn)")
    model = load(args)
    aug = compile_model(model, args.reward, args.form)
    if args.policy == "clinician-rule":
        from ..compare import clinician_rule
        rows = strategy_rows(aug, clinician_rule(model))
    elif isinstance(aug, EpisodicModel):
        rows = backward_induction(aug.mdp, aug.horizon).policy
    else:
        rows = policy_iteration(aug.mdp).policy
    text = chain_dot(aug, rows, args.prune, args.rounds)
    suffix = out.path.suffix.lower().lstrip(".")
    out.write(render(text, suffix) if suffix in ("svg", "png") else text)
    print(f"wrote {out.path}: the chain of the {args.policy} strategy ({aug.form} form)")
    return 0
