"""Options shared by several subcommands."""

from __future__ import annotations

import argparse
from pathlib import Path

from ..errors import ModelError


def add_model_option(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--model", default="yuan2021", metavar="FILE|NAME",
                        help="a model file, or the name of a bundled model (default: yuan2021)")


def add_reward_option(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--reward", metavar="SET", default=None,
                        help="reward set of the model, e.g. R1 or R2 (default: the model's)")


def load(args):
    from ..model import load_model
    model = load_model(args.model)
    reward = getattr(args, "reward", None)
    if reward is not None and reward not in model.relevance_reward:
        raise ModelError("--reward", reward, "the model has no such reward set (it has "
                         + ", ".join(model.relevance_reward) + ")")
    return model


def out_folder(value: str) -> Path:
    """The ``--out`` folder: it may exist (as a folder) or not yet, but its parent must."""
    out = Path(value)
    if out.exists() and not out.is_dir():
        raise ModelError("--out", str(out), "is a file, not a folder")
    if not out.parent.is_dir():
        raise ModelError("--out", str(out), "its parent folder does not exist")
    return out
