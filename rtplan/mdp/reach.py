"""Unbounded reachability probabilities, P_min / P_max(F target), as a model checker computes
them: graph pre-computation first (:mod:`rtplan.graph`), then an LP on the remaining states.

After removing the states with probability 0 (prob0a for max, prob0e for min) and 1, the
fixpoint on the rest is unique, and

* P_max is the least x with ``x_s >= P_r x`` for every row r of s: ``min sum(x)``;
* P_min is the greatest x with ``x_s <= P_r x`` for every row r of s: ``max sum(x)``.
"""

from __future__ import annotations

import numpy as np

from .core import MDP
from .graph import prob0a, prob0e, prob1a, prob1e
from .lp import solve_with_clarabel
from .solve import SolverError


def absorption_probability(chain: MDP, target: np.ndarray) -> np.ndarray:
    """P(F target) in every state of a Markov chain (an MDP with one row per state): 0 and 1
    from the graph, the rest from ``(I - P_mm) x_m = P_m1`` on the remaining states m."""
    if np.any(np.diff(chain.row_start) != 1):
        raise ValueError("absorption_probability takes a Markov chain (one row per state)")
    zero, one = prob0a(chain, target), prob1a(chain, target) | target
    x = np.where(one, 1.0, 0.0)
    maybe = np.flatnonzero(~(zero | one))
    if maybe.size:
        from scipy.sparse import identity
        from scipy.sparse.linalg import spsolve
        p = chain.csr()[maybe]
        a = identity(maybe.size, format="csc") - p[:, maybe].tocsc()
        x[maybe] = np.atleast_1d(spsolve(a, p @ x))
    return x


def reach_probability(mdp: MDP, target: np.ndarray, maximise: bool) -> tuple[np.ndarray, str]:
    """P_max (``maximise``) or P_min of eventually reaching ``target``, in every state.

    Parameters
    ----------
    mdp : MDP
    target : ndarray of bool, shape (n_states,)
    maximise : bool

    Returns
    -------
    (ndarray, str)
        The probabilities, and how they were found ("graph pre-computation", or with the LP).
    """
    zero = prob0a(mdp, target) if maximise else prob0e(mdp, target)
    one = (prob1e if maximise else prob1a)(mdp, target) | target
    x = np.where(one, 1.0, 0.0)
    maybe = ~(zero | one)
    if not maybe.any():
        return x, "graph pre-computation"
    import cvxpy as cp
    from scipy import sparse
    idx = np.flatnonzero(maybe)
    pos = np.full(mdp.n_states, -1)
    pos[idx] = np.arange(idx.size)
    rows = np.flatnonzero(maybe[mdp.row_state])
    p = mdp.csr(rows)
    known = p @ x                                       # mass into fixed states (0 or 1)
    p_maybe = p[:, idx]
    e = sparse.csr_array((np.ones(rows.size), (np.arange(rows.size), pos[mdp.row_state[rows]])),
                         shape=(rows.size, idx.size))
    v = cp.Variable(idx.size)
    if maximise:
        problem = cp.Problem(cp.Minimize(cp.sum(v)), [(e - p_maybe) @ v >= known, v >= 0])
    else:
        problem = cp.Problem(cp.Maximize(cp.sum(v)), [(e - p_maybe) @ v <= known, v <= 1])
    solve_with_clarabel(problem, "reachability LP")
    if v.value is None:
        raise SolverError("reachability LP returned no values")
    x[idx] = np.clip(v.value, 0.0, 1.0)
    return x, "graph pre-computation + LP (clarabel)"
