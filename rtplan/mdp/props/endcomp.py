"""The checker's methods that rest on end components (:func:`rtplan.mdp.graph.end_components`):
a reward until a target minimised where cycles of reward 0 exist, the total reward ``R [C]``,
and long-run averages ``S``/``LRA`` (Baier & Katoen, Sec. 10.6 and 10.5; de Alfaro 1997).

* :func:`ssp_iteration` is the common last step: Howard's policy iteration with exact sparse
  solves on a model in which the strategies considered reach a target almost surely (a
  *stochastic shortest path* problem). Its fixpoint is unique there, so the strategy it stops
  at attains the optimum; ``residual`` is ``||T v - v||_inf`` over the states solved.
* ``Rmin [F φ]`` (rewards >= 0): where some strategy reaches φ almost surely, the minimum is
  over those strategies. An end component of reward 0 outside φ would let a strategy stay
  forever at no cost, so the iteration could stall in it: each such component (maximal, of
  the rows of reward 0 that keep φ sure) is collapsed into one state that keeps the rows
  leaving it (:func:`rtplan.mdp.reach.collapsed`), the minimum solved there, and every member
  given its component's value; inside a component the strategy walks to the member whose
  row leaves (an attractor along the component's own rows, of reward 0).
* ``R [C]`` (rewards of one sign; a Markov chain's on the chain itself, its bottom
  components in place of the end components): ``Rmax`` is infinite where some strategy reaches, with
  positive probability, an end component with a row of reward > 0 inside it; elsewhere every
  end component has reward 0, is collapsed with a choice to stay, and the maximum reward
  until staying is solved. ``Rmin`` is ``Rmin [F Z]``, Z the states of the end components of
  reward 0 (where a strategy can stay for nothing): infinite where Z may be missed, since a
  strategy that stays out of Z with positive probability ends in a component of positive
  reward.
* ``LRA`` (``S=? [φ]`` with reward 1 in φ, ``R [S]``): in each maximal end component the
  optimal gain g (the same in all its states, which communicate): on a Markov chain the
  stationary distribution of its bottom component (a sparse solve; periodic chains too, as
  the Cesaro limit), otherwise the linear program ``min g s.t. g + h(s) >= r(a) + P_a h``
  (``max`` for the minimum), proven by the span bound ``min_s (T h - h)(s) <= g <=
  max_s (T h - h)(s)`` of its h. Then every component is collapsed with a choice to stay
  that earns g, and the best expected g reached is solved (on a Markov chain, whose end
  components are its bottom components, the expected g reached on the chain itself, where a
  state that reaches bottom components of one gain only has that gain).
* Where no row leaves any end component (absorbing traps and goals), the quotient would be
  the model itself with each member's rows replaced by the one to stay, so it is not built
  (:func:`_closed_reached`): each member keeps its value, the rest is solved on the model.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from ..core import MDP, concatenated_ranges
from ..graph import (
    attractor,
    bottom_components,
    condensation,
    end_components,
    prob0a,
    reached_range,
    stays,
)
from ..reach import PRECISION, collapsed

EXACT_SOLVES = "policy iteration (exact solves)"


@dataclass(frozen=True, eq=False)
class Solved:
    """Values in every state, the strategy (a row per state) that attains them, and how:
    iterations, whether the iteration stopped by its rule, its residual and the proven
    half-width of each value (0: exact up to rounding)."""

    values: np.ndarray
    rows: np.ndarray
    iterations: int
    converged: bool
    residual: float
    half: float = 0.0
    collapsed: int = 0          # end components collapsed
    method: str = EXACT_SOLVES
    algorithm: str = "exact"
    stopping_rule: str = "no state can improve"


def ssp_iteration(mdp: MDP, reward: np.ndarray, rest: np.ndarray, allowed: np.ndarray,
                  rows: np.ndarray, maximise: bool, values: np.ndarray | None = None,
                  max_improvements: int = 10_000) -> Solved:
    """Policy iteration with exact solves over the states ``rest`` (indices) and the
    ``allowed`` rows (bool per row), from the strategy ``rows``, which must reach the states
    outside ``rest`` almost surely (they keep ``values``, 0 by default)."""
    from scipy.sparse import identity
    from scipy.sparse.linalg import spsolve
    values = np.zeros(mdp.n_states) if values is None else values.astype(float).copy()
    solved = np.zeros(mdp.n_states, dtype=bool)
    solved[rest] = True
    residual, better = 0.0, np.zeros(mdp.n_states, dtype=bool)
    improvements = 0
    for improvements in range(1, max_improvements + 1):  # noqa: B007 (the count is reported)
        if rest.size:
            p = mdp.csr(rows)
            outside = np.where(solved, 0.0, values)
            fixed = reward[rows][rest] + p[rest] @ outside
            values[rest] = np.atleast_1d(spsolve(
                identity(rest.size, format="csc") - p[rest][:, rest].tocsc(), fixed))
        q = np.where(allowed, reward + mdp.expect(values), -np.inf if maximise else np.inf)
        best, greedy = mdp.group_max(q, minimise=not maximise)
        tol = 1e-12 * max(1.0, float(np.max(np.abs(values[rest]), initial=0.0)))
        better = ((best > values + tol) if maximise else (best < values - tol)) & solved
        if not better.any():
            residual = float(np.max(np.abs(best - values)[rest], initial=0.0))
            break
        rows = np.where(better, greedy, rows)
    return Solved(values=values, rows=rows, iterations=improvements,
                  converged=not better.any(), residual=residual)


def zero_components(mdp: MDP, reward: np.ndarray, inside: np.ndarray,
                    allowed: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The maximal end components on ``inside`` of the ``allowed`` rows of reward 0:
    ``(component, internal)`` as :func:`rtplan.mdp.graph.end_components`."""
    return end_components(mdp, inside, allowed & (reward == 0))


