"""A PRISM program to check: read and resolved first (every static fault before any state is
built: syntax, an undefined constant, a probability of constants that is out of range or
does not sum to 1, a label a property names that the program lacks), then built, with the
labels that its properties' expressions make."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path

from ..mdp.errors import PropertyError
from ..mdp.explicit import ExplicitModel
from ..mdp.prism.build import Built, build_prism, read_program
from ..mdp.prism.properties import Expressions
from ..mdp.prism.resolve import Resolved, resolve
from ..mdp.props.ast import Label

BUILT_IN = ("init", "deadlock")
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
    def read(cls, path: str | Path, constants: dict[str, float], memory: int) -> PrismProgram:
        resolved = resolve(read_program(path), constants)
        return cls(path=str(path), resolved=resolved, expressions=Expressions(resolved),
                   max_states=max(1, memory // BYTES_PER_STATE))

    def check_labels(self, queries) -> None:
        """A label a property names that neither the program nor an expression makes."""
        known = {*BUILT_IN, *(name for name, _ in self.resolved.labels),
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
