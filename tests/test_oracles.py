"""rtplan's numbers against Storm (stormpy 2.0) on the same compiled MDPs.

Storm's default engine iterates to a relative precision of 1e-6, so agreement is asserted to
that precision; rtplan's own solvers agree with each other far more tightly (test_solvers)."""

import dataclasses

import numpy as np
import pytest
from helpers import random_mdp, random_pwd_model, storm_environment, storm_mdp, storm_value
from hypothesis import given, settings
from hypothesis import strategies as st

from rtplan import compile_model, load_model
from rtplan.mdp import MDP, backward_induction, reach_probability
from rtplan.pwd.evaluate import evaluate, stop_bounds

pytestmark = pytest.mark.oracle("stormpy")
STORM = dict(rel=1e-6, abs=1e-9)


def check_episodic(aug):
    unrolled = aug.unroll()
    storm = storm_mdp(unrolled)
    bi = backward_induction(aug.mdp, aug.horizon)
    bounds = stop_bounds(aug)
    gamma = aug.mdp.gamma
    assert storm_value(storm, 'Pmax=? [F "stopped"]') == pytest.approx(bounds.p_max, **STORM)
    assert storm_value(storm, 'Pmin=? [F "stopped"]') == pytest.approx(bounds.p_min, **STORM)
    assert storm_value(storm, f'R{{"r"}}max=? [Cdiscount={gamma!r}]') == \
        pytest.approx(bi.values[0, aug.mdp.initial], **STORM)
    # the chain of rtplan's optimal strategy, built as a one-choice-per-state MDP
    chosen = np.empty(unrolled.n_states, dtype=np.int64)
    live = aug.live
    t_of, x_of = np.nonzero(live)
    kernel_rows = bi.policy[t_of, x_of]
    offset = kernel_rows - aug.mdp.row_start[x_of]            # which of the state's rows
    chosen[:t_of.size] = unrolled.row_start[:t_of.size] + offset
    chosen[t_of.size:] = unrolled.row_start[t_of.size:-1]
    chain = storm_mdp(unrolled, chosen)
    ev = evaluate(aug, bi.policy)
    assert storm_value(chain, 'Pmax=? [F "stopped"]') == pytest.approx(ev.p_stop, **STORM)
    # Storm's total reward refuses negative rewards; every path is absorbed within the
    # horizon, so the step-bounded cumulative reward is the total
    assert storm_value(chain, f'R{{"r"}}max=? [C<={aug.horizon}]') == \
        pytest.approx(ev.value_undiscounted, **STORM)
    assert storm_value(chain, f'R{{"r"}}max=? [Cdiscount={gamma!r}]') == \
        pytest.approx(ev.value, **STORM)


@pytest.mark.parametrize("reward", ["R1", "R2"])
def test_bundled_model_against_storm(reward):
    check_episodic(compile_model(load_model("yuan2021"), reward))


def test_undiscounted_total_reward_against_storm():
    model = load_model("yuan2021")
    model = dataclasses.replace(model, episode=dataclasses.replace(model.episode, gamma=1.0))
    aug = compile_model(model, "R2")
    bi = backward_induction(aug.mdp, aug.horizon)
    storm = storm_mdp(aug.unroll())
    assert storm_value(storm, f'R{{"r"}}max=? [C<={aug.horizon}]') == \
        pytest.approx(bi.values[0, aug.mdp.initial], **STORM)


@settings(max_examples=10)
@given(st.integers(0, 2**31 - 1), st.integers(1, 12), st.integers(1, 4), st.integers(1, 3))
def test_random_pwd_models_against_storm(seed, rounds, triggers, choice_after):
    check_episodic(compile_model(random_pwd_model(seed, rounds, triggers, choice_after), "R1"))


@settings(max_examples=15)
@given(st.integers(0, 2**31 - 1), st.integers(1, 5), st.integers(1, 3))
def test_stationary_stop_probabilities_against_storm(seed, triggers, choice_after):
    # some choice rows never stop, so P(stop) ever can be < 1 for some strategies
    model = random_pwd_model(seed, 5, triggers, choice_after)
    choice = np.array(model.choice)
    rng = np.random.default_rng(seed)
    no_stop = rng.random(model.n_states) < 0.5
    choice[no_stop, 1] += choice[no_stop, 0]
    choice[no_stop, 0] = 0.0
    model = dataclasses.replace(model, choice=choice)
    aug = compile_model(model, "R1", "stationary")
    bounds = stop_bounds(aug)
    storm = storm_mdp(aug.mdp)
    assert storm_value(storm, 'Pmax=? [F "stopped"]') == pytest.approx(bounds.p_max, **STORM)
    assert storm_value(storm, 'Pmin=? [F "stopped"]') == pytest.approx(bounds.p_min, **STORM)


