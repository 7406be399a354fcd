"""Multi-objective queries, ``multi(q1, q2)``, on a PwD model's episodic form, as Storm reads
them (its "numerical", "achievability" and "Pareto" queries), for two objectives:

* ``multi(R{"R1"}max=? [C<=50], P<=0.36 [F "stopped"])`` (numerical): the best value of the
  first objective among the strategies that meet the second's bound: the constrained optimum
  (:func:`rtplan.mdp.constrained.lagrangian`; it may mix two strategies);
* ``multi(R{"R1"}>=100 [C<=50], P<=0.36 [F "stopped"])`` (achievability): whether some
  strategy meets both bounds: the constrained optimum of the first, compared with its bound;
* ``multi(R{"R1"}max=? [C<=50], Pmin=? [F "stopped"])`` (Pareto): the front of the two
  objectives (:func:`rtplan.mdp.constrained.pareto_front`), its vertices exact.

Each objective is a total over the session: ``R{"x"}[C<=k]`` with k at least the session's
rounds, or ``P[F φ]`` with φ absorbing (``stopped``, ``ended``), the quantities a constraint
may bound (:func:`rtplan.checking.safety.constraint_cost`). A strict bound (``<``, ``>``) is
read as its non-strict form: the supremum is the same. Anything else is a one-line error
naming the objective and its column.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NoReturn

import numpy as np

from ..mdp.errors import ModelError, PropertyError
from ..mdp.props.ast import Multi, Query
from ..mdp.results import Answer
from .kernel import KernelModel
from .safety import constraint_cost


@dataclass(frozen=True, eq=False)
class MultiResult(Answer):
    """The answer to a ``multi(...)`` query, and how it was found (the fields of
    :class:`~rtplan.mdp.results.Answer`; every value is an exact evaluation).

    Attributes
    ----------
    query : Multi
    kind : {"numerical", "achievability", "pareto"}
    value : float or None
        Numerical: the optimum of the first objective under the second's bound (None when the
        bound cannot be met).
    holds : bool or None
        Achievability: whether both bounds can be met; numerical: whether the bound can be.
    points : list of (float, float) or None
        Pareto: the front's vertices (first objective, second objective), the second
        objective from its best to its worst.
    """

    query: Multi
    kind: str
    value: float | None
    holds: bool | None
    points: list[tuple[float, float]] | None


def _refuse(q: Query, fault: str) -> NoReturn:
    raise PropertyError(q.text, q.column, fault)


def _quantity(model: KernelModel, q: Query) -> np.ndarray:
    """Per kernel row, what the objective sums over the session."""
    try:
        return constraint_cost(model.aug, q, option="property", bounded=False)
    except ModelError as exc:
        _refuse(q, f"an objective of multi(...) is R{{\"x\"}}[C<=k] over the whole session or "
                   f"P[F φ] with φ absorbing ({exc.fault.split(': ', 1)[-1]})")


def check_multi(model: KernelModel, multi: Multi) -> MultiResult:
    """The answer to ``multi`` on the episodic form ``model``.

    Raises
    ------
    ModelError
        For a query of another shape than the three above, or an objective that is not a
        total over the session.
    """
    from ..mdp.constrained import lagrangian, pareto_front
    from ..pwd.batch import scalarised_solver
    if len(multi.objectives) != 2:
        raise PropertyError(multi.text, multi.column,
                            "rtplan answers multi(...) with two objectives")
    first, second = multi.objectives
    aug = model.aug
    x, y = _quantity(model, first), _quantity(model, second)
    asked = [q.comparison is None for q in multi.objectives]
    for q, is_asked in zip(multi.objectives, asked, strict=True):
        if is_asked and q.direction is None:
            _refuse(q, "an objective asked for (=?) needs max or min")
    if asked == [True, True]:
        sign_x = 1.0 if first.direction == "max" else -1.0
        sign_y = -1.0 if second.direction == "max" else 1.0      # the front minimises a cost
        best = scalarised_solver(aug, sign_x * x, sign_y * y, 1.0)
        vertices = pareto_front(aug.finite, sign_x * x, sign_y * y, gamma=1.0, best=best)
        points = [(sign_x * v.reward, sign_y * v.cost) for v in vertices]
        return MultiResult(query=multi, kind="pareto", value=None, holds=None, points=points,
                           method=f"exact Pareto front: {len(points)} vertices, each a "
                                  "deterministic strategy (the edges are their mixtures)",
                           algorithm="pareto", iterations=len(points),
                           stopping_rule="no strategy lies above an edge")
    if asked == [False, True]:
        _refuse(second, "put the objective asked for (=?) first, the bound second")
    # the first objective is optimised (its direction, or the side its bound asks for), the
    # second bounded: max/min x s.t. y <= b (or -y <= -b)
    maximise = first.direction == "max" if asked[0] else first.comparison in (">", ">=")
    if second.comparison is None or second.threshold is None:
        _refuse(second, "needs a bound")
    upper = second.comparison in ("<", "<=")
    sign_x, sign_y = (1.0 if maximise else -1.0), (1.0 if upper else -1.0)
    budget = sign_y * second.threshold
    best = scalarised_solver(aug, sign_x * x, sign_y * y, 1.0)
    found = lagrangian(aug.finite, sign_x * x, sign_y * y, budget, gamma=1.0, best=best)
    value = sign_x * found.value if found.feasible else None
    method = found.method + ("" if found.feasible else
                             f"; the bound cannot be met: the best attainable is "
                             f"{sign_y * found.min_cost:.6g}")
    if asked[0]:
        return MultiResult(query=multi, kind="numerical", value=value, holds=found.feasible,
                           points=None, **_how(found, method))
    assert first.threshold is not None
    holds = found.feasible and value is not None and (
        value >= first.threshold if maximise else value <= first.threshold)
    return MultiResult(query=multi, kind="achievability", value=value, holds=bool(holds),
                       points=None, **_how(found, method))


def _how(found, method: str) -> dict:
    """The fields of a Lagrangian search's answer a multi-objective one takes over."""
    return {"method": method, "algorithm": found.algorithm, "iterations": found.iterations,
            "converged": found.converged, "stopping_rule": found.stopping_rule}
