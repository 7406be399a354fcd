"""Graph pre-computation on an MDP's transition graph, as model checkers do it.

For a target set B (e.g. ``stopped``), before any numerics:

* ``prob0a``: states where P_max(reach B) = 0 (no strategy can reach B),
* ``prob0e``: states where P_min(reach B) = 0 (some strategy avoids B forever),
* ``prob1a``: states where P_min(reach B) = 1 (every strategy reaches B almost surely),
* ``prob1e``: states where P_max(reach B) = 1 (some strategy reaches B almost surely),

and the maximal end components that value iteration from above must collapse. The
algorithms are those of Baier & Katoen, *Principles of Model Checking*, Alg. 45-47 and
Sec. 10.6.1, on the graph of positive-probability transitions; they run as compiled loops
(:mod:`.graphloops`) over the MDP's rows-by-target index
(:attr:`~rtplan.mdp.MDP.rows_into_index`), imported when first used.

The forward searches that compiling a PwD model needs (:func:`closure`,
:func:`layers_from_edges`) stay in numpy: the command line's start-up does not pay for
numba there.
"""

from __future__ import annotations

import numpy as np

from .core import MDP

DENSE_MARKS = 1 << 24    # edges are deduplicated by marking an n x n table up to this size


def _edges(mdp: MDP) -> tuple[np.ndarray, np.ndarray]:
    """Source and target of every positive-probability transition."""
    positive = mdp.data > 0
    return mdp.row_state[mdp.entry_row][positive], mdp.indices[positive]


def reachable(mdp: MDP) -> np.ndarray:
    """States reachable from the initial state (bool, shape (n_states,))."""
    start = np.zeros(mdp.n_states, dtype=bool)
    start[mdp.initial] = True
    return closure(mdp.n_states, *_edges(mdp), start)


def closure(n: int, src: np.ndarray, dst: np.ndarray, start: np.ndarray) -> np.ndarray:
    """The nodes reachable from ``start`` (bool, shape (n,)) along the edges ``src -> dst``:
    a breadth-first sweep over a CSR adjacency, numpy only."""
    if np.any(src[1:] < src[:-1]):      # an MDP's own edges come grouped by their source
        order = np.argsort(src, kind="stable")
        src, dst = src[order], dst[order]
    offsets = np.concatenate([[0], np.cumsum(np.bincount(src, minlength=n))])
    return _sweep(offsets, dst, start)


def _gather(offsets: np.ndarray, items: np.ndarray, at: np.ndarray) -> np.ndarray:
    """``concatenate([items[offsets[i]:offsets[i+1]] for i in at])``, vectorised."""
    lengths = offsets[at + 1] - offsets[at]
    firsts = np.repeat(offsets[at] - np.cumsum(lengths) + lengths, lengths)
    return items[firsts + np.arange(int(lengths.sum()))]


def _sweep(offsets: np.ndarray, targets: np.ndarray, start: np.ndarray) -> np.ndarray:
    """Breadth-first closure of ``start`` over the adjacency ``targets[offsets[i]:...]``."""
    n = start.size
    seen = start.copy()
    frontier = np.flatnonzero(seen)
    while frontier.size:
        fresh = np.zeros(n, dtype=bool)      # marking, not np.unique: no sort, no hash
        fresh[_gather(offsets, targets, frontier)] = True
        frontier = np.flatnonzero(fresh & ~seen)
        seen[frontier] = True
    return seen


def rows_into(mdp: MDP, states: np.ndarray) -> np.ndarray:
    """The rows with a positive-probability entry into ``states`` (bool, shape (n_rows,)):
    one pass over the entries."""
    hit = states[mdp.indices] & (mdp.data > 0)
    return np.bincount(mdp.entry_row, weights=hit, minlength=mdp.n_rows) > 0


def _none(n: int) -> np.ndarray:
    return np.zeros(n, dtype=bool)


def prob0a(mdp: MDP, target: np.ndarray) -> np.ndarray:
    """P_max(reach target) = 0: not even one path reaches the target."""
    from . import graphloops
    offsets, into, source = mdp.rows_into_index
    return ~graphloops.backward_search(offsets, into, source, target, _none(mdp.n_states),
                                       np.ones(mdp.n_rows, dtype=bool),
                                       np.zeros(mdp.n_states, dtype=np.int64))


def prob0e(mdp: MDP, target: np.ndarray) -> np.ndarray:
    """P_min(reach target) = 0: the greatest set of non-target states in which every state has
    a row that stays inside the set."""
    return avoiding(mdp, target)[0]


