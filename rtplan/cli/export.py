"""``rtplan export``: a compiled model (or a DRN file) as DRN or JSON, for Storm, PRISM's
explicit tools or any other checker; with ``--policy``, the chain a strategy induces."""

from __future__ import annotations

import argparse

from .common import (
    add_model_option,
    add_output_file,
    add_output_options,
    add_policy_option,
    read_line,
    refuse_pwd_options,
    wrote_lines,
)

FORMATS = ("drn", "prism", "json", "dot")


def add_parser(sub) -> None:
    """Add the subcommand to the subparsers ``sub``."""
    p = sub.add_parser(
        "export", help="write a model as DRN (Storm), PRISM, JSON, or a chain as DOT",
        description=(
            "Write the explicit model: the episodic form unrolled (the reachable (round, "
            "state) pairs, stopped, ended) or the stationary form, with its labels, its "
            "choice labels and its reward structures (each reward set, or the one --reward "
            "names, with their components; rounds; the good-moment count; bad). With "
            "--policy, the Markov chain (DTMC) that the strategy induces instead. --from-drn "
            "converts a DRN file instead."))
    add_model_option(p)
    p.add_argument("--reward", metavar="SET", default=None,
                   help="export only this reward set (with its components and the measures); "
                        "default: every set")
    p.add_argument("--form", choices=("episodic", "stationary"), default=None,
                   help="which form (default episodic)")
    p.add_argument("--from-drn", metavar="FILE", default=None,
                   help="convert this DRN file (an MDP or DTMC) instead of a PwD model")
    p.add_argument("--from-prism", metavar="FILE", default=None,
                   help="build this PRISM program (a DTMC or MDP) as Storm builds it and "
                        "write its explicit model (drn or json)")
    p.add_argument("--const", metavar="NAME=VALUE,...", default=None,
                   help="with --from-prism: values of the constants the program leaves open")
    p.add_argument("--format", choices=FORMATS, default="drn",
                   help="drn (default), prism (a PRISM-language program of the episodic form, "
                        "which PRISM and Storm build), json, or dot (the chain a strategy "
                        "induces; -o x.svg or x.png renders it with Graphviz)")
    add_policy_option(p, None, "drn, json: write the DTMC this strategy induces; dot: the "
                               "strategy whose chain is drawn (default there: optimal)")
    p.add_argument("--prune", type=float, default=0.05, metavar="P",
                   help="dot: leave out edges of probability below P (default 0.05)")
    p.add_argument("--rounds", type=int, default=3, metavar="N",
                   help="dot, episodic form: the first N rounds (default 3)")
    add_output_file(p, "file to write")
    add_output_options(p)
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """Check the target, build or read the model, write it, say what was written."""
    from .. import __version__
    from ..mdp.errors import OptionError
    from ..output.files import OutputFile
    from ..output.jsonout import dumps
    out = OutputFile(args.output)
    if args.from_drn is not None:
        refuse_pwd_options(args, "--from-drn")
    if args.from_prism is not None:
        refuse_pwd_options(args, "--from-prism")
        if args.from_drn is not None:
            raise OptionError("from_prism", args.from_prism, "converts one model: --from-prism "
                              "or --from-drn")
        if args.format not in ("drn", "json"):
            raise OptionError("format", args.format, "writes a built PRISM program as drn or "
                              "json")
    elif args.const is not None:
        raise OptionError("const", args.const, "gives a PRISM program's constants "
                          "(--from-prism)")
    args.form = args.form or "episodic"
    if args.format == "dot":
        data = _dot(args, out)
    elif args.format == "prism":
        if args.from_drn is not None or args.form != "episodic" or args.policy is not None:
            raise OptionError("format", "prism", "writes a PwD model's episodic form as an "
                              "MDP program (not --from-drn, --form stationary or --policy)")
        from ..checking.prism import to_prism
        from .common import load
        model = load(args)
        out.write(to_prism(model))
        data = {"read": [model.source], "wrote": [str(out.path)], "format": "prism",
                "what": f"the episodic form of {model.name} as a PRISM MDP program"}
    else:
        model, source = _source(args)
        if args.format == "drn":
            from ..mdp.io.drn import write_drn
            from ..mdp.io.text import encoded
            # compressed where the name says so (model.drn.gz), as Storm writes it
            out.write(encoded(out.path, write_drn(
                model, header=f"written by rtplan {__version__} from {source}")))
        else:
            from ..mdp.io.jsonio import to_json
            out.write(dumps(to_json(model)))
        mdp = model.mdp
        read = [source] + ([args.policy] if _is_file(args.policy) else [])
        data = {"read": read, "wrote": [str(out.path)], "format": args.format,
                "kind": model.kind, "states": mdp.n_states, "choices": mdp.n_rows,
                "reward_structures": list(model.rewards), "policy": args.policy,
                "what": f"{model.kind.upper()} with {mdp.n_states} states, {mdp.n_rows} "
                        f"choices, reward structures "
                        f"{', '.join(repr(n) for n in model.rewards) or 'none'}"}
    if args.json:
        print(dumps(data))
    else:
        print("\n".join([f"rtplan export: {read_line(*data['read'])}; {data['what']}",
                         *wrote_lines(data["wrote"])]))
    return 0


def _is_file(policy: str | None) -> bool:
    from ..strategies.named import STRATEGIES
    return policy is not None and policy not in STRATEGIES


def _source(args):
    """The explicit model to write (the chain of ``--policy``, if given) and its file."""
    if args.from_drn is not None:
        from ..machine import available_memory
        from ..mdp.io.drn import load_drn
        return load_drn(args.from_drn, available_memory()), args.from_drn
    if args.from_prism is not None:
        from ..checking.prismfile import PrismProgram
        from ..machine import available_memory
        from ..mdp.prism.properties import parse_constants
        constants = parse_constants(args.const) if args.const is not None else {}
        program = PrismProgram.read(args.from_prism, constants, available_memory())
        return program.build(), args.from_prism
    from ..pwd.exported import explicit_model
    from .common import load
    model = load(args)
    explicit = explicit_model(model, args.form, args.reward)
    if args.policy is None:
        return explicit, model.source
    from ..pwd.forms import compile_model
    from ..strategies.named import strategy_on_explicit
    aug = compile_model(model, args.reward, args.form)
    strategy = strategy_on_explicit(aug, explicit, args.policy)
    return explicit.induced(strategy, f"{explicit.source}, under {args.policy}"), model.source


def _dot(args, out) -> dict:
    from ..checking.dot import chain_dot, render
    from ..mdp.errors import OptionError, check_float, check_int
    from ..pwd.forms import compile_model
    from ..strategies.named import kernel_strategy
    from .common import load
    check_float("prune", args.prune, 0.0, 1.0)
    check_int("rounds", args.rounds, 1, 50)
    if args.from_drn is not None:
        raise OptionError("format", "dot", "draws a PwD model's chain (not --from-drn)")
    model = load(args)
    aug = compile_model(model, args.reward, args.form)
    policy = "optimal" if args.policy is None else args.policy
    text = chain_dot(aug, kernel_strategy(aug, policy), args.prune, args.rounds)
    suffix = out.path.suffix.lower().lstrip(".")
    out.write(render(text, suffix) if suffix in ("svg", "png") else text)
    return {"read": [model.source] + ([policy] if _is_file(policy) else []),
            "wrote": [str(out.path)], "format": "dot", "policy": policy,
            "what": f"the chain of the {policy} strategy ({aug.form} form)"}
