"""``rtplan``: parse the command line, run one subcommand, turn user faults into exit code 2."""

from __future__ import annotations

import argparse
import sys

from .. import __version__
from ..errors import ModelError


class _Parser(argparse.ArgumentParser):
    """argparse, but a usage fault is one line on stderr and exit code 2."""

    def error(self, message: str):
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def build_parser() -> argparse.ArgumentParser:
    from . import compare_ql, model, sensitivity, solve
    parser = _Parser(prog="rtplan", description=(
        "Exact planning and model checking for robot-assisted reminiscence therapy: a PwD "
        "model (models/*.toml) is compiled into an explicit MDP and solved exactly."),
        epilog="Bad input (a model file, an option) gives one line on stderr and exit code 2.")
    parser.add_argument("--version", action="version", version=f"rtplan {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    sub.required = True
    solve.add_parser(sub)
    compare_ql.add_parser(sub)
    sensitivity.add_parser(sub)
    model.add_parser(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return args.run(args)
    except ModelError as exc:
        print(f"rtplan: error: {exc}", file=sys.stderr)
        return 2
    except BrokenPipeError:          # `rtplan ... | head`
        return 0


if __name__ == "__main__":
    raise SystemExit(main())
