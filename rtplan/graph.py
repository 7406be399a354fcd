"""Graph pre-computation on an MDP's transition graph, as model checkers do it (networkx).

For a target set B (e.g. ``stopped``), before any numerics:

* ``prob0a``: states where P_max(reach B) = 0 (no strategy can reach B),
* ``prob0e``: states where P_min(reach B) = 0 (some strategy avoids B forever),
* ``prob1a``: states where P_min(reach B) = 1 (every strategy reaches B almost surely),
* ``prob1e``: states where P_max(reach B) = 1 (some strategy reaches B almost surely).

The algorithms are those of Baier & Katoen, *Principles of Model Checking*, Alg. 45-47 and
Sec. 10.6.1, on the graph of positive-probability transitions.
"""

from __future__ import annotations

import numpy as np

from .mdp import MDP


def _graph(mdp: MDP, rows: np.ndarray | None = None):
    import networkx as nx
    g = nx.DiGraph()
    g.add_nodes_from(range(mdp.n_states))
    src = mdp.row_state[mdp.entry_row]
    keep = np.ones(src.size, dtype=bool) if rows is None else np.isin(mdp.entry_row, rows)
    g.add_edges_from(zip(src[keep].tolist(), mdp.indices[keep].tolist()))
    return g


def reachable(mdp: MDP) -> np.ndarray:
    """States reachable from the initial state."""
    import networkx as nx
    out = np.zeros(mdp.n_states, dtype=bool)
    out[list(nx.descendants(_graph(mdp), mdp.initial) | {mdp.initial})] = True
    return out


def _can_reach(mdp: MDP, target: np.ndarray, rows: np.ndarray | None = None) -> np.ndarray:
    import networkx as nx
    g = _graph(mdp, rows).reverse(copy=False)
    seen = set(np.flatnonzero(target).tolist())
    for t in list(seen):
        seen |= nx.descendants(g, t)
    out = np.zeros(mdp.n_states, dtype=bool)
    out[list(seen)] = True
    return out


def prob0a(mdp: MDP, target: np.ndarray) -> np.ndarray:
    """P_max(reach target) = 0: not even one path reaches the target."""
    return ~_can_reach(mdp, target)


def prob0e(mdp: MDP, target: np.ndarray) -> np.ndarray:
    """P_min(reach target) = 0: the greatest set of non-target states in which every state has
    a row that stays inside the set."""
    inside = ~target.copy()
    row_state = mdp.row_state
    while True:
        leaves = np.zeros(mdp.n_rows, dtype=bool)
        np.logical_or.at(leaves, mdp.entry_row, ~inside[mdp.indices])
        row_ok = ~leaves & inside[row_state]
        has_row = np.zeros(mdp.n_states, dtype=bool)
        has_row[row_state[row_ok]] = True
        new = inside & has_row
        if np.array_equal(new, inside):
            return inside
        inside = new


def prob1a(mdp: MDP, target: np.ndarray) -> np.ndarray:
    """P_min(reach target) = 1: no strategy can stay, with positive probability, in the states
    that avoid the target forever (complement of: can reach prob0e by some path avoiding
    target)."""
    avoid = prob0e(mdp, target)
    # states that can reach `avoid` via non-target states under some rows
    import networkx as nx
    g = _graph(mdp).reverse(copy=False)
    g.remove_nodes_from(np.flatnonzero(target).tolist())
    seen = set(np.flatnonzero(avoid).tolist())
    for t in list(seen):
        seen |= nx.descendants(g, t)
    out = np.ones(mdp.n_states, dtype=bool)
    out[list(seen)] = False
    return out


def prob1e(mdp: MDP, target: np.ndarray) -> np.ndarray:
    """P_max(reach target) = 1: the nested fixpoint of Baier & Katoen Alg. 47."""
    u = np.ones(mdp.n_states, dtype=bool)
    row_state = mdp.row_state
    while True:
        # rows whose every successor stays in u
        leaves = np.zeros(mdp.n_rows, dtype=bool)
        np.logical_or.at(leaves, mdp.entry_row, ~u[mdp.indices])
        rows = np.flatnonzero(~leaves & u[row_state])
        r = target & u
        while True:
            hits = np.zeros(mdp.n_rows, dtype=bool)
            np.logical_or.at(hits, mdp.entry_row, r[mdp.indices])
            good = np.zeros(mdp.n_states, dtype=bool)
            good[row_state[rows[hits[rows]]]] = True
            new_r = r | (good & u)
            if np.array_equal(new_r, r):
                break
            r = new_r
        if np.array_equal(r, u):
            return u
        u = r