@settings(max_examples=20)
@given(st.integers(0, 2**31 - 1), st.integers(3, 25), st.integers(1, 3))
def test_graph_precomputation_and_reachability_against_storm(seed, n, m):
    """Random MDPs with absorbing traps: P_min / P_max(F target) in every state."""
    _, P, R, available = random_mdp(seed, n, m, 0.9, sparsity=0.7)
    rng = np.random.default_rng(seed)
    target = np.zeros(n, dtype=bool)
    target[rng.integers(n)] = True
    traps = (rng.random(n) < 0.2) & ~target
    for s in np.flatnonzero(target | traps):        # absorbing
        P[s] = 0.0
        P[s, :, s] = 1.0
    mdp = MDP.from_dense(P, R, 0.9, available=available,
                         labels={"target": target, "stopped": target})
    storm = storm_mdp(mdp, labels=("init", "target"))
    import stormpy

    from rtplan.mdp import prob0a, prob0e, prob1a, prob1e
    for maximise, query in ((True, 'Pmax=? [F "target"]'), (False, 'Pmin=? [F "target"]')):
        ours = reach_probability(mdp, target, maximise).values
        result = stormpy.model_checking(storm, stormpy.parse_properties(query)[0],
                                        environment=storm_environment())
        theirs = np.array([result.get_value(s) for s in range(n)])
        np.testing.assert_allclose(ours, theirs, rtol=1e-6, atol=1e-8)
        # the graph sets alone are exactly where Storm's probabilities are 0 and 1
        zero, one = (prob0a, prob1e) if maximise else (prob0e, prob1a)
        np.testing.assert_array_equal(zero(mdp, target), theirs < 1e-12)
        np.testing.assert_array_equal(one(mdp, target), theirs > 1 - 1e-12)


@settings(max_examples=15)
@given(st.integers(0, 2**31 - 1), st.integers(1, 4), st.integers(1, 3), st.integers(0, 5))
def test_stationary_evaluation_against_storm(seed, triggers, choice_after, action):
    """Exact evaluation of a fixed strategy in the stationary form: P(stop ever), expected
    discounted return, and (the PwD stopping almost surely) expected undiscounted return."""
    from rtplan.strategies.rows import strategy_rows
    model = random_pwd_model(seed, 5, triggers, choice_after, gamma=0.9)
    aug = compile_model(model, "R1", "stationary")
    rows = strategy_rows(aug, np.full(model.n_states, action))
    ev = evaluate(aug, rows)
    chain = storm_mdp(aug.mdp, rows)
    assert storm_value(chain, 'Pmax=? [F "stopped"]') == pytest.approx(ev.p_stop, **STORM)
    assert storm_value(chain, 'R{"r"}max=? [Cdiscount=0.9]') == pytest.approx(ev.value, **STORM)
    if ev.p_stop == 1.0:
        # Storm's total reward needs non-negative rewards: shift by c per round
        shift = -min(0.0, float(aug.mdp.reward.min()))
        shifted = aug.mdp.reward + shift * (aug.mdp.row_action != -1)
        from rtplan.mdp import MDP
        shifted_mdp = MDP(row_start=aug.mdp.row_start, row_action=aug.mdp.row_action,
                          indptr=aug.mdp.indptr, indices=aug.mdp.indices, data=aug.mdp.data,
                          entry_reward=shifted[aug.mdp.entry_row], gamma=0.9,
                          initial=aug.mdp.initial, labels=aug.mdp.labels)
        total = storm_value(storm_mdp(shifted_mdp, rows), 'R{"r"}max=? [F "stopped"]')
        # Storm's precision holds for the shifted total it computes, not for the difference
        assert total - shift * ev.expected_rounds == pytest.approx(
            ev.value_undiscounted, abs=2e-6 * max(1.0, abs(total)))


