"""``rtplan simulate``: session logs drawn from a model under a strategy."""

from __future__ import annotations

import argparse

from .common import add_model_option, add_reward_option

MAX_SESSIONS = 10**7


def add_parser(sub) -> None:
    """Add the subcommand to the subparsers ``sub``."""
    p = sub.add_parser(
        "simulate", help="write session logs drawn from a model",
        description=(
            "Simulate sessions of a PwD model (episodic form) under a strategy and write them "
            "as a session log (CSV: session, step, trigger, state, action, outcome, "
            "next_state, reward), drawn from the compiled kernel's own rows."))
    add_model_option(p)
    add_reward_option(p)
    p.add_argument("--policy", default="optimal", metavar="STRATEGY",
                   help="optimal (default), random, clinician-rule, or a strategy file")
    p.add_argument("--sessions", type=int, required=True, metavar="N", help="sessions")
    p.add_argument("--seed", type=int, default=0, help="seed (default 0)")
    p.add_argument("-o", "--output", required=True, metavar="FILE", help="the log (CSV)")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """Check the target and the options, simulate, write."""
    from ..checking.strategies import kernel_strategy
    from ..compile import compile_episodic
    from ..data.simulated import log_csv
    from ..errors import check_int
    from ..output.files import OutputFile
    from ..ql.protocol import check_seed
    from ..simulate import record
    from .common import load
    check_int("sessions", args.sessions, 1, MAX_SESSIONS)
    check_seed(args.seed)
    out = OutputFile(args.output)
    model = load(args)
    aug = compile_episodic(model, args.reward)
    strategy = kernel_strategy(aug, args.policy)
    rounds = record(aug, strategy, args.sessions, args.seed)
    out.write(log_csv(aug, rounds))
    print(f"wrote {out.path}: {args.sessions} sessions, {rounds.session.size} rows "
          f"({model.name}, reward {aug.reward_set}, strategy {args.policy}, seed {args.seed})")
    return 0
