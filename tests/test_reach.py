"""Unbounded reachability on cyclic MDPs: the exact method and interval iteration against
each other, against Storm's sound engine, and against the strategies they return; maximal
end components against their definition, by brute force."""

import itertools

import numpy as np
import pytest
from helpers import storm_environment, storm_mdp
from hypothesis import given, settings
from hypothesis import strategies as st

from rtplan.mdp import MDP, absorption_probability, reach_probability
from rtplan.mdp.graph import end_components


def clustered_mdp(seed: int, n: int):
    """A random MDP with end components on purpose: besides random rows, states have rows
    that stay in their cluster of three (self-loops among them), so that P_max needs its
    end components collapsed; absorbing targets and traps."""
    rng = np.random.default_rng(seed)
    rows, actions, entries = [], [], []
    target = rng.random(n) < 0.15
    target[rng.integers(n)] = True
    trap = (rng.random(n) < 0.15) & ~target
    for s in range(n):
        if target[s] or trap[s]:
            rows.append(s)
            actions.append(0)
            entries.append([(s, 1.0)])
            continue
        for a in range(int(rng.integers(1, 4))):
            if rng.random() < 0.5:            # stays in the cluster
                base = 3 * (s // 3)
                succ = rng.choice(np.arange(base, min(n, base + 3)), size=2)
            else:
                succ = rng.integers(0, n, 2)
            p = rng.dirichlet(np.ones(2))
            if rng.random() < 0.2:
                p = np.array([1.0, 0.0])
            rows.append(s)
            actions.append(a)
            entries.append(list(zip(succ.tolist(), p.tolist())))
    entry_row = np.repeat(np.arange(len(rows)), [len(e) for e in entries])
    flat = [x for e in entries for x in e]
    return MDP.from_rows(np.array(rows), np.array(actions), entry_row,
                         np.array([t for t, _ in flat]), np.array([p for _, p in flat]),
                         np.zeros(len(flat)), n, gamma=1.0, initial=0,
                         labels={"target": target, "stopped": target},
                         action_names=("a", "b", "c")), target


def attained(mdp: MDP, rows: np.ndarray, target: np.ndarray) -> np.ndarray:
    """What the strategy ``rows`` achieves, exactly."""
    return absorption_probability(mdp.chain(rows), target)


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 2**31 - 1), st.integers(4, 30))
def test_methods_agree_with_storm_and_their_strategies_attain(seed, n):
    import stormpy
    mdp, target = clustered_mdp(seed, n)
    storm = storm_mdp(mdp, labels=("init", "target"))
    for maximise, query in ((True, 'Pmax=? [F "target"]'), (False, 'Pmin=? [F "target"]')):
        result = stormpy.model_checking(storm, stormpy.parse_properties(query)[0],
                                        environment=storm_environment())
        theirs = np.array([result.get_value(s) for s in range(n)])
        exact = reach_probability(mdp, target, maximise, method="exact")
        np.testing.assert_allclose(exact.values, theirs, atol=1e-9)
        np.testing.assert_allclose(attained(mdp, exact.rows, target), exact.values, atol=1e-9)
        for precision in (1e-3, 1e-9):
            found = reach_probability(mdp, target, maximise, "interval", precision)
            assert found.bound <= precision
            assert np.all(found.lower <= theirs + 1e-9)
            assert np.all(found.upper >= theirs - 1e-9)
            assert np.all(np.abs(found.values - theirs) <= found.bound + 1e-9)
            # the strategy the values suggest is as good as they are, up to the bound's
            # effect (exactly optimal once the bound separates the rows' values)
            got = attained(mdp, found.rows, target)
            if precision == 1e-9:
                np.testing.assert_allclose(got, exact.values, atol=1e-6)