def avoiding(mdp: MDP, target: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(prob0e, rows)``: the states where some strategy avoids ``target`` forever, and one
    such strategy there, a row per state that stays in prob0e (elsewhere, the state's first
    row)."""
    from . import graphloops
    offsets, into, source = mdp.rows_into_index
    return graphloops.prob0e(mdp.csr_arrays, mdp.row_state, offsets, into, source, target)


def missing(mdp: MDP, target: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(states, rows)``: the states where some strategy misses ``target`` with positive
    probability (the complement of :func:`prob1a`), and one such strategy there: in
    :func:`prob0e` a row that stays in it, elsewhere a row along a path of positive
    probability into it that avoids the target (the state's first row outside them)."""
    avoidable, rows = avoiding(mdp, target)
    return _reaching(mdp, target, avoidable, rows), rows


def prob1a(mdp: MDP, target: np.ndarray, avoidable: np.ndarray | None = None) -> np.ndarray:
    """P_min(reach target) = 1: the states that cannot reach, avoiding the target, a state
    where some strategy avoids the target forever (``avoidable``: :func:`prob0e`, if
    known)."""
    if avoidable is None:
        avoidable = prob0e(mdp, target)
    return ~_reaching(mdp, target, avoidable, np.zeros(mdp.n_states, dtype=np.int64))


def _reaching(mdp: MDP, target: np.ndarray, avoidable: np.ndarray,
              rows: np.ndarray) -> np.ndarray:
    """The states with a path into ``avoidable`` that avoids ``target`` (``avoidable``
    included); ``rows`` gets, for each state found outside it, the row its path leaves by."""
    from . import graphloops
    offsets, into, source = mdp.rows_into_index
    return graphloops.backward_search(offsets, into, source, avoidable, target,
                                      np.ones(mdp.n_rows, dtype=bool), rows)


def prob1e(mdp: MDP, target: np.ndarray) -> np.ndarray:
    """P_max(reach target) = 1: the nested fixpoint of Baier & Katoen Alg. 47."""
    return almost_sure(mdp, target)[0]


def almost_sure(mdp: MDP, target: np.ndarray,
                reach: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """``(prob1e, rows)``: the states where some strategy reaches ``target`` almost surely,
    and one such strategy there, a row per state (each prob1e state's row stays in prob1e
    and moves towards the target; elsewhere, and in the target, the state's first row).
    Choosing rows by their values would not do: in prob1e every row that stays scores 1,
    a self-loop among them. ``reach``: the complement of :func:`prob0a`, if known."""
    from . import graphloops
    if reach is None:
        reach = ~prob0a(mdp, target)
    offsets, into, source = mdp.rows_into_index
    return graphloops.prob1e(mdp.csr_arrays, mdp.row_state, offsets, into, source, target, reach)


def end_components(mdp: MDP, inside: np.ndarray,
                   rows: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """The maximal end components of the sub-MDP on the states ``inside`` (its rows that stay
    inside, among ``rows``: bool per row, all by default): ``(component, internal)``, the
    MEC of each state numbered from 0 (-1 for a state in none) and the rows that stay in
    their state's MEC."""
    from . import graphloops
    rows = np.ones(mdp.n_rows, dtype=bool) if rows is None else np.asarray(rows, dtype=bool)
    inside = np.asarray(inside, dtype=bool)
    if not np.any(rows & inside[mdp.row_state]):        # no row to stay by (rewards > 0)
        return np.full(mdp.n_states, -1), np.zeros(mdp.n_rows, dtype=bool)
    offsets, into, source = mdp.rows_into_index
    return graphloops.end_components(mdp.csr_arrays, mdp.row_state, offsets, into, source,
                                     inside, rows)


def condensation(mdp: MDP) -> tuple[np.ndarray, np.ndarray]:
    """:func:`downstream_first` over every state and row: ``(order, component)``, the
    strongly connected components each after those it leads to."""
    return downstream_first(mdp, np.ones(mdp.n_states, dtype=bool))


def bottom_components(mdp: MDP, condensed: tuple[np.ndarray, np.ndarray] | None = None
                      ) -> tuple[np.ndarray, np.ndarray]:
    """The bottom strongly connected components of a Markov chain (one row per state):
    its maximal end components, as :func:`end_components` returns them, found by one
    decomposition (``condensed``, :func:`condensation`'s, found here if not given; an
    MDP's need one per round of pruning)."""
    _, scc = condensation(mdp) if condensed is None else condensed
    source = scc[mdp.row_state[mdp.entry_row]]
    leaves = (source != scc[mdp.indices]) & (mdp.data > 0)
    leaving = np.zeros(int(scc.max(initial=-1)) + 1, dtype=bool)
    leaving[source[leaves]] = True
    number = np.full(leaving.size, -1)
    number[~leaving] = np.arange(int(np.count_nonzero(~leaving)))
    component = number[scc]
    return component, component[mdp.row_state] >= 0


def reached_range(mdp: MDP, condensed: tuple[np.ndarray, np.ndarray], marked: np.ndarray,
                  value: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(low, high)``: per state, the least and the largest ``value`` of the ``marked``
    states it reaches (itself included) along positive entries of any row; ``inf`` and
    ``-inf`` where it reaches none. One pass over the components of ``condensed``
    (:func:`condensation`'s), each after those it leads to."""
    from . import graphloops
    order, scc = condensed
    return graphloops.reached_range(mdp.csr_arrays, order, scc,
                                    np.asarray(marked, dtype=bool),
                                    np.asarray(value, dtype=float))


def attractor(mdp: MDP, target: np.ndarray, allowed: np.ndarray) -> np.ndarray:
    """Per state, a row that moves towards ``target`` with positive probability among the
    ``allowed`` rows, layer by layer (a strategy that reaches ``target`` almost surely from
    every state it can, while it takes allowed rows); the first row elsewhere."""
    rows = mdp.row_start[:-1].copy()
    reached = np.asarray(target, dtype=bool).copy()
    while True:
        hits = rows_into(mdp, reached)
        candidate = hits & allowed & ~reached[mdp.row_state]
        if not candidate.any():
            return rows
        first = np.minimum.reduceat(np.where(candidate, np.arange(mdp.n_rows), mdp.n_rows),
                                    mdp.row_start[:-1])
        new = first < mdp.n_rows
        rows[new] = first[new]
        reached |= new


def stays(mdp: MDP, inside: np.ndarray) -> np.ndarray:
    """Rows all of whose successors are ``inside``."""
    return ~rows_into(mdp, ~inside)


def downstream_first(mdp: MDP, states: np.ndarray,
                     rows: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """``(order, component)``: the ``states`` (bool mask) as indices, each strongly
    connected component of the graph among them (along the ``rows``, bool per row; all by
    default) after every component it leads to (a component's states in index order), and
    each state's component (-1 outside): the order in which values that flow back from a
    target are solved component by component."""
    from . import graphloops
    if rows is None:
        rows = np.ones(mdp.n_rows, dtype=bool)
    return graphloops.downstream_first(mdp.csr_arrays, states, rows)


def forward_layers(mdp: MDP, start: np.ndarray, horizon: int) -> np.ndarray:
    """``layers[t]``: the states reached from the ``start`` states in exactly t steps.

    Parameters
    ----------
    mdp : MDP
    start : ndarray of bool, shape (n_states,)
    horizon : int

    Returns
    -------
    ndarray of bool, shape (horizon + 1, n_states)
    """
    src, dst = _edges(mdp)
    return layers_from_edges(mdp.n_states, src, dst, start, horizon)


def layers_from_edges(n: int, src: np.ndarray, dst: np.ndarray, start: np.ndarray,
                      horizon: int) -> np.ndarray:
    """:func:`forward_layers` on the graph with edges ``src -> dst`` (repeats allowed) over
    ``n`` nodes: a sweep per step. Once a layer repeats the previous one it is a fixed point,
    and the remaining layers are copies."""
    # each edge once: a layer's sweep then costs one gather over distinct edges
    if n * n <= DENSE_MARKS:         # marking is several times faster than sorting
        marks = np.zeros(n * n, dtype=bool)
        marks[src.astype(np.int64) * n + dst] = True
        edges = np.flatnonzero(marks)
        src, dst = edges // n, edges % n
    else:       # a source's edges are mostly together: one pass with a mark per target
        from .graphloops import distinct_grouped_edges
        src, dst = distinct_grouped_edges(np.ascontiguousarray(src, dtype=np.int64),
                                          np.ascontiguousarray(dst, dtype=np.int64), n)
    layers = np.zeros((horizon + 1, n), dtype=bool)
    layers[0] = start
    for t in range(horizon):
        layers[t + 1, dst[layers[t][src]]] = True
        if t > 0 and np.array_equal(layers[t + 1], layers[t]):
            layers[t + 2:] = layers[t + 1]
            break
    return layers


def successors_first(mdp: MDP, stop: np.ndarray | None = None) -> np.ndarray | None:
    """The states in an order in which each comes after all its successors (depth-first
    postorder), if the graph has no cycle but the absorbing states' self-loops; else None,
    found at the first cycle met. One pass over the states in this order decides any
    unbounded property. ``stop``: states taken as absorbing too (their rows not followed:
    a target, whose value does not depend on what follows it)."""
    from . import graphloops
    sink = mdp.absorbing_states if stop is None else mdp.absorbing_states | stop
    order, acyclic = graphloops.postorder(mdp.csr_arrays, sink)
    return order if acyclic else None


def depth(mdp: MDP) -> int | None:
    """The most steps any path takes before it is caught in an absorbing state, if the graph
    has no other cycle (then every unbounded property is a bounded one with this bound);
    None if it has one."""
    from . import graphloops
    offsets, into, source = mdp.rows_into_index
    steps, _ = graphloops.peeled(mdp.csr_arrays, offsets, into, source,
                                 mdp.absorbing_states)
    return None if steps < 0 else int(steps)
