"""Unbounded reachability probabilities, P_min / P_max(F target), as a model checker computes
them: graph pre-computation first (:mod:`rtplan.mdp.graph`), then, on the states it leaves
undecided, one of three sound methods. Each iterative one needs the Bellman operator's
fixpoint to be unique there: for P_min the states with P_min = 0 (prob0e) are removed, and
with them every end component; for P_max the maximal end components of the undecided
states are collapsed (each one's value is its best exit's), as in Baier et al., CAV 2017.

* **optimistic value iteration** (Hartmanns & Kaminski, CAV 2020; :func:`verified_values`):
  one iterate, topologically and Gauss-Seidel, its limit extrapolated from the rate its
  changes shrink at, and a guess of bounds around it proven by sweeps in which the upper
  one falls and the lower one rises. One vector to iterate instead of two: the default.
  Under ``auto``, a strongly connected block on which the iteration stalls (it has done
  :data:`STALL_SWEEPS` sweeps and predicts 8 times as many) is solved instead, by policy
  iteration on the block alone (:func:`solve_block`), each strategy's system exactly where
  its LU fits :data:`BLOCK_FILL_BUDGET` entries and :data:`BLOCK_WORK_BUDGET` multiply-adds
  (counted on the pattern of its first strategy), else, if the block stalls again
  :data:`KRYLOV_STALL_SWEEPS` sweeps later, by GMRES preconditioned with an incomplete LU
  (:func:`krylov_solve`), and the guess is made around that solution and proven by the
  same sweeps (the solve gives the centre, never the proof).
* **interval iteration** (Haddad & Monmege 2018): values from below and from above, until
  they are within ``2 * precision`` of each other; the midpoint is within ``precision`` of
  the optimum, a proven bound. It needs no guess, and answers where optimistic value
  iteration proves nothing.
* **exact**: the strategy that interval iteration's values suggest, evaluated exactly (a
  sparse LU solve on its Markov chain) and improved by Howard's rule until no state can do
  better. The value is then attained by the strategy and is a fixpoint of the Bellman
  operator, so it is at least the least fixpoint, which is the optimum (Baier & Katoen,
  Thm. 10.100); no strategy exceeds the optimum, so the two are equal. Exact up to the
  solve's rounding; but a sparse LU of a graph without structure fills in (5,000 random
  states: 4.6 million entries), so ``auto`` keeps it for up to :data:`EXACT_LIMIT`
  undecided states.

The strategy returned moves towards the target in the states where P_max = 1 (choosing by
value would not: every row that stays there scores 1, self-loops too), and in a collapsed
end component heads for its best exit.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from functools import cache
from typing import Any, NamedTuple

import numpy as np

from .core import CSR, MDP
from .errors import SolverError
from .graph import (
    almost_sure,
    attractor,
    avoiding,
    downstream_first,
    end_components,
    prob0a,
    prob1a,
)
from .results import Answer

CERTIFY = 1e-12          # a fixpoint to this residual (times the values' scale) is accepted
IMPROVEMENTS = 1000      # policy-improvement rounds before giving up (each is a sparse solve)
PRECISION = 1e-9         # interval iteration's default: half the width it stops at
EXACT_LIMIT = 2000       # ``auto`` solves exactly up to this many undecided states
MAX_SWEEPS = 1_000_000   # interval iteration stops here with the bound it has reached
# ``auto`` gives iteration this many sweeps before it solves exactly instead, if the LU is
# affordable (:func:`lu_affordable`): a model that mixes slowly (a long random walk) needs
# ~n^2 sweeps, and is the kind whose LU stays sparse
AUTO_SWEEPS = 1000
LU_BUDGET = 20_000_000   # entries an LU may fill in, by the bandwidth bound n * b
# entries one block's LU may fill in, by its envelope (the solve of a block that stalls the
# iteration, :func:`verified_values`; 40k states of randomised consensus: 2.3e7, 0.3 s;
# at most ~1.2 GB)
BLOCK_FILL_BUDGET = 100_000_000
# :func:`verified_values` solves a strongly connected block exactly once the iteration has
# done this many sweeps of it and predicts 8 times as many more (a slow leak): a block that
# contracts by 0.85 a sweep is proven in ~130, and cheaper so than factored
STALL_SWEEPS = 32
# multiply-adds one LU of a block's solve may take (:func:`rtplan.mdp.graphloops.lu_cost`;
# SuperLU without supernodes does ~1e9 a second here, and so does the count before it
# stops): randomised consensus's blocks take up to 2.9e6 (41,914 states), a block of 4,020
# states left by collapsing clusters of reward 0 (tests/test_property_forms.py) 3.2e8 (0.3 s
# a solve, where the iteration proves nothing in 1,000 sweeps), a strongly connected block
# of 15,897 random states 3.2e10 (32 s a solve, where 157 sweeps prove the whole model)
BLOCK_WORK_BUDGET = 500_000_000
BLOCK_IMPROVEMENTS = 100   # policy-improvement rounds of one block's exact solve
DENSE_FILL = 8             # an LU this many times as dense as its matrix is reordered
POLISH_PATIENCE = 3        # rounds past CERTIFY without a smaller residual, and it stops
# a block's exact solve, settled to CERTIFY, goes on to improve a row that gains more than
# this (relative to max(1, |v|)): a guess of width w around it proves itself only where the
# block leaks more than the solve's residual over w a step, and slow blocks leak ~1e-6
# (CERTIFY leaves residuals of 1e-12 on randomised consensus)
POLISH_GAIN = 4 * 2.220446049250313e-16
# a block whose LU would not fit has each strategy's system solved by GMRES, preconditioned
# by SuperLU's incomplete LU (dropping entries below ILU_DROP, relative, and filling in at
# most ILU_FILL times the matrix's entries), towards KRYLOV_RESIDUAL relative to the
# right-hand side within KRYLOV_ITERATIONS, and kept if it gets within KRYLOV_ACCEPT
# (rounding stops GMRES short of 1e-14 where a block leaks 1e-3 a step: 5.5e-14). A block
# of 24,725 states left by collapsing clusters of reward 0, leaking 2.6e-4 a sweep, takes
# 13 strategies, each solved in a few iterations (0.05-0.4 s). It is tried only on a block
# that stalls again KRYLOV_STALL_SWEEPS sweeps after its LU was refused: a random block of
# 15,897 states, whose refused LU would take 3.2e10 multiply-adds, is proven in 157 sweeps,
# and its incomplete LU takes 2.2 s, ~7,000 sweeps
ILU_DROP = 1e-5
ILU_FILL = 10
KRYLOV_STALL_SWEEPS = 256
KRYLOV_RESIDUAL = 1e-14
KRYLOV_ACCEPT = 1e-12
KRYLOV_ITERATIONS = 200      # in restarts of KRYLOV_RESTART
KRYLOV_RESTART = 50
METHODS = ("auto", "exact", "optimistic", "interval")


def absorbing_at(mdp: MDP, stop: np.ndarray) -> tuple[MDP, np.ndarray]:
    """The MDP with the ``stop`` states made absorbing (one self-loop each, of action -1),
    the other rows kept in place, rewards dropped (reachability needs none); and each of its
    rows' row in ``mdp`` (-1 for a made-up self-loop)."""
    from .reachloops import absorbing_at as arrays
    row_start, old_row, indptr, indices, data = arrays(mdp.csr_arrays, stop)
    row_action = np.where(old_row < 0, -1, mdp.row_action[old_row])
    reduced = MDP(row_start=row_start, row_action=row_action, indptr=indptr, indices=indices,
                  data=data, entry_reward=np.zeros(indptr[-1]), gamma=1.0,
                  initial=mdp.initial, row_tolerance=mdp.row_tolerance, derived=True)
    return reduced, old_row


