"""``rtplan simulate``: session logs drawn from a model under a strategy."""

from __future__ import annotations

import argparse

from .common import (
    add_model_option,
    add_output_file,
    add_output_options,
    add_policy_option,
    add_reward_option,
    add_seed_option,
    read_line,
    wrote_lines,
)

MAX_SESSIONS = 10**7


def add_parser(sub) -> None:
    """Add the subcommand to the subparsers ``sub``."""
    p = sub.add_parser(
        "simulate", help="write session logs drawn from a model",
        description=(
            "Simulate sessions of a PwD model (episodic form) under a strategy and write them "
            "as a session log (CSV: session, step, trigger, state, action, outcome, "
            "next_state, reward), drawn from the compiled kernel's own rows. Under a "
            "controller (perception --policy-out) the sessions run under the "
            "controller's perception, and the log holds what the robot perceives (states, "
            "runs, choices) and the reward of what the PwD lives through."))
    add_model_option(p)
    add_reward_option(p)
    add_policy_option(p, "optimal", "the strategy the robot follows", controllers=True)
    p.add_argument("--sessions", type=int, required=True, metavar="N", help="sessions")
    add_seed_option(p)
    add_output_file(p, "the log (CSV)")
    add_output_options(p)
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """Check the target and the options, simulate, write."""
    from ..data.simulated import log_csv
    from ..mdp.errors import check_int
    from ..output.files import OutputFile
    from ..pwd.forms import compile_episodic
    from ..pwd.simulate import record
    from ..ql.protocol import check_seed
    from ..strategies.named import STRATEGIES, kernel_strategy
    from .common import load
    check_int("sessions", args.sessions, 1, MAX_SESSIONS)
    check_seed(args.seed)
    out = OutputFile(args.output)
    model = load(args)
    from ..perception.controllerfile import is_controller_file, read_controller
    if args.policy not in STRATEGIES and is_controller_file(args.policy):
        controlled = read_controller(args.policy, model, args.reward)
        aug = controlled.session.seen
        rounds, reward = controlled.sessions(args.sessions, args.seed)
        out.write(log_csv(aug, rounds, reward))
    else:
        aug = compile_episodic(model, args.reward)
        rounds = record(aug, kernel_strategy(aug, args.policy), args.sessions, args.seed)
        out.write(log_csv(aug, rounds))
    data = {"read": [model.source] + ([args.policy] if args.policy not in STRATEGIES else []),
            "wrote": [str(out.path)], "model": model.name, "reward": aug.reward_set,
            "policy": args.policy, "seed": args.seed, "sessions": args.sessions,
            "rows": int(rounds.session.size)}
    if args.json:
        from ..output.jsonout import dumps
        print(dumps(data))
    else:
        print("\n".join([f"rtplan simulate: {read_line(*data['read'])} (model {model.name}); "
                         f"{args.sessions} sessions, {data['rows']} rows, reward "
                         f"{aug.reward_set}, strategy {args.policy}, seed {args.seed}",
                         *wrote_lines(data["wrote"])]))
    return 0
