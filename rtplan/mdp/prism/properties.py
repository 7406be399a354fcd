"""Properties over a PRISM program's variables, as PRISM's property files write them
(``F s=5 & srep=2``, ``F z/N<0.1``, ``!(l=4 & ip=2) U t>=deadline``): each expression in a
state formula becomes a label of the built model, named by its text (:class:`Expressions`),
and named properties (``"c2": Pmin=? [...]``) keep their names
(:func:`rtplan.mdp.props.parse.split_name`)."""

from __future__ import annotations

import re

import numpy as np

from ..errors import ModelError, PropertyError
from .ast import Label
from .build import Built
from .parser import parse_expression_at
from .resolve import BUILT_IN_LABELS, Resolved, evaluate_columns


class Expressions:
    """The hook of the property parser (:func:`rtplan.mdp.props.parse.parse_any`) for one
    program: it reads the expression at a position, compiles it against the program (its
    constants, formulas, variables and labels) and names the label that stands for it."""

    def __init__(self, resolved: Resolved):
        self.resolved = resolved
        self.found: dict[str, int] = {}        # label name -> compiled expression

    def __call__(self, text: str, start: int) -> tuple[str, int]:
        try:
            expr, end = parse_expression_at(text, start)
            compiled = self.resolved.compile(expr)
        except ModelError as exc:
            column = _column(exc.entry, start)
            raise PropertyError(text, column, exc.fault) from None
        name = " ".join(text[start:end].split())
        self.found.setdefault(name, compiled)
        return name, end

    def constant(self, text: str, start: int) -> tuple[float, int]:
        """The value of the expression over the program's constants at ``start`` (a bound:
        ``F<=K``, ``P>=1/N``), and the position after it."""
        try:
            expr, end = parse_expression_at(text, start)
            value = self.resolved.value(expr)
        except ModelError as exc:
            raise PropertyError(text, _column(exc.entry, start), exc.fault) from None
        if value is None:
            raise PropertyError(text, start + 1, f"{text[start:end].strip()!r} names a "
                                "variable: a bound is a number or an expression over the "
                                "program's constants")
        return value, end

    def define_label(self, label: Label) -> None:
        """A property file's label (``label "safe" = x<3``), as if the program defined it."""
        taken = {*BUILT_IN_LABELS, *(name for name, _ in self.resolved.labels), *self.found}
        if label.name in taken:
            raise ModelError(self.resolved.source, f"line {label.at[0]}, column {label.at[1]}",
                             f"label {label.name!r} is already defined (by the program, the "
                             "property file or as built in)")
        self.found[label.name] = self.resolved.compile(label.expr)

    def labels(self, built: Built) -> dict[str, np.ndarray]:
        """Each expression's states in ``built`` (the program's model)."""
        return {name: evaluate_columns(self.resolved.code, e, built.values) != 0.0
                for name, e in self.found.items()}


def _column(entry: str, start: int) -> int:
    """The property's column of a fault at ``entry`` ("column N", "line L, column N")."""
    found = re.search(r"column (\d+)", entry)
    return int(found.group(1)) if found else start + 1


def parse_constants(text: str) -> dict[str, float]:
    """``--const N=3,p=0.4,b=true`` as values. Raises OptionError naming the fault."""
    from ..errors import OptionError
    out: dict[str, float] = {}
    for part in text.split(","):
        name, eq, value = (x.strip() for x in part.partition("="))
        if not eq or not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", name) or name in out:
            raise OptionError("const", text, f"{part.strip()!r}: give NAME=VALUE, each name "
                              "once")
        if value in ("true", "false"):
            out[name] = float(value == "true")
            continue
        try:
            out[name] = float(value)
        except ValueError:
            raise OptionError("const", text, f"{name}: {value!r} is not a number, true or "
                              "false") from None
    return out
