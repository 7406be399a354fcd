"""``rtplan``: parse the command line, run one subcommand, turn user faults into exit code 2 and
interrupts into one line and exit code 130 (SIGINT) or 143 (SIGTERM)."""

from __future__ import annotations

import argparse
import os
import signal
import sys

from .. import __version__
from ..errors import ModelError


class _Parser(argparse.ArgumentParser):
    """argparse, but a usage fault is one line on stderr and exit code 2."""

    def error(self, message: str):
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


class Terminated(BaseException):
    """SIGTERM, raised where the program is, so that its clean-up runs as for Ctrl-C."""


def _terminate(signum, frame):
    raise Terminated()


def build_parser() -> argparse.ArgumentParser:
    """The parser of every subcommand."""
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
    """Run ``rtplan`` with ``argv`` (default: the process's); returns the exit code."""
    parser = build_parser()
    args = parser.parse_args(argv)
    previous = signal.signal(signal.SIGTERM, _terminate)
    try:
        return args.run(args)
    except ModelError as exc:
        print(f"rtplan: error: {exc}", file=sys.stderr)
        return 2
    except BrokenPipeError:          # `rtplan ... | head`
        sys.stderr.close()           # nothing more can be said; keep Python's exit quiet
        return 0
    except (KeyboardInterrupt, Terminated) as exc:
        # every output was discarded on the way here (rtplan.output.files); worker threads
        # may still be in compiled loops, which only a hard exit does not wait for
        code = 130 if isinstance(exc, KeyboardInterrupt) else 143
        sys.stdout.flush()
        print("\nrtplan: interrupted" if sys.stderr.isatty() else "rtplan: interrupted",
              file=sys.stderr, flush=True)
        os._exit(code)
    finally:
        signal.signal(signal.SIGTERM, previous)


if __name__ == "__main__":
    raise SystemExit(main())