def solve_proper(mdp: MDP, reward: np.ndarray, rest: np.ndarray, allowed: np.ndarray,
                 rows: np.ndarray, maximise: bool, method: str = "auto",
                 precision: float = PRECISION,
                 condensed: tuple[np.ndarray, np.ndarray] | None = None) -> Solved:
    """:func:`ssp_iteration` where every allowed strategy reaches the states outside
    ``rest``, or value iteration proven from both sides to ``precision``
    (:func:`rtplan.mdp.reach.verified_auto`), as ``method`` asks: ``auto`` solves exactly
    up to :data:`rtplan.mdp.reach.EXACT_LIMIT` states (a sparse LU of a graph without
    structure fills in), else iterates, and solves exactly where that proves nothing and the
    LU is affordable; ``condensed`` as :func:`rtplan.mdp.reach.verified_values` takes it."""
    from ..reach import exact_here, verified_auto
    if not exact_here(method, rest.size):
        found = verified_auto(mdp, reward, 1.0, rest, allowed, maximise, method, precision,
                              condensed)
        if found is not None:
            return Solved(values=found.values, rows=found.rows, iterations=found.iterations,
                          converged=found.converged, residual=found.residual,
                          half=found.bound, method=found.method, algorithm=found.algorithm,
                          stopping_rule=found.stopping_rule)
    return ssp_iteration(mdp, reward, rest, allowed, rows, maximise)


def min_reach_reward(mdp: MDP, reward: np.ndarray, target: np.ndarray, sure: np.ndarray,
                     allowed: np.ndarray,
                     zero: tuple[np.ndarray, np.ndarray] | None = None, method: str = "auto",
                     precision: float = PRECISION) -> Solved:
    """``Rmin [F φ]`` (rewards >= 0) on the states ``sure`` (where some strategy reaches φ
    almost surely) over the ``allowed`` rows (those that keep φ sure), end components of
    reward 0 (``zero``, :func:`zero_components`, found here if not given) collapsed (see the
    module docstring); ``method`` and ``precision`` as :func:`solve_proper`'s: with no end
    component of reward 0 left, a strategy that misses φ costs infinitely much, so the
    iteration from below has the minimum as its one fixpoint."""
    inside = sure & ~target
    component, internal = zero if zero is not None else \
        zero_components(mdp, reward, inside, allowed)
    if component.max(initial=-1) < 0:          # none: the iteration as it is
        rows = attractor(mdp, target, allowed)
        return solve_proper(mdp, reward, np.flatnonzero(inside), allowed, rows, False, method,
                            precision)
    quotient, old_row, rep = collapsed(mdp, component, internal)
    kept = old_row >= 0
    q_reward = np.where(kept, reward[np.maximum(old_row, 0)], 0.0)
    q_allowed = kept & allowed[np.maximum(old_row, 0)]
    rest = np.flatnonzero(inside & (rep == np.arange(mdp.n_states)))
    found = solve_proper(quotient, q_reward, rest, q_allowed,
                         attractor(quotient, target, q_allowed), False, method, precision)
    values = found.values[rep]
    rows = old_row[found.rows]
    rows = np.where(rows >= 0, rows, mdp.row_start[:-1])
    members = component >= 0
    rows = _walk_out(mdp, rows, members, rows[rep[members]], internal)
    return dataclasses.replace(found, values=values, rows=rows,
                               collapsed=int(component.max()) + 1)


