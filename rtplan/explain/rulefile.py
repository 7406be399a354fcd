"""Rule files: a rule a person wrote (or ``explain --rule-out`` wrote), in TOML::

    # comfort when upset, repeat when confused, else an easy prompt
    rule = [
      {when = "emotion = Neg", do = "comfort"},
      {when = "confusion = Yes and round > 20", do = "repeat"},
      {do = "easy"},
    ]
    offer = "change_photo"     # where the robot chooses the kind it offers with the choice
    first = "music"            # where it chooses the kind it opens with

``rule`` is a decision of the rule language (:mod:`rtplan.model.rules`) over the cells of
:mod:`rtplan.explain.cells`: the model's factors and ``run``, ``changes``, ``round``. Every
fault is a :class:`~rtplan.mdp.errors.ModelError` naming the file, the entry (and the line and
column where TOML gives them) and what is wrong.
"""

from __future__ import annotations

import json
import re
from pathlib import Path
from typing import NoReturn

import numpy as np

from ..mdp.errors import ModelError
from ..model.rules import RuleError, decide
from .cells import Cells
from .rule import Rule

_ENTRY = re.compile(r"^(\[\d+\](?:\.\w+)?)(?::\s*|\s+)(.*)$")   # "[2].when: ..." of decide


def read_rule(path: str | Path, cells: Cells) -> tuple[np.ndarray, int | None, int | None]:
    """The rule in the file as an action per cell, and its offer and first kind (None where
    the model gives no choice or the file leaves the default, the first)."""
    from ..mdp.io.text import parse_toml, read_text
    source = str(path)

    def fail(entry: str, fault: str) -> NoReturn:
        raise ModelError(source, entry, fault)

    data = parse_toml(Path(path), read_text(Path(path)))
    unknown = sorted(set(data) - {"rule", "offer", "first"})
    if unknown:
        fail(unknown[0], "unknown key (expected rule, offer, first)")
    if "rule" not in data:
        fail("rule", "missing: a list of {when = condition, do = action}")
    model = cells.aug.model
    try:
        per_cell = decide(data["rule"], cells, model.actions)
    except RuleError as exc:
        where = _ENTRY.match(exc.fault)
        entry, fault = ("rule" + where[1], where[2]) if where else ("rule", exc.fault)
        fail(entry + (f", column {exc.column}" if exc.column else ""), fault)
    offer = _choice(data, "offer", model.offers if len(model.offers) > 1 else (), fail)
    opening = cells.aug.opening
    kinds = model.kinds.names if model.kinds is not None and opening is not None \
        and not opening.drawn else ()
    first = _choice(data, "first", kinds, fail)
    return per_cell, offer, first


def _choice(data: dict, key: str, names: tuple[str, ...], fail) -> int | None:
    if key not in data:
        return None
    if not names:
        fail(key, "the model gives the robot no such choice")
    if data[key] not in names:
        fail(key, f"{data[key]!r} is not one of {', '.join(names)}")
    return names.index(data[key])


def rule_text(rule: Rule, cells: Cells, comment: str) -> str:
    """The rule as a rule file that :func:`read_rule` reads back to the same actions."""
    model = cells.aug.model
    lines = [f"# {line}" for line in comment.splitlines()] + ["rule = ["]
    for entry in rule.decision(model.actions):
        parts = [f"{k} = {json.dumps(v)}" for k, v in entry.items()]
        lines.append(f"  {{{', '.join(parts)}}},")
    lines.append("]")
    if rule.offer is not None:
        lines.append(f"offer = {json.dumps(model.offers[rule.offer])}")
    if rule.first is not None and model.kinds is not None:
        lines.append(f"first = {json.dumps(model.kinds.names[rule.first])}")
    return "\n".join(lines) + "\n"