def _naive_sets(mdp, target):
    """The four graph sets by their definitions, state by state (slow and plain)."""
    n = mdp.n_states
    rows = [range(mdp.row_start[s], mdp.row_start[s + 1]) for s in range(n)]
    succ = {r: {int(mdp.indices[e]) for e in range(mdp.indptr[r], mdp.indptr[r + 1])
                if mdp.data[e] > 0} for r in range(mdp.n_rows)}

    def backward(goal, allowed_rows, blocked=()):
        seen = set(goal)
        changed = True
        while changed:
            changed = False
            for s in range(n):
                if s not in seen and s not in blocked and any(
                        r in allowed_rows and succ[r] & seen for r in rows[s]):
                    seen.add(s)
                    changed = True
        return seen

    everything = set(range(mdp.n_rows))
    tgt = {s for s in range(n) if target[s]}
    can = backward(tgt, everything)
    inside = set(range(n)) - tgt                      # prob0e: greatest fixpoint
    while True:
        keep = {s for s in inside if any(succ[r] <= inside for r in rows[s])}
        if keep == inside:
            break
        inside = keep
    u = set(range(n))                                 # prob1e: Alg. 47
    while True:
        allowed = {r for s in u for r in rows[s] if succ[r] <= u}
        r_set = backward(tgt & u, allowed)
        if r_set & u == u:
            break
        u = r_set & u
    avoid = backward(inside, everything, blocked=tgt)
    as_mask = lambda ss: np.array([s in ss for s in range(n)])   # noqa: E731
    return {"prob0a": ~as_mask(can), "prob0e": as_mask(inside),
            "prob1a": ~as_mask(avoid), "prob1e": as_mask(u)}


def _random_rows(rng, fewest, most):
    """``(n, k, per, row_state)``: fewest to most - 1 states, 1 to 3 entries a row, 1 to 3
    rows a state (``per``), each row's state."""
    n, k = int(rng.integers(fewest, most)), int(rng.integers(1, 4))
    per = rng.integers(1, 4, n)
    return n, k, per, np.repeat(np.arange(n), per)


def _with_zero_entries(rng, per, targets):
    """An MDP of ``per[s]`` rows in state s, row r's entries going to ``targets[r]`` with
    random probabilities, about 20 % of them 0 (each row keeps one above 0)."""
    R, k = targets.shape
    probs = rng.dirichlet(np.ones(k), R)
    probs[rng.random((R, k)) < 0.2] = 0.0
    probs[probs.sum(axis=1) == 0, 0] = 1.0
    probs /= probs.sum(axis=1, keepdims=True)
    return MDP.from_rows(np.repeat(np.arange(per.size), per),
                         np.concatenate([np.arange(c) for c in per]), np.repeat(np.arange(R), k),
                         targets.ravel(), probs.ravel(), np.zeros(R * k), per.size, gamma=1.0,
                         initial=0)


@settings(max_examples=40)
@given(st.integers(0, 10**6))
def test_graph_sets_and_depth_by_their_definitions(seed):
    """prob0a/prob0e/prob1a/prob1e against their definitions computed naively, and the depth
    against networkx's longest path (no cycle but absorbing self-loops) on random MDPs with
    zero entries and absorbing states."""
    import networkx as nx

    from rtplan.mdp import prob0a, prob0e, prob1a, prob1e
    from rtplan.mdp.graph import depth, successors_first
    rng = np.random.default_rng(seed)
    n, k, per, row_state = _random_rows(rng, 2, 25)
    R = row_state.size
    dag = rng.random() < 0.5                 # then edges only go forward (or to a sink)
    sink = rng.random(n) < 0.2
    sink[-1] = True
    targets = rng.integers(0, n, (R, k))
    if dag:
        targets = np.minimum(n - 1, row_state[:, None] + 1 + rng.integers(0, 3, (R, k)))
    targets[sink[row_state]] = row_state[sink[row_state], None]
    mdp = _with_zero_entries(rng, per, targets)
    target = rng.random(n) < 0.2
    expected = _naive_sets(mdp, target)
    for name, f in (("prob0a", prob0a), ("prob0e", prob0e), ("prob1a", prob1a),
                    ("prob1e", prob1e)):
        np.testing.assert_array_equal(f(mdp, target), expected[name], err_msg=name)
    g = nx.DiGraph()
    g.add_nodes_from(range(n))
    for r in range(mdp.n_rows):
        s = int(mdp.row_state[r])
        for e in range(mdp.indptr[r], mdp.indptr[r + 1]):
            t = int(mdp.indices[e])
            if mdp.data[e] > 0 and not (t == s and bool(np.all(mdp.indices[
                    mdp.indptr[mdp.row_start[s]]:mdp.indptr[mdp.row_start[s + 1]]] == s))):
                g.add_edge(s, t)
    want = nx.dag_longest_path_length(g) if nx.is_directed_acyclic_graph(g) else None
    assert depth(mdp) == want
    # absorbing: every row a self-loop (a row of one entry only)
    want_sink = np.array([all(mdp.indptr[r + 1] - mdp.indptr[r] == 1
                              and mdp.indices[mdp.indptr[r]] == s
                              for r in range(mdp.row_start[s], mdp.row_start[s + 1]))
                          for s in range(n)])
    np.testing.assert_array_equal(mdp.absorbing_states, want_sink)
    # successors first: every state once, each after all its successors; None with a cycle
    order = successors_first(mdp)
    assert (order is None) == (want is None)
    if order is not None:
        assert sorted(order.tolist()) == list(range(n))
        position = np.empty(n, dtype=int)
        position[order] = np.arange(n)
        assert all(position[t] < position[s] for s, t in g.edges)