def total_reward(mdp: MDP, reward: np.ndarray, maximise: bool, method: str = "auto",
                 precision: float = PRECISION) -> Solved:
    """``R [C]`` for rewards >= 0: infinite where it diverges (see the module docstring);
    ``method`` and ``precision`` as :func:`solve_proper`'s. On a Markov chain (whose one
    strategy is both the maximum and the minimum): :func:`_chain_total`."""
    if mdp.is_chain:
        return _chain_total(mdp, reward, method, precision)
    everywhere = np.ones(mdp.n_states, dtype=bool)
    if maximise:
        component, internal = end_components(mdp, everywhere)
        positive = np.zeros(int(component.max(initial=-1)) + 1, dtype=bool)
        np.logical_or.at(positive, component[mdp.row_state[internal & (reward > 0)]], True)
        gaining = (component >= 0) & positive[np.maximum(component, 0)]
        infinite = ~prob0a(mdp, gaining)
        zero_mec = np.where(gaining, -1, component)
        found = _stay_or_leave(mdp, reward, zero_mec, internal & (zero_mec >= 0)[mdp.row_state],
                               np.zeros(int(component.max(initial=-1)) + 1), True, ~infinite,
                               method=method, precision=precision)
        rows = _to_gain(mdp, reward, found.rows, component, internal, gaining, infinite)
        return dataclasses.replace(found, values=np.where(infinite, np.inf, found.values),
                                   rows=rows)
    from ..graph import prob1e
    zero, free = end_components(mdp, everywhere, reward == 0)
    target = zero >= 0
    sure = prob1e(mdp, target) | target         # it reads no row of the target
    allowed = sure[mdp.row_state] & stays(mdp, sure) & ~target[mdp.row_state]
    found = min_reach_reward(mdp, np.where(target[mdp.row_state], 0.0, reward), target, sure,
                             allowed, method=method, precision=precision)
    # in Z, stay in the end component of reward 0 by its own rows (each of reward 0)
    rows = np.where(target, first_row(mdp, free), found.rows)
    return dataclasses.replace(found, values=np.where(sure, np.where(target, 0.0, found.values),
                                                      np.inf), rows=rows)


def _to_gain(mdp: MDP, reward: np.ndarray, rows: np.ndarray, component: np.ndarray,
             internal: np.ndarray, gaining: np.ndarray, infinite: np.ndarray) -> np.ndarray:
    """``rows`` with a strategy that earns an infinite total where ``Rmax [C]`` is infinite:
    towards the ``gaining`` end components (a path of positive probability, an attractor),
    and inside each, to one of its rows of positive reward, taken whenever it is reached
    (the members walk to its state along the component's own rows, so it recurs for
    ever)."""
    if not infinite.any():
        return rows
    towards = attractor(mdp, gaining, np.ones(mdp.n_rows, dtype=bool))
    rows = np.where(infinite & ~gaining, towards, rows)
    earning = np.flatnonzero(internal & (reward > 0) & gaining[mdp.row_state])
    first = np.full(int(component.max()) + 1, mdp.n_rows)
    np.minimum.at(first, component[mdp.row_state[earning]], earning)
    return _walk_out(mdp, rows, gaining, first[component[gaining]],
                     internal & gaining[mdp.row_state])


