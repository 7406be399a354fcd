"""Exact solvers. Each takes an :class:`~rtplan.mdp.core.MDP` and returns a :class:`Solution`
(the LPs are in :mod:`rtplan.mdp.lp`).

* :func:`backward_induction`: finite horizon T with terminal value 0,
  ``V_T = 0``, ``V_t = max_r reward[r] + gamma * P_r V_{t+1}``; exact up to rounding.
* :func:`value_iteration`: ``v <- T v`` until the McQueen-Porteus bounds certify
  ``||v - V*||_inf <= precision``: with ``d = T v - v`` and ``c = gamma / (1 - gamma)``,
  ``T v + c min(d) <= V* <= T v + c max(d)``; the midpoint is returned, its bound is
  ``c (max d - min d) / 2``. Stops at ``max_iter`` with ``converged=False`` otherwise.
* :func:`policy_iteration`: Howard's policy iteration with exact sparse linear solves.

Every infinite-horizon result reports ``residual = ||T v - v||_inf`` and ``bound``, a bound on
``||v - V*||_inf`` (``residual / (1 - gamma)`` unless the method has a sharper one).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .core import MDP
from .results import Answer


@dataclass(frozen=True, eq=False)
class Solution(Answer):
    """What a solver found, and how exact it is (the fields of :class:`~.results.Answer`).

    Attributes
    ----------
    values : ndarray
        Shape (n_states,) for an infinite horizon; (T + 1, n_states) for a finite one
        (``values[t]``: with t rounds done).
    policy : ndarray of int
        The chosen row of each state, shape (n_states,) or (T, n_states).
    gamma : float
        The discount factor used.
    precision : float or None
        The proven bound on ``||v - V*||_inf`` asked for; None for a method that takes none
        (backward induction is exact up to rounding, policy iteration stops when no state can
        improve). ``converged``: for value iteration and the LP, ``bound <= precision``; for
        policy iteration, no state can improve; backward induction always.
    extra : dict
        Method-specific numbers (e.g. the LP's duality gap).
    """

    values: np.ndarray
    policy: np.ndarray
    gamma: float
    precision: float | None
    extra: dict[str, Any] = field(default_factory=dict)

    def summary(self) -> dict[str, Any]:
        """The scalars of the result, for reports: method, gamma, precision, residual, bound,
        converged, the stopping rule, iterations and the extras."""
        return {"method": self.method, "gamma": self.gamma, "precision": self.precision,
                "residual": self.residual, "bound": self.bound, "converged": self.converged,
                "stopping_rule": self.stopping_rule, "iterations": self.iterations,
                **self.extra}


def backward_induction(mdp: MDP, horizon: int, reward: np.ndarray | None = None,
                       gamma: float | None = None, minimise: bool = False,
                       active: np.ndarray | None = None,
                       progress: Callable[[float], None] | None = None,
                       terminal: np.ndarray | None = None) -> Solution:
    """Finite-horizon optimum with terminal value 0 (or ``terminal``).

    ``V_T = 0`` and ``V_t(i) = max_{r in rows(i)} reward[r] + gamma * sum_j P(j|r) V_{t+1}(j)``
    (min with ``minimise``), for t = T-1 .. 0; exact up to rounding.

    Parameters
    ----------
    mdp : MDP
        Its rows are applied in every round.
    horizon : int
        T, the number of rounds.
    reward : ndarray, shape (n_rows,), optional
        Per-row reward instead of ``mdp.reward`` (e.g. the probability of entering a target,
        for bounded reachability with ``gamma=1``).
    gamma : float, optional
        Discount instead of ``mdp.gamma``.
    minimise : bool
        Minimise instead of maximise.
    active : ndarray of bool, shape (horizon, n_states), optional
        Limits round t to the states it marks. It must be closed forward (the successors of a
        state active at t are active at t+1), as the layers reachable from a set of start
        states are. Elsewhere values are 0 and the policy is the state's first row: not an
        answer.
    progress : callable, optional
        Called with 1 after each round.
    terminal : ndarray, shape (n_states,), optional
        ``V_T`` instead of 0 (e.g. what is earned after the horizon, in closed form).

    Returns
    -------
    Solution
        ``values`` of shape (horizon + 1, n_states), ``policy`` of shape (horizon, n_states).
    """
    from .horizon import FiniteHorizon  # the one engine (it imports Solution from here)
    return FiniteHorizon(mdp, horizon, active).optimum(reward, gamma, minimise, terminal,
                                                        progress)


def require_discount(mdp: MDP, method: str) -> None:
    """Refuse an undiscounted MDP for an infinite-horizon method.

    Parameters
    ----------
    mdp : MDP
    method : str
        The method's name, for the message.

    Raises
    ------
    ValueError
        Unless ``mdp.gamma < 1``.
    """
    if not mdp.gamma < 1.0:
        raise ValueError(f"{method} needs gamma < 1 (the model has {mdp.gamma}); "
                         "use backward induction over a finite horizon")


def bellman_residual(mdp: MDP, v: np.ndarray) -> float:
    r"""The Bellman residual :math:`\lVert T v - v \rVert_\infty`, with T the Bellman
    optimality operator of the MDP.

    Parameters
    ----------
    mdp : MDP
    v : ndarray, shape (n_states,)

    Returns
    -------
    float
    """
    return float(np.max(np.abs(mdp.bellman(v)[0] - v), initial=0.0))


def value_iteration(mdp: MDP, precision: float = 1e-10, max_iter: int = 100_000,
                    v0: np.ndarray | None = None) -> Solution:
    """Value iteration with the McQueen-Porteus stopping rule.

    Each step sets ``d = T v - v`` and ``c = gamma / (1 - gamma)``; then
    ``T v + c min(d) <= V* <= T v + c max(d)`` holds componentwise, so the midpoint
    ``v <- T v + c (min d + max d) / 2`` is within ``c (max d - min d) / 2`` of V*. The
    iteration stops as soon as that bound is at most ``precision``.

    Parameters
    ----------
    mdp : MDP
        With ``gamma < 1``.
    precision : float
        The certified bound on ``||v - V*||_inf`` to reach.
    max_iter : int
        At most this many steps; if the bound is not met, ``converged`` is False and the
        reported bound (which still holds) is the last one.
    v0 : ndarray, optional
        Start values (default 0).

    Returns
    -------
    Solution
        ``values`` and the greedy ``policy`` of shape (n_states,).
    """
    require_discount(mdp, "value iteration")
    c = mdp.gamma / (1.0 - mdp.gamma)
    v = np.zeros(mdp.n_states) if v0 is None else np.asarray(v0, dtype=float).copy()
    bound, it = np.inf, 0
    for it in range(1, max_iter + 1):  # noqa: B007 (the count is reported)
        tv, _ = mdp.bellman(v)
        d = tv - v
        lo, hi = float(d.min()), float(d.max())
        bound = c * (hi - lo) / 2.0
        v = tv + c * (lo + hi) / 2.0
        if bound <= precision:
            break
    tv, rows = mdp.bellman(v)
    return Solution(values=v, policy=rows, method="value-iteration",
                    algorithm="value-iteration", gamma=mdp.gamma,
                    precision=precision, residual=float(np.max(np.abs(tv - v), initial=0.0)),
                    bound=bound, converged=bound <= precision, iterations=it,
                    stopping_rule="the McQueen-Porteus bound <= precision")


def evaluate_rows(mdp: MDP, rows: np.ndarray, reward: np.ndarray | None = None) -> np.ndarray:
    """Exact discounted value of the stationary policy that takes ``rows`` (one per state):
    ``v = (I - gamma P_pi)^{-1} r_pi``, by a sparse LU solve (QuantEcon's ``evaluate_policy``).

    Parameters
    ----------
    mdp : MDP
    rows : ndarray of int, shape (n_states,)
    reward : ndarray, shape (n_rows,), optional
        Per-row reward instead of ``mdp.reward``.

    Returns
    -------
    ndarray, shape (n_states,)
    """
    from scipy.sparse import identity
    from scipy.sparse.linalg import spsolve
    reward = mdp.reward if reward is None else reward
    a = identity(mdp.n_states, format="csc") - mdp.gamma * mdp.csr(rows).tocsc()
    return np.atleast_1d(spsolve(a, reward[rows]))


def policy_iteration(mdp: MDP, max_iter: int = 10_000) -> Solution:
    """Howard's policy iteration with exact policy evaluation (:func:`evaluate_rows`).

    A state switches row only when another row is better by more than ``1e-12`` relative
    to the largest value (Howard's rule, which cannot cycle); it stops when no state
    switches. The reported bound is ``residual / (1 - gamma)``, which holds for any v.

    Parameters
    ----------
    mdp : MDP
        With ``gamma < 1``.
    max_iter : int
        At most this many improvements (``converged`` False if reached).

    Returns
    -------
    Solution
    """
    require_discount(mdp, "policy iteration")
    rows = mdp.row_start[:-1].copy()
    improve = np.ones(mdp.n_states, dtype=bool)
    it = 0
    for it in range(1, max_iter + 1):  # noqa: B007 (the count is reported)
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
    return Solution(values=v, policy=rows, method="policy-iteration",
                    algorithm="policy-iteration", gamma=mdp.gamma,
                    precision=None, residual=residual, bound=residual / (1.0 - mdp.gamma),
                    converged=not improve.any(), iterations=it,
                    stopping_rule="no state can improve")
