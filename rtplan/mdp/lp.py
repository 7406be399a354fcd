"""The linear programs, through cvxpy with Clarabel (imported when a program is solved).

* :func:`linear_program`: ``min sum(v)  s.t.  v[s] >= reward[r] + gamma P_r v`` for every row r
  of s; its optimum is V*.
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
from .solve import Solution, SolverError, require_discount

LP_TOLERANCE = 1e-10   # Clarabel's gap and feasibility tolerances (its defaults are 1e-8)
# what a value from the LP is asked to meet: ||v - V*||_inf <= this, proven by the bound
# residual / (1 - gamma); an interior-point answer is accurate to about the square root of
# the solver's tolerances, so the LP is a cross-check, not the exact method
LP_VALUE_TOLERANCE = 1e-6


def constraint_matrix(mdp: MDP):
    """``A = E - gamma P`` with ``E[r, state(r)] = 1``: row r of ``A v >= reward`` is r's
    Bellman inequality."""
    from scipy import sparse
    e = sparse.csr_array((np.ones(mdp.n_rows), (np.arange(mdp.n_rows), mdp.row_state)),
                         shape=(mdp.n_rows, mdp.n_states))
    return (e - mdp.gamma * mdp.csr()).tocsr()


def solve_with_clarabel(problem, what: str) -> None:
    """Solve the cvxpy ``problem`` with Clarabel at :data:`LP_TOLERANCE`; raise
    :class:`SolverError` (naming ``what``) unless the status is optimal."""
    import cvxpy as cp
    try:
        problem.solve(solver=cp.CLARABEL, tol_gap_abs=LP_TOLERANCE, tol_gap_rel=LP_TOLERANCE,
                      tol_feas=LP_TOLERANCE)
    except cp.error.SolverError as exc:
        raise SolverError(f"{what}: Clarabel failed ({exc})") from None
    if problem.status != cp.OPTIMAL:
        raise SolverError(f"{what}: Clarabel returned status {problem.status!r}, not optimal")


def linear_program(mdp: MDP) -> Solution:
    """V* as the optimum of ``min sum(v)  s.t.  (E - gamma P) v >= reward``.

    Parameters
    ----------
    mdp : MDP
        With ``gamma < 1``.

    Returns
    -------
    Solution
        The LP's values and their greedy rows; ``residual`` is the Bellman residual the values
        achieve, ``bound = residual / (1 - gamma)`` (it holds for any values), ``tolerance``
        is :data:`LP_VALUE_TOLERANCE` and ``converged`` says whether the bound meets it. In
        ``extra``: the solver, its tolerances and the duality gap it achieved.
    """
    require_discount(mdp, "the LP")
    import cvxpy as cp
    a = constraint_matrix(mdp)
    v = cp.Variable(mdp.n_states)
    bellman = a @ v >= mdp.reward
    problem = cp.Problem(cp.Minimize(cp.sum(v)), [bellman])
    solve_with_clarabel(problem, "primal LP")
    values = np.asarray(v.value, dtype=float)
    y = np.asarray(bellman.dual_value, dtype=float)
    gap = abs(float(values.sum()) - float(mdp.reward @ y))
    tv, rows = mdp.bellman(values)
    residual = float(np.max(np.abs(tv - values)))
    bound = residual / (1.0 - mdp.gamma)
    return Solution(values=values, policy=rows, method="lp", gamma=mdp.gamma,
                    tolerance=LP_VALUE_TOLERANCE, residual=residual, bound=bound,
                    converged=bound <= LP_VALUE_TOLERANCE,
                    iterations=int(problem.solver_stats.num_iters or 0),
                    extra={"solver": "clarabel", "solver_tolerance": LP_TOLERANCE,
                           "duality_gap": gap})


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
        The flow constraints' duals: V* in every state ``mu`` reaches (elsewhere not pinned).
    duality_gap : float
        ``|objective - mu . values|``.
    """

    x: np.ndarray
    objective: float
    policy: np.ndarray
    values: np.ndarray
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
    # the flow constraints' duals are the values V* (the primal LP's variables)
    values = np.asarray(flow.dual_value, dtype=float)
    objective = float(mdp.reward @ xs)
    return Occupancy(x=xs, objective=objective, policy=policy, values=values,
                     duality_gap=abs(objective - float(mu @ values)))
