"""The linear programs, through cvxpy with Clarabel (imported when a program is solved).

* :func:`linear_program`: ``min sum(v)  s.t.  v[s] >= reward[r] + gamma P_r v`` for every row r
  of s; its optimum is V*, and its greedy strategy, evaluated exactly, is the answer.
* :func:`occupancy_program`: the dual LP over discounted state-action occupancies ``x >= 0``,
  ``sum_{r in s} x_r - gamma sum_r P(s|r) x_r = mu_s``, ``max reward . x``; kept for
  constrained planning (its objective equals ``mu . V*``).

Anything but an optimal status from the solver is a :class:`~rtplan.mdp.solve.SolverError`,
never a result.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .core import MDP
from .errors import SolverError
from .solve import Solution, evaluate_rows, require_discount

LP_TOLERANCE = 1e-10   # Clarabel's gap and feasibility tolerances (its defaults are 1e-8)
LP_FALLBACK_TOLERANCE = 1e-8   # its own default, where 1e-10 ends inaccurate
# the default of what the LP's answer must meet: ||v - V*||_inf <= this, proven. An
# interior-point solution is accurate only to about the square root of the solver's
# tolerances, so the answer is not the LP's values but its greedy strategy evaluated exactly,
# whose Bellman residual proves the bound
LP_VALUE_TOLERANCE = 1e-9


def constraint_matrix(mdp: MDP):
    """``A = E - gamma P`` with ``E[r, state(r)] = 1``: row r of ``A v >= reward`` is r's
    Bellman inequality."""
    from scipy import sparse
    e = sparse.csr_array((np.ones(mdp.n_rows), (np.arange(mdp.n_rows), mdp.row_state)),
                         shape=(mdp.n_rows, mdp.n_states))
    return (e - mdp.gamma * mdp.csr()).tocsr()


def solve_with_clarabel(problem, what: str) -> float:
    """Solve the cvxpy ``problem`` with Clarabel at :data:`LP_TOLERANCE`, and again at
    :data:`LP_FALLBACK_TOLERANCE` where that ends "optimal_inaccurate" (an interior point
    that cannot close a gap of 1e-10 in double precision); returns the tolerance met. Any
    other end is a :class:`SolverError` naming ``what``, never a result."""
    import cvxpy as cp
    for tolerance in (LP_TOLERANCE, LP_FALLBACK_TOLERANCE):
        try:
            problem.solve(solver=cp.CLARABEL, tol_gap_abs=tolerance, tol_gap_rel=tolerance,
                          tol_feas=tolerance)
        except cp.error.SolverError as exc:
            raise SolverError(f"{what}: Clarabel failed ({exc})") from None
        if problem.status != cp.OPTIMAL_INACCURATE:
            break
    if problem.status != cp.OPTIMAL:
        raise SolverError(f"{what}: Clarabel returned status {problem.status!r}, not optimal")
    return tolerance


def linear_program(mdp: MDP, precision: float = LP_VALUE_TOLERANCE) -> Solution:
    """V* through ``min sum(v)  s.t.  (E - gamma P) v >= reward``, made exact.

    An interior-point solver (Clarabel, at :data:`LP_TOLERANCE`) gives the LP's optimum only
    to about the square root of its tolerances, so the answer is built from it in two steps:
    the LP's greedy strategy (a row per state), then that strategy's value by an exact sparse
    solve (:func:`~rtplan.mdp.solve.evaluate_rows`). With ``d = T v - v >= 0`` at that value,
    ``v <= V* <= v + ||d||_inf / (1 - gamma)``: the bound is proven, whatever the solver's
    accuracy.

    Parameters
    ----------
    mdp : MDP
        With ``gamma < 1``.
    precision : float
        The proven bound on ``||v - V*||_inf`` the answer must meet.

    Returns
    -------
    Solution
        ``values``: the exact value of the greedy strategy ``policy``; ``residual`` its
        Bellman residual, ``bound = residual / (1 - gamma)``; ``precision`` as given,
        and ``converged`` says whether ``bound <= precision`` (the strategy is then optimal
        to within ``precision`` everywhere). In ``extra``: the solver, its tolerances, the
        duality gap it achieved and ``lp_vs_strategy``, the largest difference between the
        LP's own values and the strategy's exact ones (the LP's error).
    """
    require_discount(mdp, "the LP")
    import cvxpy as cp
    a = constraint_matrix(mdp)
    v = cp.Variable(mdp.n_states)
    bellman = a @ v >= mdp.reward
    problem = cp.Problem(cp.Minimize(cp.sum(v)), [bellman])
    tolerance = solve_with_clarabel(problem, "primal LP")
    lp_values = np.asarray(v.value, dtype=float)
    y = np.asarray(bellman.dual_value, dtype=float)
    gap = abs(float(lp_values.sum()) - float(mdp.reward @ y))
    _, rows = mdp.bellman(lp_values)
    values = evaluate_rows(mdp, rows)
    tv, _ = mdp.bellman(values)
    residual = float(np.max(np.abs(tv - values), initial=0.0))
    bound = residual / (1.0 - mdp.gamma)
    return Solution(values=values, policy=rows, method="lp", algorithm="lp", gamma=mdp.gamma,
                    precision=precision, residual=residual, bound=bound,
                    converged=bound <= precision,
                    iterations=int(problem.solver_stats.num_iters or 0),
                    stopping_rule="the greedy strategy's proven bound <= precision",
                    extra={"solver": "clarabel", "solver_tolerance": tolerance,
                           "duality_gap": gap,
                           "lp_vs_strategy": float(np.max(np.abs(lp_values - values),
                                                          initial=0.0))})


@dataclass(frozen=True, eq=False)
class Occupancy:
    """The dual LP's answer.

    Attributes
    ----------
    x : ndarray, shape (n_rows,)
        Discounted occupancy of every row, from ``mu``.
    objective : float
        ``reward . x`` (= ``mu . V*``).
    policy : ndarray of int, shape (n_states,)
        Per state, its row of largest occupancy.
    values : ndarray, shape (n_states,)
        The exact value of the strategy greedy on ``duals``, as :func:`linear_program`
        reports: V* in every state ``mu`` reaches (elsewhere a lower bound).
    duals : ndarray, shape (n_states,)
        The flow constraints' duals: V* where ``mu`` reaches, to the solver's accuracy
        (about the square root of its tolerances; elsewhere not pinned).
    duality_gap : float
        ``|objective - mu . duals|``.
    """

    x: np.ndarray
    objective: float
    policy: np.ndarray
    values: np.ndarray
    duals: np.ndarray
    duality_gap: float


def occupancy_program(mdp: MDP, mu: np.ndarray | None = None) -> Occupancy:
    """``max reward . x`` over occupancies ``x >= 0`` with ``A^T x = mu`` (``mu``: the initial
    distribution, default the initial state). The policy takes, in each state, the row of
    largest occupancy (a visited state's rows with positive x are all optimal)."""
    require_discount(mdp, "the occupancy LP")
    import cvxpy as cp
    if mu is None:
        mu = np.zeros(mdp.n_states)
        mu[mdp.initial] = 1.0
    a = constraint_matrix(mdp)
    x = cp.Variable(mdp.n_rows, nonneg=True)
    flow = a.T @ x == mu
    problem = cp.Problem(cp.Maximize(mdp.reward @ x), [flow])
    solve_with_clarabel(problem, "occupancy LP")
    xs = np.maximum(np.asarray(x.value, dtype=float), 0.0)
    _, policy = mdp.group_max(xs)
    # the flow constraints' duals are the values V* (the primal LP's variables), as accurate
    # as an interior point leaves them: the values reported are their greedy strategy's
    duals = np.asarray(flow.dual_value, dtype=float)
    values = evaluate_rows(mdp, mdp.bellman(duals)[1])
    objective = float(mdp.reward @ xs)
    return Occupancy(x=xs, objective=objective, policy=policy, values=values, duals=duals,
                     duality_gap=abs(objective - float(mu @ duals)))
