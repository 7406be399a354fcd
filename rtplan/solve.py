"""Exact solvers. Each takes an :class:`~rtplan.mdp.MDP` and returns a :class:`Solution`.

* :func:`backward_induction`: finite horizon T with terminal value 0,
  ``V_T = 0``, ``V_t = max_r reward[r] + gamma * P_r V_{t+1}``; exact up to rounding.
* :func:`value_iteration`: ``v <- T v`` until the McQueen-Porteus bounds certify
  ``||v - V*||_inf <= tol``: with ``d = T v - v`` and ``c = gamma / (1 - gamma)``,
  ``T v + c min(d) <= V* <= T v + c max(d)``; the midpoint is returned, its bound is
  ``c (max d - min d) / 2``. Stops at ``max_iter`` with ``converged=False`` otherwise.
* :func:`policy_iteration`: Howard's policy iteration with exact sparse linear solves.
* :func:`linear_program`: ``min sum(v)  s.t.  v[s] >= reward[r] + gamma P_r v  for every row r
  of s``, through cvxpy with Clarabel; anything but an optimal status is an error.
* :func:`occupancy_program`: the dual LP over discounted state-action occupancies
  ``x >= 0``, ``sum_{r in s} x_r - gamma sum_r P(s|r) x_r = mu_s``, ``max reward . x``; kept for
  constrained planning (its objective equals ``mu . V*``).

Every infinite-horizon result reports ``residual = ||T v - v||_inf`` and ``bound``, a bound on
``||v - V*||_inf`` (``residual / (1 - gamma)`` unless the method has a sharper one).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .mdp import MDP


class SolverError(RuntimeError):
    """A numerical solver failed or returned an inaccurate answer."""


@dataclass(frozen=True, eq=False)
class Solution:
    """What a solver found.

    ``values`` has shape (n_states,) for an infinite horizon and (T+1, n_states) for a finite
    one (``values[t]`` with t rounds done); ``policy`` holds the chosen row of each state,
    shape (n_states,) or (T, n_states).
    """

    values: np.ndarray
    policy: np.ndarray
    method: str
    gamma: float
    tolerance: float
    residual: float
    bound: float
    converged: bool
    iterations: int
    extra: dict = field(default_factory=dict)

    def summary(self) -> dict:
        return {"method": self.method, "gamma": self.gamma, "tolerance": self.tolerance,
                "residual": self.residual, "bound": self.bound, "converged": self.converged,
                "iterations": self.iterations, **self.extra}


def backward_induction(mdp: MDP, horizon: int, reward: np.ndarray | None = None,
                       gamma: float | None = None, minimise: bool = False,
                       active: np.ndarray | None = None) -> Solution:
    """Finite-horizon optimum with ``V_T = 0``; ``reward``/``gamma`` override the MDP's (to
    compute e.g. a reachability probability with ``gamma=1``).

    ``active`` (shape (horizon, n_states), optional) limits round t to the states it marks;
    it must be closed forward (the successors of a state active at t are active at t+1), as
    the layers reachable from a set of start states are. Elsewhere values are 0 and the
    policy is the state's first row: not an answer.
    """
    reward = mdp.reward if reward is None else reward
    gamma = mdp.gamma if gamma is None else gamma
    values = np.zeros((horizon + 1, mdp.n_states))
    policy = np.tile(mdp.row_start[:-1], (horizon, 1))
    for t in range(horizon - 1, -1, -1):
        if active is None:
            q = reward + gamma * mdp.expect(values[t + 1])
            values[t], policy[t] = mdp.group_max(q, minimise)
        else:
            states = np.flatnonzero(active[t])
            rows = mdp.rows_of(states)
            q = reward[rows] + gamma * mdp.expect(values[t + 1], rows)
            values[t, states], policy[t, states] = mdp.group_max(q, minimise, states)
    return Solution(values, policy, "backward-induction", gamma, 0.0, 0.0, 0.0, True, horizon)


def _require_discount(mdp: MDP, method: str) -> None:
    if not mdp.gamma < 1.0:
        raise ValueError(f"{method} needs gamma < 1 (the model has {mdp.gamma}); "
                         "use the episodic form and backward induction")


def bellman_residual(mdp: MDP, v: np.ndarray) -> float:
    return float(np.max(np.abs(mdp.bellman(v)[0] - v), initial=0.0))


def value_iteration(mdp: MDP, tol: float = 1e-10, max_iter: int = 100_000,
                    v0: np.ndarray | None = None) -> Solution:
    _require_discount(mdp, "value iteration")
    c = mdp.gamma / (1.0 - mdp.gamma)
    v = np.zeros(mdp.n_states) if v0 is None else np.asarray(v0, dtype=float).copy()
    bound, it = np.inf, 0
    for it in range(1, max_iter + 1):
        tv, _ = mdp.bellman(v)
        d = tv - v
        lo, hi = float(d.min()), float(d.max())
        bound = c * (hi - lo) / 2.0
        v = tv + c * (lo + hi) / 2.0
        if bound <= tol:
            break
    tv, rows = mdp.bellman(v)
    return Solution(v, rows, "value-iteration", mdp.gamma, tol,
                    float(np.max(np.abs(tv - v), initial=0.0)), bound, bound <= tol, it)


def evaluate_rows(mdp: MDP, rows: np.ndarray, reward: np.ndarray | None = None) -> np.ndarray:
    """Exact discounted value of the stationary policy choosing ``rows`` (one per state):
    ``v = (I - gamma P_pi)^{-1} r_pi``."""
    from scipy.sparse import identity
    from scipy.sparse.linalg import spsolve
    reward = mdp.reward if reward is None else reward
    a = identity(mdp.n_states, format="csc") - mdp.gamma * mdp.csr(rows).tocsc()
    return np.atleast_1d(spsolve(a, reward[rows]))


def policy_iteration(mdp: MDP, max_iter: int = 10_000) -> Solution:
    _require_discount(mdp, "policy iteration")
    rows = mdp.row_start[:-1].copy()
    for it in range(1, max_iter + 1):
        v = evaluate_rows(mdp, rows)
        q = mdp.q_values(v)
        best, greedy = mdp.group_max(q)
        # keep the current row unless another is better beyond rounding: Howard's rule,
        # which cannot cycle
        scale = 1e-12 * max(1.0, float(np.max(np.abs(best))))
        improve = best > q[rows] + scale
        if not improve.any():
            break
        rows = np.where(improve, greedy, rows)
    residual = bellman_residual(mdp, v)
    return Solution(v, rows, "policy-iteration", mdp.gamma, 0.0, residual,
                    residual / (1.0 - mdp.gamma), not improve.any(), it)


def _constraint_matrix(mdp: MDP):
    """``A = E - gamma P`` with ``E[r, state(r)] = 1``: row r of ``A v >= reward`` is r's
    Bellman inequality."""
    from scipy import sparse
    e = sparse.csr_array((np.ones(mdp.n_rows), (np.arange(mdp.n_rows), mdp.row_state)),
                         shape=(mdp.n_rows, mdp.n_states))
    return (e - mdp.gamma * mdp.csr()).tocsr()


LP_TOLERANCE = 1e-10   # Clarabel's gap and feasibility tolerances (its defaults are 1e-8)


def _solve_cvxpy(problem, what: str) -> None:
    import cvxpy as cp
    try:
        problem.solve(solver=cp.CLARABEL, tol_gap_abs=LP_TOLERANCE, tol_gap_rel=LP_TOLERANCE,
                      tol_feas=LP_TOLERANCE)
    except cp.error.SolverError as exc:
        raise SolverError(f"{what}: Clarabel failed ({exc})") from None
    if problem.status != cp.OPTIMAL:
        raise SolverError(f"{what}: Clarabel returned status {problem.status!r}, not optimal")


def linear_program(mdp: MDP) -> Solution:
    _require_discount(mdp, "the LP")
    import cvxpy as cp
    a = _constraint_matrix(mdp)
    v = cp.Variable(mdp.n_states)
    bellman = a @ v >= mdp.reward
    problem = cp.Problem(cp.Minimize(cp.sum(v)), [bellman])
    _solve_cvxpy(problem, "primal LP")
    values = np.asarray(v.value, dtype=float)
    y = np.asarray(bellman.dual_value, dtype=float)
    gap = abs(float(values.sum()) - float(mdp.reward @ y))
    tv, rows = mdp.bellman(values)
    residual = float(np.max(np.abs(tv - values)))
    return Solution(values, rows, "lp", mdp.gamma, LP_TOLERANCE, residual,
                    residual / (1.0 - mdp.gamma),
                    True, int(problem.solver_stats.num_iters or 0),
                    {"solver": "clarabel", "duality_gap": gap})


@dataclass(frozen=True, eq=False)
class Occupancy:
    """The dual LP's answer: discounted occupancy ``x`` of every row, from ``mu``."""

    x: np.ndarray
    objective: float
    policy: np.ndarray
    values: np.ndarray      # the flow duals: V* in every state mu reaches (elsewhere not pinned)
    duality_gap: float


def occupancy_program(mdp: MDP, mu: np.ndarray | None = None) -> Occupancy:
    """``max reward . x`` over occupancies ``x >= 0`` with ``A^T x = mu`` (``mu``: the initial
    distribution, default the initial state). The policy takes, in each state, the row of
    largest occupancy (a visited state's rows with positive x are all optimal)."""
    _require_discount(mdp, "the occupancy LP")
    import cvxpy as cp
    if mu is None:
        mu = np.zeros(mdp.n_states)
        mu[mdp.initial] = 1.0
    a = _constraint_matrix(mdp)
    x = cp.Variable(mdp.n_rows, nonneg=True)
    flow = a.T @ x == mu
    problem = cp.Problem(cp.Maximize(mdp.reward @ x), [flow])
    _solve_cvxpy(problem, "occupancy LP")
    xs = np.maximum(np.asarray(x.value, dtype=float), 0.0)
    _, policy = mdp.group_max(xs)
    # the flow constraints' duals are the values V* (the primal LP's variables)
    values = np.asarray(flow.dual_value, dtype=float)
    objective = float(mdp.reward @ xs)
    return Occupancy(xs, objective, policy, values, abs(objective - float(mu @ values)))