def collapsed(mdp: MDP, component: np.ndarray,
              internal: np.ndarray) -> tuple[MDP, np.ndarray, np.ndarray]:
    """The MDP with each end component (``component[s] >= 0``, numbered from 0) collapsed
    into its first state: that state takes the rows of all its members but the
    ``internal`` ones, every entry into a member goes to it, and a state left without rows
    (the other members, and a component without a way out) gets one self-loop (of action
    -1). Returns it, each of its rows' row in ``mdp`` (-1 for a made-up self-loop), and
    the state each state went to. States keep their numbers; rewards are dropped."""
    n = mdp.n_states
    rep = np.arange(n)
    member = np.flatnonzero(component >= 0)
    first = np.full(int(component.max(initial=-1)) + 1, n)
    np.minimum.at(first, component[member], member)
    rep[member] = first[component[member]]
    kept = np.flatnonzero(~internal)
    idle = np.flatnonzero(np.bincount(rep[mdp.row_state[kept]], minlength=n) == 0)
    owner = np.concatenate([rep[mdp.row_state[kept]], idle])
    order = np.argsort(owner, kind="stable")
    owner, old_row = owner[order], np.concatenate([kept, np.full(idle.size, -1)])[order]
    made_up = old_row < 0
    length = np.where(made_up, 1, np.diff(mdp.indptr)[np.maximum(old_row, 0)])
    indptr = np.concatenate([[0], np.cumsum(length)])
    # entry k of a new row is entry k of its old one
    at = np.repeat(np.where(made_up, 0, mdp.indptr[np.maximum(old_row, 0)]) - indptr[:-1],
                   length) + np.arange(indptr[-1])
    loop = np.repeat(made_up, length)
    indices = np.where(loop, np.repeat(owner, length), rep[mdp.indices[at]])
    data = np.where(loop, 1.0, mdp.data[at])
    row_start = np.concatenate([[0], np.cumsum(np.bincount(owner, minlength=n))])
    quotient = MDP(row_start=row_start,
                   row_action=np.where(made_up, -1, mdp.row_action[np.maximum(old_row, 0)]),
                   indptr=indptr, indices=indices, data=data,
                   entry_reward=np.zeros(indptr[-1]), gamma=1.0, initial=int(rep[mdp.initial]),
                   row_tolerance=mdp.row_tolerance, derived=True)
    return quotient, old_row, rep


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
class Reachability(Answer):
    """P_max or P_min(F target) in every state (or, from :func:`verified_values`, a total
    reward), a strategy that attains it, and how exact it is (the fields of
    :class:`~.results.Answer`; ``bound``: max |values - optimum| proven, 0 for an exact
    answer, the half-width for an iteration's).

    Attributes
    ----------
    values : ndarray, shape (n_states,)
    lower, upper : ndarray, shape (n_states,)
        Proven bounds on the optimum (equal to ``values`` for an exact answer).
    rows : ndarray of int, shape (n_states,)
        The strategy: a row per state (for an interval answer, the one its values suggest).
    """

    values: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    rows: np.ndarray


def _to_collapse(mdp: MDP, maybe: np.ndarray, maximise: bool):
    """The end components that make the fixpoint unique once collapsed: for P_max, the
    maximal ones of the undecided states (:func:`end_components`); for P_min none, as
    prob0e removed every end component of the undecided."""
    if maximise:
        return end_components(mdp, maybe)
    return np.full(mdp.n_states, -1), np.zeros(mdp.n_rows, dtype=bool)