def _chain_total(mdp: MDP, reward: np.ndarray, method: str, precision: float) -> Solved:
    """``R [C]`` on a Markov chain, rewards >= 0, on the chain itself: infinite where a
    bottom component with a positive reward inside is reachable (a path that ends there
    earns for ever), 0 in the other bottom components, and elsewhere the reward until one
    of those is reached, as every path from there does; ``collapsed`` counts the bottom
    components of reward 0 (none is collapsed: the chain needs no quotient)."""
    condensed = condensation(mdp)
    component, internal = bottom_components(mdp, condensed)
    bottom = component >= 0
    positive = np.zeros(int(component.max(initial=-1)) + 1, dtype=bool)
    np.logical_or.at(positive, component[mdp.row_state[internal & (reward > 0)]], True)
    gaining = bottom & positive[np.maximum(component, 0)]
    infinite = reached_range(mdp, condensed, bottom, gaining.astype(float))[1] > 0 \
        if gaining.any() else np.zeros(mdp.n_states, dtype=bool)
    # whole components: each component's states reach the same
    rest = np.flatnonzero(~infinite & ~bottom)
    rows = mdp.row_start[:-1].copy()
    found = solve_proper(mdp, reward, rest, np.ones(mdp.n_rows, dtype=bool), rows, True,
                         method, precision, condensed)
    values = np.where(infinite, np.inf, np.where(bottom, 0.0, found.values))
    return dataclasses.replace(found, values=values, rows=rows,
                               collapsed=int(np.count_nonzero(~positive)))


def first_row(mdp: MDP, rows: np.ndarray) -> np.ndarray:
    """Per state, its first row among ``rows`` (bool per row), or its first row if it has
    none there."""
    first = np.minimum.reduceat(np.where(rows, np.arange(mdp.n_rows), mdp.n_rows),
                                mdp.row_start[:-1])
    return np.where(first < mdp.n_rows, first, mdp.row_start[:-1])


def long_run(mdp: MDP, reward: np.ndarray, maximise: bool, method: str = "auto",
             precision: float = PRECISION) -> Solved:
    """The optimal long-run average of the per-row ``reward`` (see the module docstring);
    ``method`` and ``precision`` as :func:`solve_proper`'s, for the best expected gain
    reached."""
    condensed = condensation(mdp) if mdp.is_chain else None
    component, internal = bottom_components(mdp, condensed) if condensed is not None else \
        end_components(mdp, np.ones(mdp.n_states, dtype=bool))
    n_mec = int(component.max(initial=-1)) + 1
    gains, half = np.zeros(n_mec), np.zeros(n_mec)
    inner = np.full(mdp.n_states, -1)          # each member's row in its component's optimum
    size = np.bincount(component[component >= 0], minlength=n_mec)
    # a component of one state: its rows inside are self-loops, the best of them its gain
    single = (component >= 0) & (size[np.maximum(component, 0)] == 1)
    if single.any():
        q = np.where(internal & single[mdp.row_state], reward, -np.inf if maximise else np.inf)
        best, rows = mdp.group_max(q, minimise=not maximise)
        gains[component[single]] = best[single]
        inner[single] = rows[single]
    order = np.argsort(component, kind="stable")
    bounds = np.searchsorted(component[order], np.arange(n_mec + 1))
    for c in np.flatnonzero(size > 1):
        here = np.zeros(mdp.n_states, dtype=bool)
        here[order[bounds[c]:bounds[c + 1]]] = True
        gains[c], half[c], rows_c = mec_gain(mdp, reward, here, internal, maximise)
        inner[here] = rows_c
    if condensed is not None:
        found = _gain_reached(mdp, condensed, component, gains, method, precision)
    else:
        found = _stay_or_leave(mdp, np.zeros(mdp.n_rows), component, internal, gains,
                               maximise, np.ones(mdp.n_states, dtype=bool), inner, method,
                               precision)
    return dataclasses.replace(found, half=float(half.max(initial=0.0)) + found.half,
                               collapsed=n_mec)


def _gain_reached(mdp: MDP, condensed: tuple[np.ndarray, np.ndarray], component: np.ndarray,
                  gains: np.ndarray, method: str, precision: float) -> Solved:
    """On a Markov chain (``condensed``, its :func:`rtplan.mdp.graph.condensation`), each
    state's expected gain of the bottom component it ends in (``component``, their
    ``gains``): ``v = P v`` off them, ``v = g`` on them, on the chain itself, where an MDP's
    components must be collapsed first. A state all of whose reachable bottom components
    have one gain has that value exactly (as ``P=0``/``P=1`` are settled by the graph
    before a reachability is solved); the others are a total reward of ``P v_known`` a step
    until a path reaches a state of known value, as every path does; ``method`` and
    ``precision`` as :func:`solve_proper`'s."""
    bottom = component >= 0
    gain = np.where(bottom, gains[np.maximum(component, 0)], 0.0)
    low, high = reached_range(mdp, condensed, bottom, gain)
    known = low == high
    value = np.where(known, low, 0.0)
    reward = np.where(known[mdp.row_state], 0.0, mdp.expect(value))
    rows = mdp.row_start[:-1].copy()
    rest = np.flatnonzero(~known)
    # the unknown states are whole components (each component's states reach the same)
    found = solve_proper(mdp, reward, rest, np.ones(mdp.n_rows, dtype=bool), rows, True,
                         method, precision, condensed)
    settled = int(np.count_nonzero(known & ~bottom))
    how = (f"{found.method}, on the {_states(rest.size)} whose bottom components differ in "
           "gain" + (f" (one gain only for the other {_states(settled, 'transient ')})"
                     if settled else "")
           if rest.size else "every state reaches bottom components of one gain only (none "
           "left to solve)")
    return dataclasses.replace(found, values=np.where(known, value, found.values), rows=rows,
                               method=how)


