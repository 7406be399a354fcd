"""Finite-horizon planning under one constraint: maximise the discounted reward subject to an
undiscounted cost budget, ``max_pi V_R(pi)  s.t.  V_C(pi) <= budget``.

Two exact methods that must agree:

* :func:`lagrangian`: for a multiplier ``lam >= 0`` the scalarised problem
  ``max_pi V_R(pi) - lam V_C(pi)`` is an ordinary finite-horizon MDP (backward induction, the
  round-t reward ``gamma^t r - lam c``). Its optimal value ``g(lam)`` is convex and piecewise
  linear in ``lam``; each piece is a deterministic strategy, each breakpoint the meeting of two.
  The breakpoint where the cost crosses the budget is found exactly by intersecting the lines
  of the strategies at the ends of a bracket (the Eisner-Severo search: every step either
  finds a new strategy or proves the two adjacent). The optimum mixes the two strategies of
  that breakpoint: follow A with probability ``w`` and B otherwise (chosen once, at the
  start), ``w = (V_C(B) - budget) / (V_C(B) - V_C(A))``; by LP duality nothing does better.
* :func:`occupancy_lp`: the same problem as an LP over the occupancy measures of the MDP
  unrolled in time (HiGHS, through scipy), a cross-check.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from .horizon import TIE, FiniteHorizon, Scalarised
from .results import Answer


@dataclass(frozen=True, eq=False)
class ConstrainedResult(Answer):
    """The constrained optimum, and how it was found (the fields of :class:`~.results.Answer`:
    ``iterations`` the backward inductions done; every value an exact evaluation, ``bound``
    0).

    Attributes
    ----------
    feasible : bool
        Whether some strategy meets the budget.
    value, cost : float
        The optimum's reward and cost (for an infeasible budget: those of the strategy of
        least cost).
    strategies : tuple of Scalarised
        One (deterministic, the budget not binding or met exactly) or two (mixed).
    weights : tuple of float
        The probability of following each strategy, chosen once at the start.
    multiplier : float
        The Lagrange multiplier at the optimum (0 when the budget does not bind).
    min_cost : float
        The least cost any strategy attains (P_min, for a probability).
    """

    feasible: bool
    value: float
    cost: float
    strategies: tuple[Scalarised, ...]
    weights: tuple[float, ...]
    multiplier: float
    min_cost: float


def _found(steps: int, max_steps: int, method: str = "lagrangian") -> dict:
    """How the search ended, as :class:`ConstrainedResult` records it."""
    return {"method": method, "algorithm": "lagrangian", "iterations": steps,
            "converged": steps < max_steps,
            "stopping_rule": "the budget met by the optimum, or the breakpoint of two "
                             "adjacent strategies found"}


def lagrangian(h: FiniteHorizon, reward: np.ndarray, cost: np.ndarray, budget: float,
               gamma: float | None = None, max_steps: int = 200,
               best: Callable[[float | None], Scalarised] | None = None
               ) -> ConstrainedResult:
    """``max V_R s.t. V_C <= budget`` by the Lagrangian search of the module docstring.

    Parameters
    ----------
    h : FiniteHorizon
        The kernel and its rounds.
    reward, cost : ndarray, shape (n_rows,)
        Per row: the reward (discounted by ``gamma`` per round) and the cost (undiscounted).
    budget : float
    gamma : float, optional
        Default the kernel's.
    max_steps : int
        At most this many backward inductions (each finds a new strategy or closes the
        bracket; the number of strategies on the front is finite).
    best : callable, optional
        ``best(lam)``: the backward induction of the scalarised problem, as
        :meth:`FiniteHorizon.scalarised` computes it, by a fast path that knows the kernel's
        structure (:meth:`rtplan.mdp.tabular.Tabular.scalarised`).
    """
    solve = h.scalarised(reward, cost, gamma) if best is None else best

    free = solve(0.0)                          # the unconstrained optimum (cheapest of ties)
    cheap = solve(None)                        # the cheapest strategy (best of ties)
    steps, low_cost = 2, cheap.cost
    # a budget within the sums' rounding of the least cost is that cost: the least cost found
    # by another pass (a minimum of the cost alone) can differ from this one's in its last bit
    if budget < low_cost <= budget + TIE * max(1.0, abs(budget)):
        budget = low_cost
    if free.cost <= budget:
        return ConstrainedResult(feasible=True, value=free.reward, cost=free.cost,
                                 strategies=(free,), weights=(1.0,), multiplier=0.0,
                                 min_cost=low_cost, **_found(steps, max_steps))
    if low_cost > budget:
        return ConstrainedResult(feasible=False, value=cheap.reward, cost=cheap.cost,
                                 strategies=(cheap,), weights=(1.0,), multiplier=float("inf"),
                                 min_cost=low_cost, **_found(steps, max_steps))
    a, b = cheap, free                          # a meets the budget, b does not
    lam = float("inf")
    while steps < max_steps and b.cost - a.cost > 0:
        # where the lines V_R - lam V_C of a and b meet
        lam = (b.reward - a.reward) / (b.cost - a.cost)
        mid = solve(lam)
        steps += 1
        line = a.reward - lam * a.cost
        if mid.reward - lam * mid.cost <= line + TIE * max(1.0, abs(line)):
            break                               # a and b are adjacent: lam is the breakpoint
        if mid.cost <= budget:
            a = mid
        else:
            b = mid
    if a.cost == budget or b.cost == a.cost:
        return ConstrainedResult(feasible=True, value=a.reward, cost=a.cost, strategies=(a,),
                                 weights=(1.0,), multiplier=float(lam), min_cost=low_cost,
                                 **_found(steps, max_steps))
    w = (b.cost - budget) / (b.cost - a.cost)
    return ConstrainedResult(feasible=True, value=w * a.reward + (1 - w) * b.reward,
                             cost=w * a.cost + (1 - w) * b.cost, strategies=(a, b),
                             weights=(float(w), float(1 - w)), multiplier=float(lam),
                             min_cost=low_cost, **_found(steps, max_steps, "lagrangian (mixture "
                                                         "of the two strategies at the "
                                                         "breakpoint)"))


def pareto_front(h: FiniteHorizon, reward: np.ndarray, cost: np.ndarray,
                 gamma: float | None = None, max_steps: int = 1000,
                 progress=None, threads: int = 2,
                 best: Callable[[float | None], Scalarised] | None = None
                 ) -> list[Scalarised]:
    """The vertices of the front of (cost, value) over all strategies, from the cheapest
    strategy to the unconstrained optimum, cost increasing: the deterministic strategies whose
    mixtures make the upper concave envelope (the front's edges). Found by the breakpoint
    search of :func:`lagrangian` run on every edge until no strategy lies above it.
    ``progress``, if given, has ``__call__(1)`` per backward induction and ``grow(n)`` when
    a split adds edges to try (as :class:`rtplan.output.progress.Progress`); ``threads``
    run the independent splits side by side; ``best`` as in :func:`lagrangian`."""
    scalarised = h.scalarised(reward, cost, gamma) if best is None else best

    def solve(lam: float | None) -> Scalarised:
        found = scalarised(lam)
        if progress is not None:
            progress(1)
        return found

    from .parallel import worker_pool
    cheap, free = solve(None), solve(0.0)
    if free.cost <= cheap.cost:
        return [free]
    vertices, todo, steps = [cheap, free], [(0, 1)], 2
    # edges to split, as pairs of positions in `vertices`, a generation at a time: the splits
    # of one generation are independent, so they run side by side (the compiled pass releases
    # the GIL); the front does not depend on the order in which edges are split
    with worker_pool(threads) as pool:
        while todo and steps < max_steps:
            edges, todo = todo[:max_steps - steps], []
            lams = [(vertices[j].reward - vertices[i].reward)
                    / (vertices[j].cost - vertices[i].cost) for i, j in edges]
            # an end optimal at the edge's own slope proves the edge: nothing lies above
            # its line, so no backward induction is needed there
            proven = [vertices[i].optimal_at(lam) or vertices[j].optimal_at(lam)
                      for (i, j), lam in zip(edges, lams, strict=True)]
            if progress is not None and any(proven):
                progress(sum(proven))
            split = [(edge, lam) for edge, lam, known in zip(edges, lams, proven, strict=True)
                     if not known]
            edges, lams = [e for e, _ in split], [lam for _, lam in split]
            mids = list(pool.map(solve, lams))
            steps += len(edges)
            for (i, j), lam, mid in zip(edges, lams, mids, strict=True):
                a, b = vertices[i], vertices[j]
                line = a.reward - lam * a.cost
                if mid.reward - lam * mid.cost <= line + TIE * max(1.0, abs(line)) \
                        or not a.cost < mid.cost < b.cost:
                    continue                    # a and b are adjacent on the front
                vertices.append(mid)
                k = len(vertices) - 1
                todo += [(i, k), (k, j)]
                if progress is not None:
                    progress.grow(2)
    return sorted(vertices, key=lambda v: v.cost)


def occupancy_lp(h: FiniteHorizon, reward: np.ndarray, cost: np.ndarray, budget: float,
                 gamma: float | None = None) -> tuple[float, float] | None:
    """The same problem as an LP over occupancies ``x[t, row] >= 0`` of the MDP in time:
    ``max sum_t gamma^t reward . x_t`` s.t. the flow of round t+1 is what round t sends and
    ``sum_t cost . x_t <= budget``; returns (value, cost), or None if infeasible. Variables:
    horizon x rows, so it is a cross-check for small models."""
    from scipy import sparse
    from scipy.optimize import linprog

    from .errors import SolverError
    mdp, horizon = h.kernel, h.horizon
    gamma = mdp.gamma if gamma is None else gamma
    n, m = mdp.n_states, mdp.n_rows
    # x flattened round by round: x[t * m + r]
    own = sparse.csr_array((np.ones(m), (mdp.row_state, np.arange(m))), shape=(n, m))
    into = mdp.csr().T.tocsr()                      # (n, m): what each row sends to a state
    start = np.zeros(n)
    start[mdp.initial] = 1.0
    first = sparse.hstack([own, sparse.csr_array((n, (horizon - 1) * m))])
    later = sparse.kron(sparse.eye(horizon - 1, horizon, k=1), own) \
        - sparse.kron(sparse.eye(horizon - 1, horizon), into)
    flows = sparse.vstack([first, later]).tocsr()
    weights = np.repeat(gamma ** np.arange(horizon), m) * np.tile(reward, horizon)
    spent = np.tile(cost, horizon)
    # HiGHS: simplex with crossover, so "optimal" is an optimal basis (no interior point's
    # inaccurate end)
    found = linprog(-weights, A_ub=spent[None, :], b_ub=[budget], A_eq=flows,
                    b_eq=np.concatenate([start, np.zeros((horizon - 1) * n)]),
                    bounds=(0, None), method="highs")
    if found.status == 2:
        return None
    if found.status != 0:
        raise SolverError(f"constrained occupancy LP: HiGHS ended with status {found.status} "
                          f"({found.message})")
    return float(weights @ found.x), float(spent @ found.x)
