"""Unbounded reachability probabilities, P_min / P_max(F target), as a model checker computes
them: graph pre-computation first (:mod:`rtplan.mdp.graph`), then, on the states it leaves
undecided, a strategy from value iteration, evaluated exactly and improved until no state can
do better.

After removing the states with probability 0 (prob0a for max, prob0e for min) and 1, the
fixpoint on the rest is unique, so a strategy whose exact values no single-state change
improves (to :data:`CERTIFY`) attains the optimum, whatever the accuracy of the candidate.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .core import MDP
from .graph import prob0a, prob0e, prob1a, prob1e
from .solve import SolverError

CERTIFY = 1e-12          # a fixpoint to this residual (times the values' scale) is accepted
IMPROVEMENTS = 1000      # policy-improvement rounds before giving up (each is a sparse solve)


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


@dataclass(frozen=True)
class Reachability:
    """P_max or P_min(F target) in every state, and a strategy that attains it.

    Attributes
    ----------
    values : ndarray, shape (n_states,)
    rows : ndarray of int, shape (n_states,)
        The attaining strategy: a row per state.
    method : str
    residual : float
        max |Bellman(values) - values| on the undecided states (0 when the graph decides all).
    """

    values: np.ndarray
    rows: np.ndarray
    method: str
    residual: float


def _iterate(mdp: MDP, zero, one, maximise: bool, sweeps: int = 10_000) -> np.ndarray:
    """Value iteration from below, the graph's 0/1 states fixed: a candidate only."""
    x = np.where(one, 1.0, 0.0)
    for _ in range(sweeps):
        best, _ = mdp.group_max(mdp.expect(x), minimise=not maximise)
        new = np.where(one, 1.0, np.where(zero, 0.0, best))
        if np.max(np.abs(new - x), initial=0.0) <= CERTIFY:
            return new
        x = new
    return x


def reach_probability(mdp: MDP, target: np.ndarray, maximise: bool) -> Reachability:
    """P_max (``maximise``) or P_min of eventually reaching ``target``, in every state.

    Parameters
    ----------
    mdp : MDP
    target : ndarray of bool, shape (n_states,)
    maximise : bool

    Raises
    ------
    SolverError
        If policy improvement does not settle within :data:`IMPROVEMENTS` rounds.
    """
    zero = prob0a(mdp, target) if maximise else prob0e(mdp, target)
    one = (prob1e if maximise else prob1a)(mdp, target) | target
    maybe = ~(zero | one)
    if not maybe.any():
        values = np.where(one, 1.0, 0.0)
        _, rows = mdp.group_max(mdp.expect(values), minimise=not maximise)
        return Reachability(values=values, rows=rows, method="graph pre-computation",
                            residual=0.0)
    _, rows = mdp.group_max(mdp.expect(_iterate(mdp, zero, one, maximise)),
                            minimise=not maximise)
    for _ in range(IMPROVEMENTS):
        v = absorption_probability(mdp.chain(rows), target)
        v = np.where(one, 1.0, np.where(zero, 0.0, v))
        best, greedy = mdp.group_max(mdp.expect(v), minimise=not maximise)
        better = maybe & ((best > v + CERTIFY) if maximise else (best < v - CERTIFY))
        if not better.any():
            return Reachability(
                values=v, rows=rows,
                method=("graph pre-computation + value iteration; its strategy evaluated "
                        "exactly and improved to a certified fixpoint"),
                residual=float(np.max(np.abs(best - v)[maybe], initial=0.0)))
        rows = np.where(better, greedy, rows)
    raise SolverError(f"reachability: policy improvement did not settle in {IMPROVEMENTS} "
                      "rounds")