def _states(n: int, kind: str = "") -> str:
    """``n`` states (or one state) of a ``kind``, for a method's text."""
    return f"{n} {kind}state" + ("s" if n != 1 else "")


def _stay_or_leave(mdp: MDP, reward: np.ndarray, component: np.ndarray, internal: np.ndarray,
                   stay: np.ndarray, maximise: bool, closed: np.ndarray,
                   inner: np.ndarray | None = None, method: str = "auto",
                   precision: float = PRECISION) -> Solved:
    """Each end component (``component``, its ``internal`` rows) collapsed with one more row,
    to stay for good and earn ``stay[c]``; the best expected reward (rows' ``reward`` until
    one stays) over the states ``closed`` (no row leaves them), by :func:`ssp_iteration`:
    with the components collapsed, every strategy stays somewhere almost surely. The
    strategy staying in component c takes ``inner`` (its members' rows; default: an internal
    row), one leaving it walks to the member whose row leaves. ``method`` and ``precision``
    as :func:`solve_proper`'s. Where no row leaves any component (:func:`_closed_reached`)
    nothing is collapsed."""
    if inner is None:
        inner = first_row(mdp, internal)
    members = component >= 0
    if np.all(internal[members[mdp.row_state]]):
        return _closed_reached(mdp, reward, component, stay, maximise, closed, inner, method,
                               precision)
    n = mdp.n_states
    quotient, old_row, rep = collapsed(mdp, component, internal)
    reps = np.flatnonzero((component >= 0) & (rep == np.arange(n)))
    sink = n
    # the quotient's rows (without the made-up self-loops: a component without a way out
    # keeps only its row to stay), a row to stay per component, and self-loops for the sink
    # and for the states a collapse leaves without a row
    q_rows = np.flatnonzero(old_row >= 0)
    has = np.zeros(n + 1, dtype=bool)
    has[quotient.row_state[q_rows]] = True
    has[reps] = True
    loops = np.flatnonzero(~has)                   # the sink among them
    state = np.concatenate([quotient.row_state[q_rows], reps, loops])
    count = np.concatenate([np.diff(quotient.indptr)[q_rows], np.ones(reps.size + loops.size,
                                                                       dtype=np.int64)])
    first = np.concatenate([quotient.indptr[q_rows], np.zeros(reps.size + loops.size,
                                                              dtype=np.int64)])
    single = np.concatenate([np.zeros(q_rows.size, dtype=np.int64), np.full(reps.size, sink),
                             loops])
    row_reward = np.concatenate([reward[old_row[q_rows]], stay[component[reps]],
                                 np.zeros(loops.size)])
    source = np.concatenate([old_row[q_rows], np.full(reps.size + loops.size, -1)])
    is_stay = np.concatenate([np.zeros(q_rows.size, dtype=bool), np.ones(reps.size, bool),
                              np.zeros(loops.size, dtype=bool)])
    order = np.argsort(state, kind="stable")
    state, count, first, single = state[order], count[order], first[order], single[order]
    row_reward, source, is_stay = row_reward[order], source[order], is_stay[order]
    from_quotient = source >= 0
    entry_row = np.repeat(np.arange(state.size), count)
    at = np.repeat(first, count) + concatenated_ranges(count)
    copied = np.repeat(from_quotient, count)
    targets = np.where(copied, quotient.indices[np.where(copied, at, 0)],
                       np.repeat(single, count))
    probs = np.where(copied, quotient.data[np.where(copied, at, 0)], 1.0)
    model = MDP.from_rows(state, np.zeros(state.size, dtype=np.int64), entry_row, targets,
                          probs, np.zeros(targets.size), n + 1, gamma=1.0, initial=0)
    live = np.zeros(n + 1, dtype=bool)
    live[:n] = closed & has[:n]
    # from the strategy that stays wherever it can (every other state's first row)
    start = model.row_start[:-1].copy()
    stay_at = np.flatnonzero(is_stay)
    start[state[stay_at]] = stay_at
    found = solve_proper(model, row_reward, np.flatnonzero(live),
                         np.ones(model.n_rows, dtype=bool), start, maximise, method,
                         precision)
    values = found.values[:n][rep]
    chosen = found.rows[:n][rep]
    rows = np.where(source[chosen] >= 0, source[chosen], mdp.row_start[:-1])
    staying = members & is_stay[chosen]
    rows = np.where(staying, inner, rows)
    leaving = members & ~staying
    rows = _walk_out(mdp, rows, leaving, source[chosen[leaving]], internal)
    return dataclasses.replace(found, values=values, rows=rows, collapsed=int(reps.size))