def _groups(mdp: MDP, maybe: np.ndarray, maximise: bool):
    """The undecided states grouped for interval iteration, the rows to skip, and the
    groups' blocks (one per strongly connected component, downstream first): ``(groups,
    members, internal, component, blocks)``."""
    from . import reachloops
    component, internal = _to_collapse(mdp, maybe, maximise)
    n_components = int(component.max(initial=-1)) + 1
    order, scc = downstream_first(mdp, maybe)
    groups, members = reachloops.grouped(order, component, n_components)
    # an end component lies inside one strongly connected one: the blocks are contiguous
    return groups, members, internal, component, _runs(scc[members[groups[:-1]]])


def _runs(labels: np.ndarray) -> np.ndarray:
    """Where the runs of equal ``labels`` start, and their end: ``[0, ..., labels.size]``."""
    return np.concatenate([[0], np.flatnonzero(np.diff(labels)) + 1, [labels.size]])


def _interval(mdp: MDP, zero, one, maybe, maximise: bool, precision: float, rows,
              max_sweeps: int, go_on: Callable[[], bool] | None = None):
    """Interval iteration on the undecided states, and the strategy its values suggest
    (written into ``rows``): ``(lower, upper, sweeps)``. Unsettled after ``max_sweeps``, it
    goes on (from where it is) to :data:`MAX_SWEEPS` if ``go_on()`` says so."""
    from . import reachloops
    from .graphloops import backward_search
    groups, members, internal, component, blocks = _groups(mdp, maybe, maximise)
    bounds = np.stack([np.where(one, 1.0, 0.0), np.where(zero, 0.0, 1.0)], axis=1)
    csr = mdp.csr_arrays
    sweeps, width = reachloops.interval_iteration(csr, groups, members, internal, blocks,
                                                  bounds, maximise, precision, max_sweeps)
    if width > 2 * precision and go_on is not None and go_on():
        more, _ = reachloops.interval_iteration(csr, groups, members, internal, blocks,
                                                bounds, maximise, precision,
                                                MAX_SWEEPS - sweeps)
        sweeps += more
    lower, upper = bounds[:, 0].copy(), bounds[:, 1].copy()
    exits = reachloops.greedy(csr, 0.5 * (lower + upper), groups, members, internal,
                              maximise, rows)
    collapsed = component[members[groups[:-1]]] >= 0
    if collapsed.any():              # the rest of each end component heads for its exit
        start = np.zeros(mdp.n_states, dtype=bool)
        start[exits[collapsed]] = True
        backward_search(*mdp.rows_into_index, start, ~maybe, internal, rows)
    return lower, upper, sweeps


def _optimistic(mdp: MDP, zero, one, maybe, maximise: bool, precision: float, rows,
                max_sweeps: int, go_on: Callable[[], bool] | None = None,
                exact_blocks: bool = False):
    """Optimistic value iteration (:func:`verified_values`, ``exact_blocks`` as there) on
    the undecided states, their value the total reward ``P(next in one)`` with the other
    states at 0; for P_max on the model with the undecided states' maximal end components
    collapsed (:func:`collapsed`), for P_min as it is (prob0e left none): either way the
    fixpoint is unique, which the proof needs. Returns ``(lower, upper, found,
    collapsed)``: the bounds, the iteration's own :class:`Reachability` (its method,
    sweeps) and whether end components were collapsed, with the strategy its values
    suggest written into ``rows``; None if ``go_on()`` said not to go on unproven, or if no
    bound was proven within :data:`MAX_SWEEPS` sweeps."""
    from .graphloops import backward_search
    component, internal = _to_collapse(mdp, maybe, maximise)
    merged = bool(np.any(component >= 0))
    model, old_row, rep = collapsed(mdp, component, internal) if merged else \
        (mdp, np.arange(mdp.n_rows), np.arange(mdp.n_states))
    into_one = np.bincount(model.entry_row, weights=model.data * one[model.indices],
                           minlength=model.n_rows)
    lead = np.flatnonzero(maybe & (rep == np.arange(mdp.n_states)))
    try:
        found = verified_values(model, into_one, 1.0, lead, np.ones(model.n_rows, dtype=bool),
                                maximise, precision, max_sweeps, go_on, exact_blocks)
    except SolverError:
        return None
    if found is None:
        return None
    # a probability's bounds: no wider than [0, 1]
    lower = np.where(one, 1.0, np.clip(found.lower[rep], 0.0, 1.0))
    upper = np.where(one, 1.0, np.clip(found.upper[rep], 0.0, 1.0))
    chosen = old_row[found.rows[lead]]
    real = chosen >= 0
    owner = mdp.row_state[chosen[real]]            # a MEC's exit, or the state itself
    rows[owner] = chosen[real]
    if merged:                         # the rest of each end component heads for its exit
        start = np.zeros(mdp.n_states, dtype=bool)
        start[owner[component[owner] >= 0]] = True
        backward_search(*mdp.rows_into_index, start, ~maybe, internal, rows)
    return lower, upper, found, merged


