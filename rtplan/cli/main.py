"""``rtplan``: parse the command line, run one subcommand, turn user faults into exit code 2 and
interrupts into one line and exit code 130 (SIGINT) or 143 (SIGTERM)."""

from __future__ import annotations

import argparse
import os
import signal
import sys
from typing import NoReturn

from .. import __version__
from ..mdp.errors import ModelError, OptionError


class _Parser(argparse.ArgumentParser):
    """argparse, but a usage fault is one line on stderr and exit code 2 with a hint to the
    subcommand's own ``--help``; an option is never guessed from its prefix (``--out`` is not
    ``--output``); and a subcommand refuses what it does not know itself, so that the fault
    names it, not the top level."""

    def __init__(self, *args, **kwargs):
        kwargs.setdefault("allow_abbrev", False)
        super().__init__(*args, **kwargs)

    def error(self, message: str):
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")

    def parse_known_args(self, args=None, namespace=None):
        parsed, extras = super().parse_known_args(args, namespace)
        if extras and self.prog != "rtplan":
            self.error(f"unrecognized arguments: {' '.join(extras)}")
        return parsed, extras


class Terminated(BaseException):
    """SIGTERM, raised where the program is, so that its clean-up runs as for Ctrl-C."""


def _terminate(signum, frame):
    raise Terminated()


def _interrupted(exc: BaseException) -> NoReturn:
    """One line, exit 130 (SIGINT) or 143 (SIGTERM). Every output was discarded on the way
    here (rtplan.output.files); worker threads may still be in compiled loops, which only a
    hard exit does not wait for."""
    code = 130 if isinstance(exc, KeyboardInterrupt) else 143
    try:
        sys.stdout.flush()
    except OSError:
        pass
    print("rtplan: interrupted", file=sys.stderr, flush=True)
    os._exit(code)


COMMANDS = ("solve", "compare-ql", "sensitivity", "model", "check", "pareto", "explain",
            "explore", "export", "perception",
            "simulate", "fit", "study", "sweep")
"""The subcommands, in ``--help``'s order; each is the module of its name (``-`` as ``_``)."""


def build_parser(argv: list[str]) -> argparse.ArgumentParser:
    """The parser of the subcommand ``argv`` starts with, or of every subcommand (for
    ``--help``, ``--version`` or a fault): building them all costs a tenth of a short
    run's time."""
    import importlib
    parser = _Parser(prog="rtplan", description=(
        "Exact planning and model checking for robot-assisted reminiscence therapy: a PwD "
        "model (a TOML model file) is compiled into an explicit MDP and solved exactly."),
        epilog="Bad input (a model file, an option) gives one line on stderr and exit code 2.")
    parser.add_argument("--version", action="version", version=f"rtplan {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    sub.required = True
    wanted = (argv[0],) if argv and argv[0] in COMMANDS else COMMANDS
    for name in wanted:
        importlib.import_module(f".{name.replace('-', '_')}", __package__).add_parser(sub)
    return parser


def full_parser() -> argparse.ArgumentParser:
    """The parser of every subcommand (the documentation's command reference is built
    from it)."""
    return build_parser([])


def _as_option(exc: OptionError) -> str:
    """The fault with its parameter spelt as the command line spells the option."""
    return str(ModelError("--" + exc.option.replace("_", "-"), exc.value, exc.fault))


def _command(argv: list[str]) -> str:
    """``rtplan`` and the (sub)subcommand ``argv`` names, for a hint to its ``--help``."""
    words = ["rtplan"]
    if argv and argv[0] in COMMANDS:
        words.append(argv[0])
        if argv[0] == "model" and len(argv) > 1 and not argv[1].startswith("-"):
            words.append(argv[1])
    return " ".join(words)


def main(argv: list[str] | None = None) -> int:
    """Run ``rtplan`` with ``argv`` (default: the process's); returns the exit code."""
    previous = signal.signal(signal.SIGTERM, _terminate)
    argv = sys.argv[1:] if argv is None else argv
    try:
        args = build_parser(argv).parse_args(argv)
        return args.run(args)
    except OptionError as exc:
        print(f"rtplan: error: {_as_option(exc)} (see {_command(argv)} --help)",
              file=sys.stderr)
        return 2
    except ModelError as exc:
        print(f"rtplan: error: {exc}", file=sys.stderr)
        return 2
    except BrokenPipeError:          # `rtplan ... | head`: the reader has all it wanted
        # Python flushes stdout again at exit; point it at /dev/null so that it stays quiet
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    except (KeyboardInterrupt, Terminated) as exc:
        _interrupted(exc)
    except SystemError as exc:
        # an interrupt that lands while numba's compiled code calls back into Python surfaces
        # as "returned a result with an exception set", one or more times over, the
        # interrupt at the root of the chain
        cause: BaseException | None = exc
        while cause is not None and not isinstance(cause, KeyboardInterrupt | Terminated):
            cause = cause.__cause__ or cause.__context__
        if cause is not None:
            _interrupted(cause)
        raise
    finally:
        signal.signal(signal.SIGTERM, previous)


if __name__ == "__main__":
    raise SystemExit(main())