def _closed_reached(mdp: MDP, reward: np.ndarray, component: np.ndarray, stay: np.ndarray,
                    maximise: bool, closed: np.ndarray, inner: np.ndarray, method: str,
                    precision: float) -> Solved:
    """:func:`_stay_or_leave` where every row of every component stays in it (absorbing
    traps and goals, mostly): a strategy that enters one stays for good, so each member is
    worth its component's ``stay`` as it is, and the other states of ``closed`` solve the
    best expected reward until they enter one, a row's entries into members paying their
    value. The quotient would be the model itself with each member's rows replaced by the
    one to stay, so it is not built. Every strategy reaches a component almost surely (no
    other end component exists)."""
    members = component >= 0
    value = np.where(members, stay[np.maximum(component, 0)], 0.0)
    rest = np.flatnonzero(closed & ~members)
    found = solve_proper(mdp, reward + mdp.expect(value), rest,
                         np.ones(mdp.n_rows, dtype=bool), mdp.row_start[:-1].copy(), maximise,
                         method, precision)
    return dataclasses.replace(found, values=np.where(members, value, found.values),
                               rows=np.where(members, inner, found.rows),
                               collapsed=int(component.max(initial=-1)) + 1)


def _walk_out(mdp: MDP, rows: np.ndarray, members: np.ndarray, leaving: np.ndarray,
              internal: np.ndarray) -> np.ndarray:
    """``rows`` with the strategy of the collapsed components whose ``members`` (bool per
    state) leave them, each by its row (``leaving``: per member, its component's leaving
    row): the owner takes it, the other members walk to the owner along the component's own
    rows (an attractor, almost surely: they communicate, and internal rows stay in their
    component, so one attractor serves every component at once)."""
    if not members.any():
        return rows
    owner = np.zeros(mdp.n_states, dtype=bool)
    owner[mdp.row_state[leaving]] = True
    walk = attractor(mdp, owner, internal & members[mdp.row_state])
    rows = np.where(members & ~owner, walk, rows)
    rows[mdp.row_state[leaving]] = leaving
    return rows