def reach_probability(mdp: MDP, target: np.ndarray, maximise: bool, method: str = "auto",
                      precision: float = PRECISION) -> Reachability:
    """P_max (``maximise``) or P_min of eventually reaching ``target``, in every state.

    Parameters
    ----------
    mdp : MDP
    target : ndarray of bool, shape (n_states,)
        No search or iteration reads a target state's rows (its value is 1): they need not
        be made absorbing.
    maximise : bool
    method : {"auto", "exact", "optimistic", "interval"}
        ``auto``: exact up to :data:`EXACT_LIMIT` undecided states, optimistic value
        iteration beyond, and exact after all if that has proved no bound in
        :data:`AUTO_SWEEPS` sweeps and the LU is affordable (interval iteration if not).
        ``optimistic`` and ``interval`` iterate, whatever the size; where optimistic value
        iteration proves no bound in :data:`MAX_SWEEPS` sweeps, interval iteration
        answers.
    precision : float
        The bound sought: ``upper - lower <= 2 * precision`` everywhere (then the midpoint
        is within ``precision`` of the optimum).

    Raises
    ------
    SolverError
        If policy improvement does not settle within :data:`IMPROVEMENTS` rounds.
    """
    _known(method)
    if maximise:
        zero = prob0a(mdp, target)
        one, rows = almost_sure(mdp, target, ~zero)
        one = one | target
    else:
        zero, rows = avoiding(mdp, target)
        one = prob1a(mdp, target, zero) | target
    maybe = ~(zero | one)
    if not maybe.any():
        values = np.where(one, 1.0, 0.0)
        return Reachability(values=values, lower=values, upper=values, rows=rows,
                            method="graph pre-computation", algorithm="graph")
    if exact_here(method, int(maybe.sum())):       # a candidate strategy, then exactly
        _interval(mdp, zero, one, maybe, maximise, max(precision, 1e-6), rows, AUTO_SWEEPS)
        return _improve(mdp, zero, one, maybe, maximise, rows)
    auto = method == "auto"
    # asked at most once: the bandwidth bound orders the whole graph
    affordable = cache(lambda: lu_affordable(mdp, np.flatnonzero(maybe)))
    if method in ("auto", "optimistic"):
        found = _optimistic(mdp, zero, one, maybe, maximise, precision, rows,
                            AUTO_SWEEPS if auto else MAX_SWEEPS,
                            (lambda: not affordable()) if auto else None, exact_blocks=auto)
        if found is not None:
            lower, upper, proven, merged = found
            half = float(np.max(upper - lower, initial=0.0)) / 2
            return Reachability(
                values=0.5 * (lower + upper), lower=lower, upper=upper, rows=rows,
                method=("graph pre-computation + " + proven.method
                        + (" on the end components collapsed" if merged else "")),
                algorithm="optimistic", iterations=proven.iterations,
                stopping_rule=proven.stopping_rule, residual=half, bound=half)
        if auto and affordable():                                   # stopped for the LU
            return _improve(mdp, zero, one, maybe, maximise, rows,
                            f" (optimistic value iteration had not settled in "
                            f"{AUTO_SWEEPS} sweeps)", ("optimistic",))
    # interval iteration: asked for, or where optimistic value iteration proved nothing
    lower, upper, sweeps = _interval(mdp, zero, one, maybe, maximise, precision, rows,
                                     MAX_SWEEPS)
    width = float(np.max(upper - lower, initial=0.0))
    settled = width <= 2 * precision
    stopped = "" if settled else f", stopped at {sweeps} sweeps"
    return Reachability(
        values=0.5 * (lower + upper), lower=lower, upper=upper, rows=rows,
        method=(f"graph pre-computation + interval iteration ({sweeps} sweeps"
                + (", end components collapsed" if maximise else "") + stopped + ")"),
        algorithm="interval", iterations=sweeps, converged=settled,
        stopping_rule="every gap within 2 precision", residual=width / 2, bound=width / 2,
        tried=("optimistic",) if method == "auto" else ())


def _improve(mdp: MDP, zero, one, maybe, maximise: bool, rows,
             note: str = "", tried: tuple[str, ...] = ()) -> Reachability:
    """Howard's policy iteration from ``rows``, with exact evaluations; only the undecided
    states change their rows, and only they are evaluated and improved."""
    from . import reachloops
    states = np.flatnonzero(maybe)
    csr = mdp.csr_arrays
    no_reward, every_row = np.zeros(mdp.n_rows), np.ones(mdp.n_rows, dtype=bool)
    for improvements in range(1, IMPROVEMENTS + 1):
        v = np.where(one, 1.0, 0.0)
        v[states] = _evaluate(mdp, rows[states], states, one)
        best, greedy = reachloops.bellman(csr, no_reward, 1.0, every_row, maximise, v, states)
        better = (best > v[states] + CERTIFY) if maximise else (best < v[states] - CERTIFY)
        if not better.any():
            return Reachability(
                values=v, lower=v, upper=v, rows=rows,
                method=("graph pre-computation + value iteration; its strategy evaluated "
                        "exactly and improved to a certified fixpoint" + note),
                algorithm="exact", iterations=improvements,
                stopping_rule="no state can improve",
                residual=float(np.max(np.abs(best - v[states]), initial=0.0)), tried=tried)
        rows[states[better]] = greedy[better]
    raise SolverError(f"reachability: policy improvement did not settle in {IMPROVEMENTS} "
                      "rounds")


def _evaluate(mdp: MDP, chosen: np.ndarray, states: np.ndarray, one: np.ndarray) -> np.ndarray:
    """P(F one) from each of ``states`` when each takes its ``chosen`` row and every other
    state keeps its value (1 in ``one``, else 0): 0 where the chosen rows cannot reach
    ``one``, and ``(I - P_mm) x = P_m,one 1`` on the rest m, by a sparse LU solve."""
    from .graph import closure
    m = states.size
    system = chosen_system(mdp, chosen, states, np.where(one, 1.0, 0.0), 1.0)
    # the states whose chosen rows lead to ``one``: backwards along the inner entries
    reach = closure(m, system.inner_target, system.inner_source, system.known > 0)
    x = np.zeros(m)
    keep = np.flatnonzero(reach)
    if keep.size:
        x[keep], _ = lu_solve(system.matrix[keep][:, keep], system.known[keep])
    return x


