"""The options every subcommand spells the same way, loading the model they name, and the
lines that say what a command read and wrote.

The grammar (``tests/test_grammar.py`` holds every subcommand to it):

* ``--json`` (the answer as JSON instead of a table) and ``--quiet`` (no progress on stderr)
  everywhere;
* ``--model FILE|NAME`` wherever a PwD model is read, ``--reward SET`` wherever a reward set
  is chosen, ``--policy STRATEGY`` (optimal, random, clinician-rule or a strategy file)
  wherever a strategy is, ``--seed S`` wherever something is drawn;
* ``-o FILE`` (``--output``) where one file is written, ``--out DIR`` where a set of files
  is, ``--policy-out FILE`` for a strategy file written beside the answer;
* ``--precision EPS`` for how exact an iterative method must be;
* no option is guessed from a prefix of its name.
"""

from __future__ import annotations

import argparse
from collections.abc import Iterable
from pathlib import Path

from ..model import PwdModel

STRATEGY_HELP = "optimal, random, clinician-rule, or a strategy file (solve --policy-out)"
DEFAULT_MODEL = "yuan2021"


def add_model_option(parser: argparse.ArgumentParser, what: str = "the PwD model") -> None:
    """``--model FILE|NAME``."""
    parser.add_argument("--model", default=None, metavar="FILE|NAME",
                        help=f"{what}: a model file, or the name of a bundled model (default: "
                             f"{DEFAULT_MODEL}; a bare name is a bundled model unless a model "
                             "file of that name is in the current folder)")


def add_reward_option(parser: argparse.ArgumentParser, help: str | None = None) -> None:
    """``--reward SET``."""
    parser.add_argument("--reward", metavar="SET", default=None,
                        help=help or "reward set of the model, e.g. R1 or R2 (default: the "
                                     "model's)")


CONTROLLER_HELP = ("; or a controller file (perception --policy-out), run under the "
                   "perception it was made for")


def add_policy_option(parser: argparse.ArgumentParser, default: str | None, what: str,
                      controllers: bool = False) -> None:
    """``--policy STRATEGY``: the same four kinds of value in every subcommand (and, where
    ``controllers``, a controller file)."""
    shown = f" (default {default})" if default is not None else ""
    parser.add_argument("--policy", default=default, metavar="STRATEGY",
                        help=f"{what}: {STRATEGY_HELP}{shown}"
                             + (CONTROLLER_HELP if controllers else ""))


def add_seed_option(parser: argparse.ArgumentParser, what: str = "seed") -> None:
    """``--seed S``."""
    parser.add_argument("--seed", type=int, default=0, metavar="S",
                        help=f"{what} (default 0; the same seed gives the same numbers)")


def add_output_file(parser: argparse.ArgumentParser, what: str, required: bool = True) -> None:
    """``-o FILE`` / ``--output FILE``: the one file a subcommand writes."""
    parser.add_argument("-o", "--output", required=required, default=None, metavar="FILE",
                        help=what)


def add_output_folder(parser: argparse.ArgumentParser, what: str,
                      default: str | None = None, required: bool = False) -> None:
    """``--out DIR``: the folder a subcommand writes a set of files into."""
    shown = f" (default ./{default})" if default is not None else ""
    parser.add_argument("--out", metavar="DIR", default=default, required=required,
                        help=what + shown)


def add_output_options(parser: argparse.ArgumentParser) -> None:
    """``--json`` and ``--quiet``."""
    parser.add_argument("--json", action="store_true", help="print JSON instead of the table")
    parser.add_argument("--quiet", action="store_true", help="no progress on stderr")


def load(args: argparse.Namespace) -> PwdModel:
    """The model ``--model`` names, with ``--reward`` (if given) checked against it."""
    from ..mdp.errors import ModelError, OptionError
    from ..model import load_model, resolve_model
    spec = DEFAULT_MODEL if args.model is None else args.model
    try:
        path = resolve_model(spec)
    except ModelError as exc:           # the library names the value; here it is an option
        raise OptionError("model", spec, exc.fault) from None
    model = load_model(path)
    model.reward_set(getattr(args, "reward", None))
    return model


def refuse_pwd_options(args: argparse.Namespace, instead: str) -> None:
    """Refuse the options of a PwD model (``--model``, ``--reward``, ``--form``,
    ``--policy``) given beside ``instead``, the option that names another kind of model."""
    from ..mdp.errors import OptionError
    for option in ("model", "reward", "form", "policy"):
        value = getattr(args, option, None)
        if value is not None:
            raise OptionError(option, value, f"applies to PwD models, not with {instead}")


def progress_enabled(args: argparse.Namespace) -> bool | None:
    """Progress on stderr: off with ``--quiet``, else when stderr is a terminal."""
    return False if getattr(args, "quiet", False) else None


def read_line(*paths: str | Path) -> str:
    """``read FILE[, FILE]``: what a command's answer starts with."""
    return "read " + ", ".join(str(p) for p in paths)


def wrote_lines(paths: Iterable[str | Path]) -> list[str]:
    """``wrote FILE``, one line per file written."""
    return [f"wrote {p}" for p in paths]