def mec_gain(mdp: MDP, reward: np.ndarray, members: np.ndarray, internal: np.ndarray,
             maximise: bool) -> tuple[float, float, np.ndarray]:
    """The optimal gain of one end component (its ``members``, its ``internal`` rows), the
    proven half-width of the answer, and per member a row of a strategy that attains the
    gain returned (see the module docstring)."""
    states = np.flatnonzero(members)
    rows = np.flatnonzero(internal & members[mdp.row_state])
    local = np.full(mdp.n_states, -1)
    local[states] = np.arange(states.size)
    p = _local_rows(mdp, rows, local, states.size)
    at = local[mdp.row_state[rows]]
    sign = 1.0 if maximise else -1.0
    r = sign * reward[rows]                     # the maximum of sign * reward, throughout
    if rows.size == states.size:                 # one row each: a bottom component's chain
        order = np.argsort(at)
        gain, _ = _chain_gain(p[order], r[order])
        out = np.full(mdp.n_states, -1)
        out[states] = rows[order]
        return sign * gain, 0.0, out[members]
    # the gain LP: min g s.t. g + h(s) >= r(a) + P_a h, h(first member) = 0; its optimum is
    # the gain, and for its h, g <= max_s (T h - h)(s) bounds it from above
    from scipy.optimize import linprog
    from scipy.sparse import csr_matrix, hstack
    e = csr_matrix((np.ones(rows.size), (np.arange(rows.size), at)),
                   shape=(rows.size, states.size))
    a_ub = hstack([-np.ones((rows.size, 1)), p - e]).tocsr()
    bounds: list[tuple[float | None, float | None]] = [(None, None)] * (states.size + 1)
    bounds[1] = (0.0, 0.0)
    lp = linprog(np.concatenate([[1.0], np.zeros(states.size)]), A_ub=a_ub, b_ub=-r,
                 bounds=bounds, method="highs")
    if lp.status != 0:                           # pragma: no cover - a bounded, feasible LP
        raise RuntimeError(f"the gain LP of an end component failed: {lp.message}")
    h = lp.x[1:]
    q = r + p @ h
    best = np.full(states.size, -np.inf)
    np.maximum.at(best, at, q)
    upper = float((best - h).max())
    # a strategy from the dual (the occupation of each row), greedy in h where it has none;
    # its best bottom component's gain, reached from every member (they communicate), bounds
    # the optimum from below
    occupation = -np.asarray(lp.ineqlin.marginals)
    score = np.where(occupation > 1e-12, occupation, 0.0) + 1e-9 * (q >= best[at] - 1e-9)
    choice = np.full(states.size, -1)
    top = np.full(states.size, -np.inf)
    np.maximum.at(top, at, score)
    pick = np.flatnonzero(score >= top[at])
    choice[at[pick[::-1]]] = pick[::-1]          # the first row of the best score
    gain, bottom = _chain_gain(p[choice], r[choice], best_class=True)
    target = np.zeros(mdp.n_states, dtype=bool)
    target[states[bottom]] = True
    walk = attractor(mdp, target, internal & members[mdp.row_state])
    out = walk.copy()
    out[states[bottom]] = rows[choice[bottom]]
    lower = gain
    return sign * lower, max(0.0, upper - lower), out[members]


def _local_rows(mdp: MDP, rows: np.ndarray, local: np.ndarray, n: int):
    """The ``rows`` as a CSR matrix over a component's own states (``local``: each state's
    number there, -1 outside; the rows' positive entries all stay inside), without touching
    the rest of the model."""
    from scipy.sparse import csr_matrix
    counts = np.diff(mdp.indptr)[rows]
    at = np.repeat(mdp.indptr[rows], counts) + concatenated_ranges(counts)
    column = local[mdp.indices[at]]
    keep = column >= 0
    entry_row = np.repeat(np.arange(rows.size), counts)
    return csr_matrix((mdp.data[at][keep], (entry_row[keep], column[keep])),
                      shape=(rows.size, n))


def _chain_gain(p, r: np.ndarray, best_class: bool = False):
    """The long-run average reward of a Markov chain (rows ``p``, shape (n, n); reward per
    state ``r``) that is one bottom component: the stationary distribution's reward, and its
    states. With ``best_class``, the chain may have several bottom components and transient
    states: the largest gain among its bottom components, and that component's states."""
    from scipy.sparse import identity, vstack
    from scipy.sparse.csgraph import connected_components
    from scipy.sparse.linalg import spsolve
    n = p.shape[0]
    if best_class:
        _, label = connected_components(p, directed=True, connection="strong")
        graph = p.tocoo()
        leaving = np.zeros(label.max() + 1, dtype=bool)
        out_of = label[graph.row] != label[graph.col]
        leaving[label[graph.row[out_of & (graph.data > 0)]]] = True
        best, where = -np.inf, np.zeros(0, dtype=np.int64)
        for c in np.flatnonzero(~leaving):
            members = np.flatnonzero(label == c)
            g, _ = _chain_gain(p[members][:, members], r[members])
            if g > best:
                best, where = g, members
        return best, where
    # pi (P - I) = 0 with sum(pi) = 1: the last balance equation replaced by the sum
    a = (p - identity(n, format="csr")).T.tocsr()
    a = vstack([a[:-1], np.ones((1, n))]).tocsc()
    b = np.zeros(n)
    b[-1] = 1.0
    pi = np.atleast_1d(spsolve(a, b))
    return float(pi @ r), np.arange(n)