class ChosenSystem(NamedTuple):
    """The linear system of one row per state of a block b, the other states o held at
    their values: ``matrix`` = I - gamma P_bb (CSC, positions in the block's order),
    ``known`` = P_bo v_o, and the positive entries inside the block (source, target)."""
    matrix: Any
    known: np.ndarray
    inner_source: np.ndarray
    inner_target: np.ndarray


def chosen_system(mdp: MDP, rows: np.ndarray, block: np.ndarray, values: np.ndarray,
                  gamma: float) -> ChosenSystem:
    """The :class:`ChosenSystem` of ``block[i]`` taking row ``rows[i]``, every state outside
    ``block`` held at ``values`` (those inside are not read)."""
    from scipy.sparse import csc_array
    m = block.size
    local = np.full(mdp.n_states, -1)
    local[block] = np.arange(m)
    sub = mdp.select_rows(rows)
    position = np.arange(m)
    row = np.repeat(position, np.diff(sub.indptr))
    col = local[sub.indices]
    inner = col >= 0
    outside = np.where(inner, 0.0, values[sub.indices])
    known = np.bincount(row, weights=sub.data * outside, minlength=m)
    # duplicates (a self-loop and the 1 of I) are summed
    matrix = csc_array((np.concatenate([np.ones(m), -gamma * sub.data[inner]]),
                        (np.concatenate([position, row[inner]]),
                         np.concatenate([position, col[inner]]))), shape=(m, m))
    positive = inner & (sub.data > 0)
    return ChosenSystem(matrix, known, row[positive], col[positive])


def lu_solve(matrix, rhs: np.ndarray, natural: bool = False) -> tuple[np.ndarray, int]:
    """``matrix^-1 rhs`` by SuperLU, and the entries its factors hold; all NaN where the
    matrix is singular. ``natural`` eliminates in the given order without pivoting (stable
    for an M-matrix, such as I - gamma P; no supernodes: with the little fill of a block in
    a banded order, 40 % faster), else in COLAMD's fill-reducing order."""
    from scipy.sparse.linalg import splu
    try:
        if natural:
            lu = splu(matrix, permc_spec="NATURAL", diag_pivot_thresh=0.0, relax=1,
                      panel_size=1)
        else:
            lu = splu(matrix)
        return np.atleast_1d(lu.solve(rhs)), int(lu.L.nnz + lu.U.nnz)
    except RuntimeError:                      # singular
        return np.full(matrix.shape[0], np.nan), 0


