"""``filter(op, prop, states)``: a query's values (or a state formula's truth values) in every
state, reduced over a set of states (default: the initial state), as in PRISM and Storm.

``min``, ``max``, ``avg`` and ``sum`` of the values; ``count`` of the states where the
formula holds (of a query with a bound: where the bound holds; of a number: where it is not
0); ``forall`` and ``exists`` of the truth values; ``print``: every state's value, listed.
A value's proven bound carries over: the largest over the states for ``min``, ``max`` and
``avg``, their sum for ``sum``. A bound (``P>=0.9 [...]``) is compared with the value as
computed, as in Storm, so a value within its proven bound of the threshold may fall either
way.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import PropertyError
from ..explicit import ExplicitModel
from ..results import Answer
from .ast import Filter, Query
from .check import Numerics, check, holds_everywhere, nested_states, states, validate


@dataclass(frozen=True, eq=False)
class FilterResult(Answer):
    """A filter's answer: ``value`` (a number; 1.0/0.0 for ``forall``/``exists``, whose
    ``holds`` says it), ``lower``/``upper`` its proven interval, and for ``print`` the value
    of each state printed (``printed``: state name -> value)."""

    query: Filter
    value: float
    holds: bool | None
    lower: float
    upper: float
    printed: dict[str, float] | None = None


def validate_filter(model: ExplicitModel, flt: Filter, strategy: np.ndarray | None) -> None:
    """Every fault :func:`check_filter` would find, before any work."""
    inner = _carrier(flt)
    if isinstance(flt.prop, Query):
        validate(model, flt.prop, strategy)
    else:
        _walk(model, flt.prop, inner, strategy)
    if flt.states is not None:
        _walk(model, flt.states, inner, strategy)
    if flt.op in ("forall", "exists", "count") and isinstance(flt.prop, Query) and \
            flt.prop.comparison is None:
        raise PropertyError(flt.text, flt.column, f"filter {flt.op} takes a state formula or "
                            "a query with a bound, not a value (=?)")


def check_filter(model: ExplicitModel, flt: Filter, strategy: np.ndarray | None = None,
                 numerics: Numerics | None = None) -> FilterResult:
    """The filter's answer on ``model`` (under ``strategy`` where one is given)."""
    numerics = Numerics() if numerics is None else numerics
    validate_filter(model, flt, strategy)
    inner = _carrier(flt)
    where = np.zeros(model.mdp.n_states, dtype=bool)
    if flt.states is None:
        where[model.mdp.initial] = True
    else:
        where = states(model, flt.states, inner,
                       nested_states(model, flt.states, strategy, numerics))
    if not where.any():
        raise PropertyError(flt.text, flt.column, "the filter's states are empty: no value to "
                            "reduce")
    half: np.ndarray = np.zeros(model.mdp.n_states)
    method, algorithm = "the state formula's truth values", "graph"
    if isinstance(flt.prop, Query):
        found = check(model, flt.prop, strategy, numerics)
        values = found.values.astype(float)
        half = np.broadcast_to(np.asarray(found.half, dtype=float), values.shape)
        if flt.prop.comparison is not None:
            values = holds_everywhere(flt.prop, values).astype(float)
            half = np.zeros(values.shape)
        method, algorithm = found.method, found.algorithm
    else:
        values = states(model, flt.prop, inner,
                        nested_states(model, flt.prop, strategy, numerics)).astype(float)
    picked, err = values[where], half[where]
    value, holds, bound = _reduce(flt.op, picked, err)
    printed = None
    if flt.op == "print":
        names = model.mdp.state_names
        named = names is not None and len(names) == model.mdp.n_states
        printed = {str(names[int(i)]) if named else str(i): float(values[i])
                   for i in np.flatnonzero(where)}
    return FilterResult(query=flt, value=value, holds=holds, lower=value - bound,
                        upper=value + bound, printed=printed, method=f"filter {flt.op} of "
                        f"{int(where.sum())} states; {method}", algorithm=algorithm,
                        bound=bound)


def _reduce(op: str, values: np.ndarray, half: np.ndarray) -> tuple[float, bool | None, float]:
    """(value, holds, bound) of ``op`` over ``values`` with half-widths ``half``."""
    if op == "min":
        return float(values.min()), None, float(half.max())
    if op == "max":
        return float(values.max()), None, float(half.max())
    if op == "avg":
        return float(values.mean()), None, float(half.max())
    if op == "sum":
        return float(values.sum()), None, float(half.sum())
    if op == "count":
        return float(np.count_nonzero(values)), None, 0.0
    if op == "forall":
        ok = bool(np.all(values != 0))
        return float(ok), ok, 0.0
    if op == "exists":
        ok = bool(np.any(values != 0))
        return float(ok), ok, 0.0
    # print: the first state's value stands for the list
    return float(values[0]), None, float(half.max())


def _carrier(flt: Filter) -> Query:
    """A query that carries the filter's text, for the faults of its state formulas."""
    return Query(text=flt.text, kind="P", direction=None, comparison=None, threshold=None,
                 path=flt.prop if not isinstance(flt.prop, Query) else flt.prop.path,
                 column=flt.column)


def _walk(model: ExplicitModel, formula, carrier: Query, strategy) -> None:
    """The faults of a state formula: unknown labels, and its nested queries'."""
    from .ast import Bounded, Label
    if isinstance(formula, Label):
        states(model, formula, carrier)
    if isinstance(formula, Bounded):
        validate(model, formula.query, strategy)
        return
    for child in ("operand", "left", "right"):
        if hasattr(formula, child):
            _walk(model, getattr(formula, child), carrier, strategy)
