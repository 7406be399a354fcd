"""Options shared by several subcommands, and loading the model they name."""

from __future__ import annotations

import argparse

from ..model import PwdModel


def add_model_option(parser: argparse.ArgumentParser) -> None:
    """``--model FILE|NAME``."""
    parser.add_argument("--model", default="yuan2021", metavar="FILE|NAME",
                        help="a model file, or the name of a bundled model (default: yuan2021; a "
                             "bare name is a bundled model unless a model file of that name is "
                             "in the current folder)")


def add_reward_option(parser: argparse.ArgumentParser) -> None:
    """``--reward SET``."""
    parser.add_argument("--reward", metavar="SET", default=None,
                        help="reward set of the model, e.g. R1 or R2 (default: the model's)")


def add_output_options(parser: argparse.ArgumentParser) -> None:
    """``--json`` and ``--quiet``."""
    parser.add_argument("--json", action="store_true", help="print JSON instead of the table")
    parser.add_argument("--quiet", action="store_true", help="no progress on stderr")


def load(args: argparse.Namespace) -> PwdModel:
    """The model ``--model`` names, with ``--reward`` (if given) checked against it."""
    from ..model import load_model
    model = load_model(args.model)
    model.reward_set(getattr(args, "reward", None))
    return model


def progress_enabled(args: argparse.Namespace) -> bool | None:
    """Progress on stderr: off with ``--quiet``, else when stderr is a terminal."""
    return False if getattr(args, "quiet", False) else None