@settings(max_examples=40)
@given(st.integers(0, 10**6))
def test_strongly_connected_components_against_networkx(seed):
    """The components, over the chosen states and rows, are networkx's; each comes after
    every component it leads to."""
    import networkx as nx

    from rtplan.mdp.graph import downstream_first
    rng = np.random.default_rng(seed)
    n, k, per, row_state = _random_rows(rng, 1, 60)
    R = row_state.size
    # mostly forward edges, some back: several components of several sizes
    near = row_state[:, None] + rng.integers(-3, 6, (R, k))
    targets = np.where(rng.random((R, k)) < 0.1, rng.integers(0, n, (R, k)),
                       np.clip(near, 0, n - 1))
    mdp = _with_zero_entries(rng, per, targets)
    inside = rng.random(n) < 0.8
    rows = rng.random(R) < 0.8
    order, component = downstream_first(mdp, inside, rows)
    g = nx.DiGraph()
    g.add_nodes_from(np.flatnonzero(inside).tolist())
    for r in np.flatnonzero(rows & inside[row_state]):
        for e in range(mdp.indptr[r], mdp.indptr[r + 1]):
            if mdp.data[e] > 0 and inside[mdp.indices[e]]:
                g.add_edge(int(row_state[r]), int(mdp.indices[e]))
    found = {frozenset(np.flatnonzero(component == c).tolist())
             for c in np.unique(component[inside])}
    assert found == {frozenset(c) for c in nx.strongly_connected_components(g)}
    assert np.all(component[~inside] == -1)
    assert sorted(order.tolist()) == np.flatnonzero(inside).tolist()
    position = np.empty(n, dtype=int)
    position[order] = np.arange(order.size)
    for s, t in g.edges:
        if component[s] != component[t]:
            assert component[t] < component[s] and position[t] < position[s]


@settings(max_examples=40)
@given(st.integers(0, 10**6))
def test_bottom_components_against_networkx(seed):
    """A Markov chain's bottom components (its end components) are networkx's attracting
    components, each state of one marked with its rows, every other state in none, and
    the end components an MDP's decomposition finds; the range of values reached is that
    over networkx's descendants."""
    import networkx as nx

    from rtplan.mdp.graph import bottom_components, condensation, end_components, reached_range
    rng = np.random.default_rng(seed)
    n, k = int(rng.integers(1, 60)), int(rng.integers(1, 4))
    near = np.arange(n)[:, None] + rng.integers(-3, 6, (n, k))
    targets = np.where(rng.random((n, k)) < 0.1, rng.integers(0, n, (n, k)),
                       np.clip(near, 0, n - 1))
    mdp = _with_zero_entries(rng, np.ones(n, dtype=int), targets)
    component, internal = bottom_components(mdp)
    g = nx.DiGraph()
    g.add_nodes_from(range(n))
    for e in range(mdp.indices.size):
        if mdp.data[e] > 0:
            g.add_edge(int(mdp.row_state[mdp.entry_row[e]]), int(mdp.indices[e]))
    found = {frozenset(np.flatnonzero(component == c).tolist())
             for c in np.unique(component[component >= 0])}
    assert found == {frozenset(c) for c in nx.attracting_components(g)}
    assert np.array_equal(internal, component >= 0)     # one row a state: its own
    mec, mec_internal = end_components(mdp, np.ones(n, dtype=bool))
    assert np.array_equal(mec >= 0, component >= 0)
    assert np.array_equal(mec_internal, internal)
    # the range of a value on marked states that each state reaches, by networkx's reach
    value = np.round(rng.random(n) * 4)
    marked = rng.random(n) < 0.3
    low, high = reached_range(mdp, condensation(mdp), marked, value)
    for s in range(n):
        seen = [value[t] for t in nx.descendants(g, s) | {s} if marked[t]]
        assert (low[s], high[s]) == ((min(seen), max(seen)) if seen else (np.inf, -np.inf))