def krylov_solve(matrix, rhs: np.ndarray) -> np.ndarray:
    """``matrix^-1 rhs`` by restarted GMRES, preconditioned by an incomplete LU of
    ``matrix`` (SuperLU's ILUTP: :data:`ILU_DROP`, :data:`ILU_FILL`), to a residual of
    :data:`KRYLOV_RESIDUAL` relative to ``|rhs|`` within :data:`KRYLOV_ITERATIONS`; all
    NaN where the incomplete LU meets a pivot of 0 or the residual left exceeds
    :data:`KRYLOV_ACCEPT` relative to ``|rhs|``.

    The incomplete LU eliminates in the given order without pivoting: ``matrix`` is ``I -
    gamma P`` (P sub-stochastic), an M-matrix, whose incomplete factors exist with positive
    pivots whatever entries are dropped (Meijerink & van der Vorst, 1977); with pivots, in
    COLAMD's order SuperLU found the factors of a block of collapsed clusters (most rows
    leak nothing) singular, and in MMD's order on A + A^T GMRES did not converge with them."""
    from scipy.sparse.linalg import LinearOperator, gmres, spilu
    m = matrix.shape[0]
    failed = np.full(m, np.nan)
    try:
        ilu = spilu(matrix.tocsc(), drop_tol=ILU_DROP, fill_factor=ILU_FILL,
                    permc_spec="NATURAL", diag_pivot_thresh=0.0)
    except RuntimeError:                      # a pivot of 0
        return failed
    x, _ = gmres(matrix, rhs, M=LinearOperator((m, m), matvec=ilu.solve),
                 rtol=KRYLOV_RESIDUAL, atol=0.0, restart=min(m, KRYLOV_RESTART),
                 maxiter=-(-KRYLOV_ITERATIONS // KRYLOV_RESTART))
    left = float(np.linalg.norm(matrix @ x - rhs))
    return x if left <= KRYLOV_ACCEPT * float(np.linalg.norm(rhs)) else failed


def lu_affordable(mdp: MDP, states: np.ndarray) -> bool:
    """Whether a sparse LU on the transitions among ``states`` stays within
    :data:`LU_BUDGET` entries, by the bound on its fill-in: the number of states times the
    bandwidth under the reverse Cuthill-McKee order (a chain or a grid passes; a graph
    without structure, whose bandwidth is a fair share of n, does not)."""
    return states.size * (banded(mdp, states)[1] + 1) <= LU_BUDGET


def lu_fits(matrix) -> bool:
    """Whether an LU of ``matrix`` (sparse, square) in its order without pivots stays within
    :data:`BLOCK_FILL_BUDGET` entries and :data:`BLOCK_WORK_BUDGET` multiply-adds, counted
    on its pattern: a block's envelope bounds the fill but not the work, which for a graph
    without structure grows as the cube of its size."""
    from .graphloops import lu_cost
    csc = matrix.tocsc()
    fill, work = lu_cost(csc.indptr.astype(np.int64), csc.indices.astype(np.int64),
                         BLOCK_FILL_BUDGET, BLOCK_WORK_BUDGET)
    return bool(fill <= BLOCK_FILL_BUDGET and work <= BLOCK_WORK_BUDGET)


def block_order(mdp: MDP, block: np.ndarray) -> np.ndarray | None:
    """A strongly connected ``block`` in an order whose LU stays within
    :data:`BLOCK_FILL_BUDGET` entries, or None. Elimination without pivots keeps the fill
    within the envelope of the symmetrised pattern, ``sum_i (i - first_i)`` (first_i the
    first position joined to position i), which is the test: in the order given (a model
    explored breadth-first is numbered so; on randomised consensus its LU is faster than
    in the reverse Cuthill-McKee order), else in that order (:func:`banded`). Ordering
    costs more than the iteration saves on a graph without structure, so a block whose
    bandwidth must exceed the budget over its size in every order (it is at least ``(m -
    1) / diameter``, and the diameter at most twice one state's eccentricity) is refused
    after one breadth-first search: its envelope, in the graphs met (random ones, diameter
    ~ log m), is of the order of m^2 too."""
    from .graphloops import eccentricity, envelope
    m = block.size
    csr = mdp.csr_arrays
    if envelope(csr, block) + m <= BLOCK_FILL_BUDGET:
        return block
    if m * (m - 1) > 2 * max(int(eccentricity(csr, block)), 1) * BLOCK_FILL_BUDGET:
        return None
    ordered, _, bound = banded(mdp, block)
    return ordered if bound + m <= BLOCK_FILL_BUDGET else None


def banded(mdp: MDP, states: np.ndarray) -> tuple[np.ndarray, int, int]:
    """``states`` in the reverse Cuthill-McKee order of the transitions among them (along
    every row), and in that order the bandwidth and the envelope of the symmetrised
    pattern (an LU without pivots fills in within both)."""
    from scipy.sparse import csr_array
    from scipy.sparse.csgraph import reverse_cuthill_mckee
    m = states.size
    local = np.full(mdp.n_states, -1)
    local[states] = np.arange(m)
    rows = mdp.rows_of(states)
    sub = mdp.select_rows(rows)
    src = np.repeat(local[mdp.row_state[rows]], np.diff(sub.indptr))
    dst = local[sub.indices]
    keep = dst >= 0
    pattern = csr_array((np.ones(int(keep.sum())), (src[keep], dst[keep])), shape=(m, m))
    pattern = (pattern + pattern.T).tocsr()
    rcm = reverse_cuthill_mckee(pattern, symmetric_mode=True)
    order = np.empty(m, dtype=np.int64)
    order[rcm] = np.arange(m)
    coo = pattern.tocoo()
    band = int(np.max(np.abs(order[coo.row] - order[coo.col]), initial=0))
    first = np.arange(m)
    np.minimum.at(first, order[coo.row], order[coo.col])
    return states[rcm], band, int(np.sum(np.arange(m) - first))


def _known(method: str) -> None:
    if method not in METHODS:
        raise ValueError(f"method must be one of {METHODS}, not {method!r}")


def exact_here(method: str, undecided: int) -> bool:
    """Whether ``method`` solves exactly (sparse LU) on ``undecided`` states: ``auto``
    does up to :data:`EXACT_LIMIT`."""
    _known(method)
    return method == "exact" or (method == "auto" and undecided <= EXACT_LIMIT)


def verified_values(mdp: MDP, reward: np.ndarray, gamma: float, states: np.ndarray,
                    allowed: np.ndarray, maximise: bool, precision: float = PRECISION,
                    max_sweeps: int = MAX_SWEEPS, go_on: Callable[[], bool] | None = None,
                    exact_blocks: bool = False,
                    condensed: tuple[np.ndarray, np.ndarray] | None = None
                    ) -> Reachability | None:
    """The optimum of ``reward[r] + gamma * E[v(next)]`` over the ``allowed`` rows on
    ``states`` (0 elsewhere), by optimistic value iteration, proven from both sides
    (:func:`rtplan.mdp.reachloops.verified_iteration`): for a discount below 1, or a total
    reward on states where every allowed strategy reaches the rest (or costs infinitely much
    where it does not). ``bound`` is ``precision * max(1, |v|)`` at most, v the largest
    value. Unproven after ``max_sweeps``, it goes on (from where it is) to
    :data:`MAX_SWEEPS` if ``go_on()`` says so, and returns None if it says not. The sweeps
    read a copy of the allowed rows of ``states`` in the order they visit them
    (:func:`rtplan.mdp.reachloops.swept_rows`): the same sums, read front to back.

    With ``exact_blocks``, a strongly connected block on which the iteration has done more
    than :data:`STALL_SWEEPS` sweeps and predicts 8 times as many is solved instead
    (:func:`solve_block`: by sparse LU where it fits; else it is iterated on, and if it
    stalls again :data:`KRYLOV_STALL_SWEEPS` sweeps later, by preconditioned GMRES), and
    its bounds are guessed around that solution and proven by the same sweeps: a block that
    leaks slowly (randomised consensus: ~17,000 sweeps to prove 1e-9; a block of 24,725
    states of collapsed clusters, 22,000) then costs a few sparse solves.

    ``condensed`` (:func:`rtplan.mdp.graph.condensation`'s, of a Markov chain whose
    ``states`` are a union of its components) saves finding the components again.

    Raises
    ------
    SolverError
        If no bound could be proven in the sweeps it had.
    """
    from . import reachloops
    csr = mdp.csr_arrays
    values = np.zeros(mdp.n_states)
    inside = np.zeros(mdp.n_states, dtype=bool)
    inside[np.asarray(states, dtype=np.int64)] = True
    # the states again, strongly connected along the allowed rows, downstream first
    if condensed is None:
        states, scc = downstream_first(mdp, inside, allowed)
    else:
        order, scc = condensed
        states = order[inside[order]]
    blocks = _runs(scc[states])
    lower, upper = values.copy(), values.copy()
    # the rows as the iteration sweeps them, state i being states[i] (the others held at 0)
    *swept, swept_reward, unit = reachloops.swept_rows(csr, reward, gamma, allowed, states)
    swept_csr = CSR(*swept)
    block, work, scale, centred, patient, solved = 0, 0, 1.0, False, -1, 0
    # the block last solved exactly and its values; the blocks taken as solved
    # (their residual, relative), where no sweep can prove bounds around the solve
    settled: tuple[int, np.ndarray, np.ndarray] | None = None
    unproven, residual, by_krylov = 0, 0.0, 0
    # the block whose LU was refused, iterated on (``patient`` after ``late`` sweeps)
    krylov_at, late = -1, 0
    budget = max_sweeps
    while True:
        at, low, high = values[states], lower[states], upper[states]
        block, work, scale, status = reachloops.verified_iteration(
            swept_csr, swept_reward, unit, gamma, maximise, blocks, at, low, high, precision,
            budget, block, work, scale, centred,
            STALL_SWEEPS if exact_blocks else 0, patient, late)
        values[states], lower[states], upper[states] = at, low, high
        if status == reachloops.STALLED:
            members = states[blocks[block]:blocks[block + 1]]
            if settled is not None and settled[0] == block:
                fixpoint = _settled(mdp, reward, gamma, allowed, maximise, settled, values)
                if fixpoint is not None:
                    lower[members], upper[members] = values[members], values[members]
                    unproven, residual = unproven + 1, max(residual, fixpoint)
                    block, centred, patient, settled = block + 1, False, -1, None
                    continue
                centred, patient, late = False, block, 0     # iterate it, however long
                continue
            if block == krylov_at:      # its LU refused, and it stalled again
                how = solve_block(mdp, reward, gamma, allowed, maximise, members, values,
                                  krylov=True)
                krylov_at, late = -1, 0
            else:
                ordered = block_order(mdp, members)
                how = None if ordered is None else \
                    solve_block(mdp, reward, gamma, allowed, maximise, ordered, values)
                if how is None:         # GMRES if it stalls again
                    krylov_at, late = block, KRYLOV_STALL_SWEEPS
            centred = how is not None
            solved += centred
            by_krylov += how == "krylov"
            # a block solved may stall once more (its guesses fail, the iterate stands
            # still); one whose solves failed is iterated to the end
            settled = (block, members, values[members].copy()) if centred else None
            patient = -1 if centred else block
            continue
        centred = False
        if status == reachloops.PROVEN:
            break
        if go_on is None or budget == MAX_SWEEPS or not go_on():
            break
        budget = MAX_SWEEPS
    sweeps = -(-work // max(states.size, 1))
    if status != reachloops.PROVEN:
        if go_on is not None and budget < MAX_SWEEPS:
            return None
        raise SolverError(f"value iteration proved no bound within {sweeps} sweeps; "
                          "try the exact method")
    rows = mdp.row_start[:-1].copy()
    if not mdp.is_chain:        # a chain's one row per state is its strategy
        rows[states] = reachloops.bellman(csr, reward, gamma, allowed, maximise, values,
                                          states)[1]
    half = float(np.max((upper - lower)[states], initial=0.0)) / 2
    exact = (f"; {solved - by_krylov} of its strongly connected blocks centred on an exact "
             "solve" if solved > by_krylov else "")
    if by_krylov:
        exact += (f"; {by_krylov} of its strongly connected blocks centred on a solve by "
                  f"GMRES with an incomplete LU (its residual at most {KRYLOV_ACCEPT:g} of the "
                  "right-hand side)")
    if unproven:
        exact += (f"; {unproven} of them taken as solved, exact up to rounding (relative "
                  f"residual {residual:.1e}): a sweep's rounding exceeds what they leak, so "
                  "no sweep proves bounds around them")
    return Reachability(values=values, lower=lower, upper=upper, rows=rows,
                        method=(f"optimistic value iteration, proven from both sides "
                                f"({sweeps} sweeps{exact})"), algorithm="optimistic",
                        iterations=sweeps,
                        stopping_rule="guessed bounds proven by a sweep (T u <= u, T l >= l)",
                        residual=max(half, residual * scale), bound=half)


def verified_auto(mdp: MDP, reward: np.ndarray, gamma: float, states: np.ndarray,
                  allowed: np.ndarray, maximise: bool, method: str = "auto",
                  precision: float = PRECISION,
                  condensed: tuple[np.ndarray, np.ndarray] | None = None
                  ) -> Reachability | None:
    """:func:`verified_values` as ``method`` asks for it: ``auto`` gives the iteration
    :data:`AUTO_SWEEPS` sweeps (or, for a discount, twice what a contraction by gamma needs
    to reach the precision) and the stalled blocks' exact solves, then returns None where
    an exact solve of every state is affordable instead (:func:`lu_affordable`);
    ``optimistic`` and ``interval`` iterate to :data:`MAX_SWEEPS`; ``condensed`` as
    :func:`verified_values` takes it."""
    states = np.asarray(states, dtype=np.int64)
    auto = method == "auto"
    budget = AUTO_SWEEPS
    if gamma < 1.0:
        budget = max(budget, int(2 * np.log(precision * (1 - gamma)) / np.log(gamma)))
    return verified_values(mdp, reward, gamma, states, allowed, maximise, precision,
                           budget if auto else MAX_SWEEPS,
                           (lambda: not lu_affordable(mdp, states)) if auto else None,
                           exact_blocks=auto, condensed=condensed)


def _settled(mdp: MDP, reward: np.ndarray, gamma: float, allowed: np.ndarray,
             maximise: bool, settled: tuple[int, np.ndarray, np.ndarray],
             values: np.ndarray) -> float | None:
    """A block's exact solve, ``settled = (block, its states, their values)``, put back into
    ``values`` where it is a fixpoint of the Bellman operator (the others held at theirs)
    to :data:`CERTIFY`: its largest residual relative to ``max(1, |v|)``; None (``values``
    untouched) where it is not."""
    from . import reachloops
    _, members, solution = settled
    kept = values[members].copy()
    values[members] = solution
    best, _ = reachloops.bellman(mdp.csr_arrays, reward, gamma, allowed, maximise, values,
                                 members)
    gap = float(np.max(np.abs(best - solution) / np.maximum(1.0, np.abs(solution)),
                       initial=0.0))
    if gap <= CERTIFY:
        return gap
    values[members] = kept
    return None


def solve_block(mdp: MDP, reward: np.ndarray, gamma: float, allowed: np.ndarray,
                maximise: bool, block: np.ndarray, values: np.ndarray,
                krylov: bool = False) -> str | None:
    """The optimum on the strongly connected ``block`` (in the order of :func:`block_order`,
    which the LU keeps) with every other state held at its ``values``, by
    Howard's policy iteration with sparse LU solves of ``(I - gamma P_bb) x = r + gamma
    P_bo v_o``, written into ``values``. It starts from the rows greedy on the values
    outside the block (its own at 0: an iterate from below would lure P_min towards the
    states it has not yet raised; on randomised consensus that costs 65 rounds instead of
    7), and stops after :data:`BLOCK_IMPROVEMENTS` rounds: the result is a centre for
    proven bounds, not an answer. Returns how each system was solved, ``"lu"`` or
    ``"krylov"``; None, ``values`` untouched, where a strategy's matrix is singular (it may
    stay in the block forever: a total reward that diverges under it) or its iterative
    solve fails.

    The LU eliminates in the block's order, whose fill the envelope bounds; where that fill
    exceeds :data:`DENSE_FILL` times the matrix's (a graph without structure), COLAMD's order
    is tried once, and kept only if it fills in less, so no round holds more than the first
    one's factors and one attempt in COLAMD's order.

    None too where the first strategy's LU would not fit the budgets (:func:`lu_fits`).
    With ``krylov``, each system is solved by :func:`krylov_solve` instead, from a strategy
    that leaves the block surely (the attractor of the states outside it): its system is
    regular, and Howard's rule keeps it so wherever a strategy that stays costs infinitely
    much, where the greedy start (its matrix singular where it stays) would end the solve
    at once."""
    from . import reachloops
    csr = mdp.csr_arrays
    own = values[block].copy()
    values[block] = 0.0
    system: ChosenSystem | None = None
    if krylov:
        outside = np.ones(mdp.n_states, dtype=bool)
        outside[block] = False
        rows = attractor(mdp, outside, allowed)[block]
    else:
        rows = reachloops.bellman(csr, reward, gamma, allowed, maximise, values, block)[1]
        system = chosen_system(mdp, rows, block, values, gamma)
        # the first strategy's pattern stands for the later ones, which change a few rows
        if not lu_fits(system.matrix):
            values[block] = own
            return None
    sign = 1.0 if maximise else -1.0
    natural, tried_colamd, natural_fill, threshold, stale = True, False, 0, CERTIFY, 0
    kept, kept_residual = own, np.inf
    for _ in range(BLOCK_IMPROVEMENTS):
        if system is None:
            system = chosen_system(mdp, rows, block, values, gamma)
        rhs = reward[rows] + gamma * system.known
        if krylov:
            x, fill = krylov_solve(system.matrix, rhs), 0
        else:
            x, fill = lu_solve(system.matrix, rhs, natural)
        if not np.all(np.isfinite(x)):        # singular: this strategy may never leave
            values[block] = own
            return None
        if natural and not tried_colamd and fill > DENSE_FILL * system.matrix.nnz:
            natural, tried_colamd, natural_fill = False, True, fill
        elif not natural and fill > natural_fill:
            natural = True
        values[block] = x
        best, greedy = reachloops.bellman(csr, reward, gamma, allowed, maximise, values, block)
        gain = sign * (best - x) / np.maximum(1.0, np.abs(x))
        residual = float(np.max(gain, initial=0.0))
        if residual < kept_residual:
            kept, kept_residual, stale = x, residual, 0
        elif threshold == POLISH_GAIN:
            stale += 1
            if stale == POLISH_PATIENCE:       # rounding makes rows flip: no better to come
                break
        better = gain > threshold
        if not better.any() and threshold == CERTIFY:
            # settled to CERTIFY: rounds more take the gains above rounding, which a slowly
            # leaking block's proof needs, until the residual stops falling
            threshold = POLISH_GAIN
            better = gain > threshold
        if not better.any():
            break
        rows[better], system = greedy[better], None
    values[block] = kept
    return "krylov" if krylov else "lu"
