"""A list of properties checked as one job: each parsed and validated, with its fault placed in
the file it came from, before any is checked.

A PwD model's episodic form is checked on its round kernel (:mod:`.kernel`); an explicit model
(a DRN file, the stationary form) by the engine's checker (:mod:`rtplan.mdp.props.check`);
a multi-objective query by :mod:`.multi`, over all strategies of the episodic form; a filter
by :mod:`rtplan.mdp.props.filters` (on the episodic form, its unrolled form).
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..mdp.errors import OptionError, PropertyError
from ..mdp.explicit import ExplicitModel
from ..mdp.props.ast import Filter, Multi, Query
from ..mdp.props.check import Numerics, check, validate
from ..mdp.props.parse import parse_any
from .kernel import KernelModel, check_kernel, check_kernel_filter

Where = tuple[str, int, int] | None      # (file, line, column); None: the command line


@dataclass(frozen=True)
class Located:
    """A parsed property and where its text stands."""

    query: Query | Multi | Filter
    where: Where


@contextmanager
def located(where: Where) -> Iterator[None]:
    """A property's fault, placed in the file (line, column) it came from."""
    try:
        yield
    except PropertyError as exc:
        if where is None:
            raise
        raise exc.located(*where) from None


def parse_all(sources: Sequence[tuple[str, Where]], expression=None) -> list[Located]:
    """Each property text parsed (``multi(...)`` as a multi-objective query, ``filter(...)``
    as a filter); the first fault raised, located. ``expression``: a PRISM program's hooks
    (:class:`rtplan.mdp.prism.properties.Expressions`), for state formulas over its
    variables and for bounds over its constants."""
    constant = None if expression is None else expression.constant
    out = []
    for text, where in sources:
        with located(where):
            out.append(Located(parse_any(text, expression, constant), where))
    return out


def validate_all(model: KernelModel | ExplicitModel, queries: Sequence[Located],
                 strategy: np.ndarray | None) -> None:
    """Every query's fault (unknown label or reward structure, a bound out of range, a
    multi-objective query where it is not answered), before any work."""
    kernel = isinstance(model, KernelModel)
    explicit = model.explicit() if isinstance(model, KernelModel) else model
    for q in queries:
        with located(q.where):
            if isinstance(q.query, Multi):
                if not kernel or strategy is not None:
                    raise OptionError("property", q.query.text, "a multi-objective query is "
                                      "answered on a PwD model's episodic form, over all "
                                      "strategies (not with --drn, --form stationary or "
                                      "--policy)")
                for objective in q.query.objectives:
                    validate(explicit, objective)
            elif isinstance(q.query, Filter):
                # imported where used, as below: a check of plain queries does not load them
                from ..mdp.props.filters import validate_filter
                if isinstance(model, KernelModel):
                    validate_filter(model.unrolled[0], q.query, model.on_unrolled(strategy))
                else:
                    validate_filter(explicit, q.query, strategy)
            else:
                validate(explicit, q.query, strategy)


def check_all(model: KernelModel | ExplicitModel, queries: Sequence[Located],
              strategy: np.ndarray | None, numerics: Numerics,
              tick: Callable[[int], Any] | None = None) -> list[Any]:
    """The result of each query in turn (``tick(1)`` after each), validated first."""
    validate_all(model, queries, strategy)
    results: list[Any] = []
    for q in queries:
        with located(q.where):
            if isinstance(q.query, Multi):
                from .multi import check_multi
                assert isinstance(model, KernelModel)    # validate_all saw to it
                results.append(check_multi(model, q.query))
            elif isinstance(q.query, Filter):
                from ..mdp.props.filters import check_filter
                results.append(check_kernel_filter(model, q.query, strategy)
                               if isinstance(model, KernelModel) else
                               check_filter(model, q.query, strategy, numerics))
            elif isinstance(model, KernelModel):
                results.append(check_kernel(model, q.query, strategy))
            else:
                results.append(check(model, q.query, strategy, numerics))
        if tick is not None:
            tick(1)
    return results


def reward_structures(queries: Sequence[Located], default: str | None) -> set[str]:
    """The reward structures the queries name (``default`` where one names none), nested
    queries and the objectives of multi-objective ones included."""
    import dataclasses
    found: set[str] = set()

    def walk(node) -> None:
        if isinstance(node, Query) and node.kind == "R":
            name = node.reward if node.reward is not None else default
            if name is not None:
                found.add(name)
        if dataclasses.is_dataclass(node) and not isinstance(node, type):
            for f in dataclasses.fields(node):
                walk(getattr(node, f.name))
        elif isinstance(node, (tuple, list)):
            for item in node:
                walk(item)

    for q in queries:
        walk(q.query)
    return found