def test_a_self_loop_where_the_target_is_sure_is_not_the_strategy():
    """State 1 reaches the goal surely by its second row; its first, a self-loop, also
    scores 1 by value. The strategy must take the second (this once looped for ever)."""
    # rows: 0: state 0 -> (1, 0.5), (trap, 0.5); 1: state 1 loop; 2: state 1 -> goal;
    # 3: goal loop; 4: trap loop
    mdp = MDP.from_rows(np.array([0, 1, 1, 2, 3]), np.array([0, 0, 1, 0, 0]),
                        np.array([0, 0, 1, 2, 3, 4]), np.array([1, 3, 1, 2, 2, 3]),
                        np.array([.5, .5, 1, 1, 1, 1]), np.zeros(6), 4, gamma=1.0,
                        initial=0, action_names=("a", "b"))
    target = np.array([False, False, True, False])
    for method in ("exact", "interval"):
        found = reach_probability(mdp, target, True, method)
        assert found.values[0] == pytest.approx(0.5, abs=1e-9)
        assert found.rows[1] == 2
        np.testing.assert_allclose(attained(mdp, found.rows, target), found.values, atol=1e-9)


def test_large_random_models_agree_between_methods():
    """Thousands of undecided states in one strongly connected part: interval iteration
    within its bound of the exact answer, and the exact answer's strategy attaining it."""
    rng = np.random.default_rng(5)
    n, m, k = 3000, 2, 3
    trap = rng.random(n) < 0.2
    trap[0] = False
    row_state = np.repeat(np.arange(n), m)
    succ = rng.integers(0, n, (n * m, k))
    succ[trap[row_state]] = row_state[trap[row_state], None]
    mdp = MDP.from_rows(row_state, np.tile(np.arange(m), n), np.repeat(np.arange(n * m), k),
                        succ.ravel(), rng.dirichlet(np.ones(k), n * m).ravel(),
                        np.zeros(n * m * k), n, gamma=1.0, initial=0, action_names=("a", "b"))
    target = (rng.random(n) < 0.01) & ~trap
    for maximise in (True, False):
        exact = reach_probability(mdp, target, maximise, "exact")
        found = reach_probability(mdp, target, maximise, "interval")
        assert np.all(np.abs(found.values - exact.values) <= found.bound + 1e-12)
        assert np.all((found.lower <= exact.values + 1e-12)
                      & (exact.values <= found.upper + 1e-12))
        np.testing.assert_allclose(attained(mdp, exact.rows, target), exact.values, atol=1e-9)
        if maximise:                           # the numerics, not the graph, decided
            assert np.sum((exact.values > 0) & (exact.values < 1)) > 1000


def _is_end_component(mdp: MDP, states: frozenset) -> bool:
    """Every state of the set has a row that stays in it, and those rows connect it."""
    import networkx as nx
    g = nx.DiGraph()
    g.add_nodes_from(states)
    for s in states:
        stays = False
        for r in range(mdp.row_start[s], mdp.row_start[s + 1]):
            succ = {int(t) for t, p in zip(mdp.indices[mdp.indptr[r]:mdp.indptr[r + 1]],
                                           mdp.data[mdp.indptr[r]:mdp.indptr[r + 1]]) if p > 0}
            if succ <= states:
                stays = True
                g.add_edges_from((s, t) for t in succ)
        if not stays:
            return False
    return nx.is_strongly_connected(g)


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 2**31 - 1), st.integers(2, 9))
def test_end_components_are_the_maximal_ones_by_brute_force(seed, n):
    mdp, _ = clustered_mdp(seed, n)
    rng = np.random.default_rng(seed)
    inside = rng.random(n) < 0.8
    component, internal = end_components(mdp, inside)
    candidates = [frozenset(c) for size in range(1, n + 1)
                  for c in itertools.combinations(np.flatnonzero(inside).tolist(), size)]
    ecs = [c for c in candidates if _is_end_component(mdp, c)]
    maximal = {c for c in ecs if not any(c < d for d in ecs)}
    found = {frozenset(np.flatnonzero(component == c).tolist())
             for c in range(int(component.max(initial=-1)) + 1)}
    assert found == maximal
    # a row is internal exactly when it stays in its state's MEC
    for r in range(mdp.n_rows):
        s = int(mdp.row_state[r])
        succ = mdp.indices[mdp.indptr[r]:mdp.indptr[r + 1]][
            mdp.data[mdp.indptr[r]:mdp.indptr[r + 1]] > 0]
        stays = component[s] >= 0 and bool(np.all(component[succ] == component[s]))
        assert internal[r] == stays
