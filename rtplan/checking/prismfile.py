"""A PRISM program to check: read and resolved first (every static fault before any state is
built: syntax, an undefined constant, a probability of constants that is out of range or
does not sum to 1, a label a property names that the program lacks), then built, with the
labels that its properties' expressions make."""

from __future__ import annotations

import dataclasses
import re
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

from ..mdp.errors import ModelError, PropertyError
from ..mdp.explicit import ExplicitModel
from ..mdp.prism.ast import Constant
from ..mdp.prism.ast import Label as Declared
from ..mdp.prism.build import Built, build_prism, read_program
from ..mdp.prism.properties import Expressions
from ..mdp.prism.resolve import BUILT_IN_LABELS, Resolved, resolve
from ..mdp.props.ast import Label

Where = tuple[str, int, int] | None     # a property file, line, column (None: command line)
BYTES_PER_STATE = 400        # what a built state holds at most (its codes, rows, entries)


@dataclass
class PrismProgram:
    """A resolved program, its properties' expressions and (once built) its model."""

    path: str
    resolved: Resolved
    expressions: Expressions
    max_states: int
    built: Built = field(init=False)

    @classmethod
    def read(cls, path: str | Path, constants: dict[str, float], memory: int,
             declarations: Sequence[tuple[Constant | Declared, Where]] = ()) -> PrismProgram:
        """The program in ``path`` with the ``--const`` values ``constants``, and the
        property file's ``declarations`` (each with where it stands: file, line, column)
        after it: its constants (given there or by ``--const``) and labels."""
        program = read_program(path)
        own = {c.name for c in program.constants}
        resolved = resolve(program, {k: v for k, v in constants.items() if k in own})
        expressions = Expressions(resolved)
        for decl, where in declarations:
            try:
                if isinstance(decl, Constant):
                    resolved.define(decl, constants.get(decl.name))
                else:
                    expressions.define_label(decl)
            except ModelError as exc:
                raise fault_in_file(exc, where) from None
        stray = set(constants) - own - {d.name for d, _ in declarations
                                        if isinstance(d, Constant)}
        if stray:
            raise ModelError(str(path), "--const", f"{sorted(stray)[0]!r} is not a constant "
                             "of the program (nor of the property file)")
        return cls(path=str(path), resolved=resolved, expressions=expressions,
                   max_states=max(1, memory // BYTES_PER_STATE))

    def check_labels(self, queries) -> None:
        """A label a property names that neither the program nor an expression makes."""
        known = {*BUILT_IN_LABELS, *(name for name, _ in self.resolved.labels),
                 *self.expressions.found}
        for located in queries:
            for label in _labels(located.query):
                if label.name not in known:
                    error = PropertyError(located.query.text, label.column,
                                          f"unknown label {label.name!r} (the program's: "
                                          f"{', '.join(sorted(known)) or 'none'})")
                    raise error.located(*located.where) if located.where else error

    def build(self) -> ExplicitModel:
        self.built = build_prism(self.resolved, self.max_states)
        model = self.built.model
        extra = self.expressions.labels(self.built)
        if not extra:
            return model
        mdp = dataclasses.replace(model.mdp, labels={**model.mdp.labels, **extra})
        return dataclasses.replace(model, mdp=mdp)


def _labels(node):
    """Every label a parsed property names."""
    if isinstance(node, Label):
        yield node
        return
    if dataclasses.is_dataclass(node):
        for f in dataclasses.fields(node):
            value = getattr(node, f.name)
            for item in value if isinstance(value, list | tuple) else (value,):
                if dataclasses.is_dataclass(item):
                    yield from _labels(item)


def fault_in_file(exc: ModelError, where: Where) -> ModelError:
    """A fault found in a declaration (whose own text is line 1) as a fault of the file and
    line the declaration stands on."""
    found = re.search(r"line (\d+), column (\d+)", exc.entry)
    if where is None:
        return ModelError("property", f"column {found.group(2)}" if found else "", exc.fault)
    file, line, column = where
    if found is None:
        return ModelError(file, f"line {line}", exc.fault)
    return ModelError(file, f"line {line}, column {column + int(found.group(2)) - 1}",
                      exc.fault)
