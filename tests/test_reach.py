"""Unbounded reachability on cyclic MDPs: the exact method, optimistic value iteration and
interval iteration against each other, against Storm's sound engine, and against the
strategies they return; maximal end components against their definition, by brute force."""

import itertools

import numpy as np
import pytest
from helpers import storm_environment, storm_mdp
from hypothesis import example, given, settings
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
            # distinct successors: merged duplicates could sum to 1 + 2e-16, which Storm
            # then solves into a huge negative reward
            if rng.random() < 0.5:            # stays in the cluster
                base = 3 * (s // 3)
                cluster = np.arange(base, min(n, base + 3))
                succ = rng.choice(cluster, size=min(2, cluster.size), replace=False)
            else:
                succ = rng.choice(n, size=2, replace=False)
            p = rng.dirichlet(np.ones(succ.size))
            if rng.random() < 0.2:
                p = np.eye(succ.size)[0]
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



@settings(max_examples=30, deadline=None)
@given(st.integers(0, 2**31 - 1), st.integers(2, 30))
def test_a_targets_own_rows_change_nothing(seed, n):
    """Reachability reads no row of a target state (its value is 1): on a model whose
    targets lead on, cycles through them included, every graph set and every method's
    values, bounds and strategy are those of the model with the targets made absorbing."""
    from rtplan.mdp import prob0a, prob0e, prob1a, prob1e
    from rtplan.mdp.reach import absorbing_at
    mdp, _ = clustered_mdp(seed, n)
    rng = np.random.default_rng(seed)
    # the clusters' own rows (absorbing targets and traps among them) stay; the targets
    # are drawn afresh, so that most of them lead on
    target = rng.random(n) < 0.3
    target[rng.integers(n)] = True
    reduced, old_row = absorbing_at(mdp, target)
    for f in (prob0a, prob0e, prob1a, prob1e):
        np.testing.assert_array_equal(f(mdp, target), f(reduced, target), err_msg=f.__name__)
    for maximise, method in itertools.product((True, False),
                                              ("auto", "exact", "optimistic", "interval")):
        ours = reach_probability(mdp, target, maximise, method, 1e-9)
        copy = reach_probability(reduced, target, maximise, method, 1e-9)
        for name in ("values", "lower", "upper"):
            np.testing.assert_array_equal(getattr(ours, name), getattr(copy, name),
                                          err_msg=f"{name} {maximise} {method}")
        rows = np.where(old_row[copy.rows] >= 0, old_row[copy.rows], mdp.row_start[:-1])
        np.testing.assert_array_equal(ours.rows, rows, err_msg=f"{maximise} {method}")
        assert ours.method == copy.method


def attained(mdp: MDP, rows: np.ndarray, target: np.ndarray) -> np.ndarray:
    """What the strategy ``rows`` achieves, exactly."""
    return absorption_probability(mdp.chain(rows), target)


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 2**31 - 1), st.integers(4, 30))
@example(seed=203, n=4)                         # no choices at all: no strategy to check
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
        for precision, method in itertools.product((1e-3, 1e-9), ("optimistic", "interval")):
            found = reach_probability(mdp, target, maximise, method, precision)
            assert found.bound <= precision
            assert np.all(found.lower <= theirs + 1e-9)
            assert np.all(found.upper >= theirs - 1e-9)
            assert np.all(np.abs(found.values - theirs) <= found.bound + 1e-9)
            # the strategy the values suggest is as good as they are, up to the bound's
            # effect (exactly optimal once the bound separates the rows' values)
            got = attained(mdp, found.rows, target)
            if precision == 1e-9:
                np.testing.assert_allclose(got, exact.values, atol=1e-6)
        # and through the checker, whose strategy is in the model's own rows
        from rtplan.mdp.explicit import ExplicitModel
        from rtplan.mdp.props.check import Numerics, check
        from rtplan.mdp.props.parse import parse_property
        checked = check(ExplicitModel(mdp=mdp), parse_property(query), numerics=Numerics("exact"))
        np.testing.assert_allclose(checked.values, exact.values, atol=1e-12)
        # (a draw without choices has no strategy; an acyclic one gets a step-by-step one)
        if checked.policy is not None and checked.policy.ndim == 1:
            np.testing.assert_allclose(attained(mdp, checked.policy, target), checked.values,
                                       atol=1e-9)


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
    for method in ("exact", "optimistic", "interval"):
        found = reach_probability(mdp, target, True, method)
        assert found.values[0] == pytest.approx(0.5, abs=1e-9)
        assert found.rows[1] == 2
        np.testing.assert_allclose(attained(mdp, found.rows, target), found.values, atol=1e-9)


def trapped_mdp(seed: int, n: int):
    """A random MDP in one strongly connected part: two rows per state of three random
    successors, 20 % absorbing traps, 1 % targets; and, labelled "target" where a target or
    a trap is, with a reward per state in [0.5, 2], as a checker's model. Returns ``(mdp,
    target, model)``."""
    from rtplan.mdp.explicit import ExplicitModel, RewardStructure
    rng = np.random.default_rng(seed)
    m, k = 2, 3
    trap = rng.random(n) < 0.2
    trap[0] = False
    row_state = np.repeat(np.arange(n), m)
    succ = rng.integers(0, n, (n * m, k))
    succ[trap[row_state]] = row_state[trap[row_state], None]
    mdp = MDP.from_rows(row_state, np.tile(np.arange(m), n), np.repeat(np.arange(n * m), k),
                        succ.ravel(), rng.dirichlet(np.ones(k), n * m).ravel(),
                        np.zeros(n * m * k), n, gamma=1.0, initial=0, action_names=("a", "b"))
    target = (rng.random(n) < 0.01) & ~trap
    labelled = MDP(row_start=mdp.row_start, row_action=mdp.row_action, indptr=mdp.indptr,
                   indices=mdp.indices, data=mdp.data, entry_reward=mdp.entry_reward,
                   gamma=1.0, initial=int(np.flatnonzero(~trap & ~target)[0]),
                   labels={"target": target | trap}, action_names=("a", "b"))
    model = ExplicitModel(mdp=labelled, rewards={"r": RewardStructure(
        state=rng.uniform(0.5, 2.0, n))})
    return mdp, target, model


def test_large_random_models_agree_between_methods():
    """Thousands of undecided states in one strongly connected part: the iterations within
    their bounds of the exact answer, and the exact answer's strategy attaining it."""
    mdp, target, model = trapped_mdp(5, 3000)
    for maximise in (True, False):
        exact = reach_probability(mdp, target, maximise, "exact")
        for method in ("optimistic", "interval"):
            found = reach_probability(mdp, target, maximise, method)
            assert found.algorithm == method and found.converged
            assert np.all(np.abs(found.values - exact.values) <= found.bound + 1e-12)
            assert np.all((found.lower <= exact.values + 1e-12)
                          & (exact.values <= found.upper + 1e-12))
        np.testing.assert_allclose(attained(mdp, exact.rows, target), exact.values, atol=1e-9)
        if maximise:                           # the numerics, not the graph, decided
            assert np.sum((exact.values > 0) & (exact.values < 1)) > 1000
    from rtplan.mdp.props.check import Numerics, check
    from rtplan.mdp.props.parse import parse_property
    for text in ('R{"r"}max=? [F "target"]', 'R{"r"}min=? [F "target"]',
                 'R{"r"}max=? [Cdiscount=0.99]'):
        exact = check(model, parse_property(text), numerics=Numerics("exact"))
        found = check(model, parse_property(text), numerics=Numerics("interval"))
        assert found.algorithm == "optimistic" and found.iterations > 0
        assert np.isfinite(exact.value)
        assert found.lower - 1e-12 <= exact.value <= found.upper + 1e-12
        np.testing.assert_allclose(found.values, exact.values, rtol=2e-9)


def test_optimistic_iteration_extrapolates_where_the_values_converge_slowly():
    """On one strongly connected part whose values settle slowly (the changes shrink by
    ~0.93 a sweep for R_max), the iterate is extrapolated to its limit and the guess
    around that proven: less work than interval iteration's two bounds for P_max (126
    sweeps), and than proving guesses around the iterate itself for R_max (295 sweeps
    before the extrapolation); its bounds hold the exact answer."""
    from rtplan.mdp.props.check import Numerics, check
    from rtplan.mdp.props.parse import parse_property
    mdp, target, model = trapped_mdp(5, 3000)
    exact = reach_probability(mdp, target, True, "exact")
    optimistic = reach_probability(mdp, target, True, "optimistic")
    interval = reach_probability(mdp, target, True, "interval")
    assert optimistic.iterations <= 0.8 * interval.iterations
    assert np.all((optimistic.lower <= exact.values) & (exact.values <= optimistic.upper))
    query = parse_property('R{"r"}max=? [F "target"]')
    found = check(model, query, numerics=Numerics("optimistic"))
    assert found.iterations <= 220
    assert found.lower <= check(model, query, numerics=Numerics("exact")).value <= found.upper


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


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 2**31 - 1), st.integers(4, 30))
@example(seed=2140059408, n=29)   # a state alone, its rows a sure loop and a way out (Rmin)
def test_reward_methods_agree_with_storm(seed, n):
    """Expected rewards until a target (max and min, on an MDP and on one of its chains) and
    discounted ones: value iteration proven from both sides within its bound of the exact
    answer, which equals Storm's (sound engine)."""
    import stormpy

    from rtplan.mdp.explicit import ExplicitModel, RewardStructure
    from rtplan.mdp.io.drn import write_drn
    from rtplan.mdp.props.check import Numerics, check
    from rtplan.mdp.props.parse import parse_property
    mdp, _ = clustered_mdp(seed, n)
    rng = np.random.default_rng(seed)
    rewards = {"r": RewardStructure(state=rng.uniform(0.5, 2.0, n),
                                    choice=rng.uniform(0.0, 1.0, mdp.n_rows))}
    chain = mdp.chain(mdp.row_start[:-1])
    for model in (ExplicitModel(mdp=mdp, rewards=rewards),
                  ExplicitModel(mdp=chain, rewards=rewards | {"r": RewardStructure(
                      state=rewards["r"].state)}, kind="dtmc")):
        import tempfile
        with tempfile.NamedTemporaryFile("w", suffix=".drn", delete=False) as f:
            f.write(write_drn(model))
        storm = stormpy.build_model_from_drn(f.name)
        dtmc = model.kind == "dtmc"
        queries = ['R{"r"}=? [F "target"]', 'R{"r"}=? [Cdiscount=0.9]'] if dtmc else \
            ['R{"r"}max=? [F "target"]', 'R{"r"}min=? [F "target"]',
             'R{"r"}max=? [Cdiscount=0.9]', 'R{"r"}min=? [Cdiscount=0.9]']
        for text in queries:
            query = parse_property(text)
            exact = check(model, query, numerics=Numerics("exact"))
            found = check(model, query, numerics=Numerics("interval", 1e-9))
            result = stormpy.model_checking(storm, stormpy.parse_properties(text)[0],
                                            environment=storm_environment())
            theirs = result.get_value(storm.initial_states[0])
            if np.isinf(exact.value):
                assert np.isinf(found.value) and np.isinf(theirs)
                continue
            assert exact.value == pytest.approx(theirs, rel=1e-8, abs=1e-9)
            scale = max(1.0, float(np.max(np.abs(found.values[np.isfinite(found.values)]))))
            assert found.bound <= 1e-9 * scale * 1.0001
            assert found.lower - 1e-12 <= exact.value <= found.upper + 1e-12


def test_auto_solves_exactly_where_iteration_is_slow():
    """A long random walk mixes in ~n^2 sweeps; its LU stays sparse. ``auto`` hands the
    walk's block to an exact solve after a few dozen sweeps and proves bounds around it:
    ``exact``'s numbers within the bound, in a few dozen sweeps, not millions."""
    from rtplan.mdp.explicit import ExplicitModel, RewardStructure
    from rtplan.mdp.props.check import Numerics, check
    from rtplan.mdp.props.parse import parse_property
    n = 3000
    inner = np.arange(1, n - 1)
    row_state = np.concatenate([[0], np.repeat(inner, 2), [n - 1]])
    row_action = np.concatenate([[0], np.tile([0, 1], inner.size), [0]])
    up = np.tile([0.49, 0.51], inner.size)
    succ = np.concatenate([[0], np.column_stack([row_state[1:-1] + 1,
                                                 row_state[1:-1] - 1]).ravel(), [n - 1]])
    probs = np.concatenate([[1.0], np.column_stack([up, 1 - up]).ravel(), [1.0]])
    entry_row = np.concatenate([[0], np.repeat(np.arange(1, row_state.size - 1), 2),
                                [row_state.size - 1]])
    ends = np.zeros(n, dtype=bool)
    ends[[0, n - 1]] = True
    goal = np.zeros(n, dtype=bool)
    goal[-1] = True
    mdp = MDP.from_rows(row_state, row_action, entry_row, succ, probs, np.zeros(succ.size), n,
                        gamma=1.0, initial=n // 2, labels={"goal": goal, "ends": ends},
                        action_names=("a", "b"))
    model = ExplicitModel(mdp=mdp, rewards={"r": RewardStructure(state=np.ones(n))})
    for text in ('Pmax=? [F "goal"]', 'R{"r"}min=? [F "ends"]'):
        auto = check(model, parse_property(text))
        exact = check(model, parse_property(text), numerics=Numerics("exact"))
        assert exact.algorithm == "exact"
        assert abs(auto.value - exact.value) <= auto.bound * (1 + 1e-9)
        assert 0 < auto.bound <= 1e-9 * max(1.0, abs(exact.value)) * 1.0001
        assert "1 of its strongly connected blocks centred on an exact solve" in auto.method
        assert auto.iterations < 100


def leaky_blocks_model(seed: int, n_blocks: int, size: int, leak: float):
    """Random strongly connected blocks that leak slowly: each state has 1-3 rows of 2-3
    successors in its own block, and each row leaks ``leak`` of its mass (times a random
    factor in [0.5, 1.5]) to a random later block, a goal or a trap; a reward per state in
    [0.5, 2]. Returns an :class:`~rtplan.mdp.explicit.ExplicitModel` with labels "goal"
    and "done" (goal or trap)."""
    from rtplan.mdp.explicit import ExplicitModel, RewardStructure
    rng = np.random.default_rng(seed)
    n = n_blocks * size + 2                       # then the goal, then the trap
    goal, trap = n - 2, n - 1
    row_state, actions, entry_row, succ, probs = [], [], [], [], []
    for s in range(n):
        if s >= goal:
            choices = [([s], [1.0])]
        else:
            block = s // size
            inside = np.arange(block * size, (block + 1) * size)
            later = np.concatenate([np.arange((block + 1) * size, n_blocks * size),
                                    [goal, trap]])
            choices = []
            for _ in range(int(rng.integers(1, 4))):
                stay = rng.choice(inside, size=int(rng.integers(2, 4)), replace=False)
                out = leak * rng.uniform(0.5, 1.5)
                p = np.append(rng.dirichlet(np.ones(stay.size)) * (1 - out), out)
                choices.append((np.append(stay, rng.choice(later)).tolist(), p.tolist()))
        for a, (targets, p) in enumerate(choices):
            entry_row += [len(row_state)] * len(targets)
            row_state.append(s)
            actions.append(a)
            succ += targets
            probs += p
    labels = {"goal": np.arange(n) == goal, "done": np.arange(n) >= goal}
    mdp = MDP.from_rows(np.array(row_state), np.array(actions), np.array(entry_row),
                        np.array(succ), np.array(probs), np.zeros(len(succ)), n, gamma=1.0,
                        initial=0, labels=labels, action_names=("a", "b", "c"))
    return ExplicitModel(mdp=mdp, rewards={"r": RewardStructure(
        state=np.where(np.arange(n) < goal, rng.uniform(0.5, 2.0, n), 0.0))})


@settings(max_examples=10, deadline=None)
@given(st.integers(0, 2**31 - 1))
@example(3528445)
def test_slowly_leaking_blocks_are_solved_exactly_and_proven(seed):
    """Blocks that leak 3e-5 to 1e-3 of their mass a step need ~ln(1e9) / leak sweeps (2e4
    to 7e5) to prove 1e-9 by iteration; ``auto`` hands each to an exact solve after a few
    dozen and proves bounds around it. The bounds hold the exact answer (policy iteration on
    the whole model) and Storm's sound one, in every state, for the probabilities and the
    expected rewards."""
    import stormpy

    from rtplan.mdp import reach
    from rtplan.mdp.props.check import Numerics, check
    from rtplan.mdp.props.parse import parse_property
    rng = np.random.default_rng(seed)
    model = leaky_blocks_model(seed, int(rng.integers(3, 8)), int(rng.integers(30, 120)),
                               10.0 ** rng.uniform(-4.5, -3))
    storm = storm_mdp(model.mdp, labels=("init", "goal"))
    centred = 0
    for text in ('Pmax=? [F "goal"]', 'Pmin=? [F "goal"]', 'R{"r"}max=? [F "done"]',
                 'R{"r"}min=? [F "done"]'):
        query = parse_property(text)
        with pytest.MonkeyPatch.context() as patch:
            # ``auto`` would solve so few undecided states exactly as a whole
            patch.setattr(reach, "EXACT_LIMIT", 10)
            auto = check(model, query)
        exact = check(model, query, numerics=Numerics("exact"))
        # a strategy may leave the blocks faster than they leak (seed 3528445: Pmax proven
        # by 190 sweeps alone); the others then stall and are solved
        centred += "centred on an exact solve" in auto.method
        assert auto.iterations < 1000    # iterated alone: ~ln(1e9) / leak, 2e4 to 7e5
        scale = max(1.0, float(np.max(np.abs(exact.values))))
        assert 0 < auto.bound <= 1e-9 * scale * 1.0001
        assert np.all(np.abs(auto.values - exact.values) <= auto.half + 1e-12 * scale)
        if text.startswith("P"):
            result = stormpy.model_checking(storm, stormpy.parse_properties(text)[0],
                                            environment=storm_environment())
            theirs = np.array([result.get_value(s) for s in range(model.mdp.n_states)])
            assert np.all(np.abs(auto.values - theirs) <= auto.bound + 1e-9)
    assert centred >= 3


def biased_walk_model(m: int, seed: int):
    """A walk on states 0..m-1 and a goal, two rows per state that step left (from 0: into
    the goal) with probability in [0.4, 0.6] and right otherwise (from m-1: back), a reward
    per state in [0.5, 2]: one strongly connected block that leaks at one state only."""
    from rtplan.mdp.explicit import ExplicitModel, RewardStructure
    rng = np.random.default_rng(seed)
    left = rng.uniform(0.4, 0.6, (m, 2))
    state = np.repeat(np.arange(m), 2)
    back = np.where(state == 0, m, state - 1)
    ahead = np.where(state == m - 1, m - 2, state + 1)
    rows = 2 * m
    mdp = MDP.from_rows(np.append(state, m), np.append(np.tile([0, 1], m), 0),
                        np.append(np.repeat(np.arange(rows), 2), rows),
                        np.append(np.stack([back, ahead], axis=1).ravel(), m),
                        np.append(np.stack([left.ravel(), 1 - left.ravel()], axis=1).ravel(),
                                  1.0),
                        np.zeros(2 * rows + 1), m + 1, gamma=1.0, initial=m - 1,
                        labels={"goal": np.arange(m + 1) == m}, action_names=("a", "b"))
    return ExplicitModel(mdp=mdp, rewards={"r": RewardStructure(
        state=np.append(rng.uniform(0.5, 2.0, m), 0.0))})


def test_a_block_whose_proof_the_rounding_defeats_is_taken_as_solved(monkeypatch):
    """On a walk of 6,000 states that leaks only at one end, the guesses around the block's
    exact solve fail by the sweeps' rounding (the values are ~1e17, a state far from the
    leak does not fall within the sweeps a guess gets), and the iterate stands still.
    ``auto`` takes the exact solve as the block's values, where it is a fixpoint to 1e-12,
    saying so in the method, instead of iterating on without end; the answer is a fixpoint
    of the Bellman operator, checked here row by row."""
    from rtplan.mdp import reach
    from rtplan.mdp.props.check import check
    from rtplan.mdp.props.parse import parse_property
    walk = 6000
    model = biased_walk_model(walk, 0)
    monkeypatch.setattr(reach, "EXACT_LIMIT", 10)
    found = check(model, parse_property('R{"r"}max=? [F "goal"]'))
    assert "1 of them taken as solved" in found.method, found.method
    assert found.iterations < 1000
    mdp, v = model.mdp, found.values
    q = model.rewards["r"].per_row(mdp) + np.bincount(
        mdp.entry_row, weights=mdp.data * v[mdp.indices], minlength=mdp.n_rows)
    best = np.maximum.reduceat(q, mdp.row_start[:-1])
    inner = np.arange(mdp.n_states) < walk
    assert np.max(np.abs(best - v)[inner] / np.abs(v[inner])) <= reach.CERTIFY


@pytest.mark.parametrize("budget", ["BLOCK_FILL_BUDGET", "BLOCK_WORK_BUDGET"])
def test_a_block_too_large_to_factor_is_iterated_then_solved_by_gmres(monkeypatch, budget):
    """Where no block's LU fits the budget, of entries or of multiply-adds, ``auto`` iterates
    them; blocks that leak 1e-4 a step stall again, and are solved by GMRES with an
    incomplete LU, the same bounds around the exact answer proven in a few hundred sweeps
    (the iteration alone proves nothing in 1,000); where GMRES fails too, the iteration
    goes on, and ``auto`` ends in the exact solve of the whole."""
    from rtplan.mdp import reach
    from rtplan.mdp.props.check import Numerics, check
    from rtplan.mdp.props.parse import parse_property
    model = leaky_blocks_model(1, 2, 1100, 1e-4)
    query = parse_property('Pmax=? [F "goal"]')
    exact = check(model, query, numerics=Numerics("exact"))
    assert "centred on an exact solve" in check(model, query).method
    monkeypatch.setattr(reach, budget, 10)
    krylov = check(model, query)
    assert "by GMRES" in krylov.method and "exact solve" not in krylov.method
    assert reach.KRYLOV_STALL_SWEEPS < krylov.iterations < reach.AUTO_SWEEPS
    assert np.all(np.abs(krylov.values - exact.values) <= krylov.half + 1e-12)
    monkeypatch.setattr(reach, "KRYLOV_ACCEPT", 0.0)      # GMRES never gets there
    iterated = check(model, query)
    assert "centred" not in iterated.method and \
        f"had not settled in {reach.AUTO_SWEEPS} sweeps" in iterated.method
    assert np.all(np.abs(iterated.values - exact.values) <= iterated.half + 1e-12)


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 10**6), st.integers(2, 60), st.sampled_from(["local", "random"]))
def test_lu_cost_counts_an_lu_without_pivots(seed, n, kind):
    """The fill :func:`lu_cost` counts is SuperLU's in the natural order without pivots (its
    L keeps the unit diagonal too), and the work the multiply-adds of that elimination done
    densely, entry by entry; a limit stops the count past it."""
    from scipy.sparse import csc_array
    from scipy.sparse.linalg import splu

    from rtplan.mdp.graphloops import lu_cost
    rng = np.random.default_rng(seed)
    k = 3
    spread = rng.integers(-3, 4, (n, k)) if kind == "local" else rng.integers(0, n, (n, k))
    cols = np.clip(np.arange(n)[:, None] + spread, 0, n - 1) if kind == "local" else spread
    keep = rng.random((n, k)) < 0.8
    rows = np.repeat(np.arange(n), k).reshape(n, k)
    matrix = csc_array((np.concatenate([np.full(n, 2.0 * k), -rng.random(int(keep.sum()))]),
                        (np.concatenate([np.arange(n), rows[keep]]),
                         np.concatenate([np.arange(n), cols[keep]]))), shape=(n, n))
    matrix.sum_duplicates()
    matrix.sort_indices()
    fill, work = lu_cost(matrix.indptr.astype(np.int64), matrix.indices.astype(np.int64),
                         10**12, 10**12)
    lu = splu(matrix, permc_spec="NATURAL", diag_pivot_thresh=0.0, relax=1, panel_size=1)
    assert fill == lu.L.nnz + lu.U.nnz - n
    # the left-looking elimination on the pattern, column by column, densely
    pattern = matrix.toarray() != 0
    lower = np.zeros((n, n), dtype=bool)
    expected_fill, expected_work = 0, 0
    for j in range(n):
        column = pattern[:, j].copy()
        column[j] = True
        for i in range(j):              # rows above j in order: each reached adds L's column i
            if column[i]:
                column |= lower[:, i]
                expected_work += int(lower[:, i].sum()) + 1
        lower[j + 1:, j] = column[j + 1:]
        expected_fill += int(column.sum())
    assert (fill, work) == (expected_fill, expected_work)
    if fill > 1:
        stopped, _ = lu_cost(matrix.indptr.astype(np.int64), matrix.indices.astype(np.int64),
                             fill // 2, 10**12)
        assert fill // 2 < stopped <= fill


def test_a_block_whose_strategy_never_leaves_is_left_to_the_iteration():
    """The exact solve of a block starts from the rows greedy on the values outside it:
    for a minimum, a row that stays (reward 1, back to itself) beats one that leaves for a
    state worth 100, and that strategy's matrix is singular. The solve says so and leaves
    the values as they were."""
    from rtplan.mdp.reach import solve_block
    # states 0 and 1 form the block; 2 is worth 100; rows: 0 stays or goes to 1, 1 goes to
    # 0 or leaves to 2
    mdp = MDP.from_rows(np.array([0, 0, 1, 1, 2]), np.array([0, 1, 0, 1, 0]),
                        np.array([0, 1, 2, 3, 4]), np.array([0, 1, 0, 2, 2]),
                        np.ones(5), np.zeros(5), 3, gamma=1.0, initial=0)
    reward = np.array([1.0, 1.0, 1.0, 1.0, 0.0])
    values = np.array([5.0, 6.0, 100.0])
    assert not solve_block(mdp, reward, 1.0, np.ones(5, dtype=bool), False,
                           np.array([0, 1]), values)
    np.testing.assert_array_equal(values, [5.0, 6.0, 100.0])


def test_an_lu_is_affordable_on_a_chain_not_on_a_random_graph():
    """The fill-in bound that lets ``auto`` fall back to an exact solve: states times the
    bandwidth under reverse Cuthill-McKee."""
    from rtplan.mdp.reach import LU_BUDGET, lu_affordable
    rng = np.random.default_rng(0)
    n = 30_000
    succ = rng.integers(0, n, (n, 3))
    random = MDP.from_rows(np.arange(n), np.zeros(n, dtype=int), np.repeat(np.arange(n), 3),
                           succ.ravel(), np.full(3 * n, 1 / 3), np.zeros(3 * n), n, gamma=1.0,
                           initial=0)
    assert not lu_affordable(random, np.arange(n))
    chain_succ = np.column_stack([np.maximum(np.arange(n) - 1, 0),
                                  np.minimum(np.arange(n) + 1, n - 1)])
    chain = MDP.from_rows(np.arange(n), np.zeros(n, dtype=int), np.repeat(np.arange(n), 2),
                          chain_succ.ravel(), np.full(2 * n, 0.5), np.zeros(2 * n), n,
                          gamma=1.0, initial=0)
    assert lu_affordable(chain, np.arange(n))
    # and a small random part passes by its size alone
    assert lu_affordable(random, np.arange(LU_BUDGET // 10**4))


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 2**31 - 1), st.integers(2, 30), st.sampled_from([1.0, 0.9]))
def test_swept_rows_give_each_row_the_value_it_has_on_the_whole_model(seed, n, gamma):
    """The rows the proven iteration sweeps (:func:`swept_rows`): state i is the i-th of the
    states swept, in any order, with its allowed rows in their order; over a vector held
    at 0 outside those states, each row's plain value ``reward + gamma * P v`` in the copy
    is its value on the whole MDP with its self-loop solved, ``(reward + gamma * sum_{t !=
    s} P(t) v(t)) / (1 - gamma * P(s))``: exactly where it has no self-loop (then its
    entries and reward are the row's), to rounding where it has one, and a row that returns
    surely is kept as it is (its time to leave, ``unit``, infinite)."""
    from rtplan.mdp.reachloops import swept_rows
    mdp, _ = clustered_mdp(seed, n)
    rng = np.random.default_rng(seed)
    states = rng.permutation(n)[:int(rng.integers(1, n + 1))]
    allowed = rng.random(mdp.n_rows) < 0.7
    reward = rng.normal(size=mdp.n_rows)
    row_start, indptr, indices, data, swept_reward, unit = swept_rows(
        mdp.csr_arrays, reward, gamma, allowed, states)
    v = np.zeros(n)
    v[states] = rng.normal(size=states.size)
    row = 0
    for i, s in enumerate(states):
        own = [r for r in range(mdp.row_start[s], mdp.row_start[s + 1]) if allowed[r]]
        assert row_start[i + 1] - row_start[i] == len(own)
        for r in own:
            probs, targets = mdp.data[mdp.indptr[r]:mdp.indptr[r + 1]], \
                mdp.indices[mdp.indptr[r]:mdp.indptr[r + 1]]
            back = gamma * probs[targets == s].sum()
            entries = slice(indptr[row], indptr[row + 1])
            assert set(states[indices[entries]]) <= set(targets)
            copied = swept_reward[row] + gamma * sum(p * v[states[t]] for p, t in
                                                     zip(data[entries], indices[entries]))
            if back == 0.0:
                whole = sum(p * v[t] for p, t in zip(probs, targets))
                assert sum(p * v[states[t]] for p, t in zip(data[entries], indices[entries])) \
                    == whole
                assert swept_reward[row] == reward[r] and unit[row] == 1.0
            elif back < 1.0:
                assert i not in indices[entries]
                solved = (reward[r] + gamma * sum(p * v[t] for p, t in zip(probs, targets)
                                                  if t != s)) / (1.0 - back)
                assert copied == pytest.approx(solved, rel=1e-12, abs=1e-12)
                assert unit[row] == pytest.approx(1.0 / (1.0 - back), rel=1e-15)
            else:                       # returns surely: as it is
                assert np.isinf(unit[row]) and swept_reward[row] == reward[r]
                assert list(states[indices[entries]]) == [s]
            row += 1
    assert row == row_start[-1] == swept_reward.size


def test_self_loops_are_solved_within_a_sweep():
    """A state that returns to itself with probability p, at a discount close to 1: its
    Gauss-Seidel update solves the loop, so the proven iteration needs a few sweeps where a
    plain one needs ~log(precision) / log(gamma p) (thousands); the values are the closed
    forms, inside the proven bounds."""
    from rtplan.mdp.reach import verified_values
    gamma = 0.999
    # 0 -(0.9 back, 0.1 on)-> 1 (absorbing, reward 2 per step); 0 earns 1 per step;
    # 2 has two choices: stay (reward 0.5) or move to 1 (reward 0)
    mdp = MDP.from_rows(np.array([0, 1, 2, 2]), np.array([0, 0, 0, 1]),
                        np.array([0, 0, 1, 2, 3]), np.array([0, 1, 1, 2, 1]),
                        np.array([0.9, 0.1, 1.0, 1.0, 1.0]), np.zeros(5), 3, gamma=gamma,
                        initial=0)
    reward = np.array([1.0, 2.0, 0.5, 0.0])
    absorbed = 2.0 / (1 - gamma)
    for maximise, third in ((True, gamma * absorbed), (False, 0.5 / (1 - gamma))):
        found = verified_values(mdp, reward, gamma, np.arange(3),
                                np.ones(mdp.n_rows, dtype=bool), maximise)
        first = (1.0 + gamma * 0.1 * absorbed) / (1 - gamma * 0.9)
        truth = np.array([first, absorbed, max(third, 0.5 / (1 - gamma)) if maximise
                          else min(third, 0.5 / (1 - gamma))])
        assert np.all(found.lower <= truth + 1e-9) and np.all(truth - 1e-9 <= found.upper)
        assert found.values == pytest.approx(truth, rel=1e-9)
        assert found.iterations <= 5


def test_a_chain_of_components_is_solved_component_by_component():
    """States numbered as a breadth-first exploration numbers them, the target at the far
    end of 400 strongly connected layers: Gauss-Seidel in index order moves the values back
    one layer a sweep (hundreds of sweeps); solved downstream first, layer by layer, it
    needs the work of a few sweeps. The bounds hold the exact answer."""
    rng = np.random.default_rng(3)
    layers, width, n_choices = 400, 4, 2
    n = layers * width
    layer = np.arange(n) // width
    goal = layer == layers - 1
    trap = (rng.random(n) < 0.05) & ~goal
    trap[0] = False
    sink = goal | trap
    row_state = np.repeat(np.arange(n), n_choices)
    ahead = np.minimum(layer[row_state][:, None] + (rng.random((row_state.size, 3)) < 0.7),
                       layers - 1)
    succ = ahead * width + rng.integers(0, width, (row_state.size, 3))
    succ[sink[row_state]] = row_state[sink[row_state], None]
    probs = rng.dirichlet(np.ones(3), row_state.size)
    mdp = MDP.from_rows(row_state, np.tile(np.arange(n_choices), n),
                        np.repeat(np.arange(row_state.size), 3), succ.ravel(), probs.ravel(),
                        np.zeros(succ.size), n, gamma=1.0, initial=0, labels={"goal": goal},
                        action_names=("a", "b"))
    for maximise in (True, False):
        exact = reach_probability(mdp, goal, maximise, "exact")
        for method in ("optimistic", "interval"):
            found = reach_probability(mdp, goal, maximise, method)
            assert np.all(found.lower <= exact.values + 1e-12)
            assert np.all(exact.values <= found.upper + 1e-12)
            assert found.bound <= 1e-9
            assert found.iterations <= 40, found.method


def test_a_guessed_bound_is_swept_on_while_it_settles_and_given_up_when_it_cannot():
    """A bound's moves (the wrong way) sweep by sweep: within its width it gets the first
    four sweeps whatever they do; after them, more only while the moves, shrinking as in
    the last sweep, would reach the rounding in the sweeps left; a move beyond the width
    ends it at once."""
    from rtplan.mdp.reachloops import ROUNDING, VERIFY_MOST, VERIFY_SWEEPS, sweeps_again
    width = 1e-9
    assert VERIFY_SWEEPS < VERIFY_MOST
    for k in range(VERIFY_SWEEPS - 1):
        assert sweeps_again(0.5 * width, 0.1 * width, k, width)      # rising, but early
        assert not sweeps_again(2 * width, np.inf, k, width)         # beyond the width
    last = VERIFY_SWEEPS - 1
    # the long-run minimum's lower bound at 10^5 states: 1.6e-10, 6.7e-11, 2.4e-11, 4.7e-14
    assert sweeps_again(4.7e-14, 2.4e-11, last, width)
    # halving from 1e-10 would need ~19 more sweeps to reach the rounding
    assert not sweeps_again(1e-10, 2e-10, last, width)
    assert not sweeps_again(1e-12, 1e-12, last, width)             # not shrinking
    left = VERIFY_MOST - last - 1                  # reaches the rounding just in time, or not
    ratio = 0.01
    change = ROUNDING / ratio ** left
    assert change < 1e-6
    assert sweeps_again(0.99 * change, 0.99 * change / ratio, last, 1e-6)
    assert not sweeps_again(1.01 * change, 1.01 * change / ratio, last, 1e-6)
    assert not sweeps_again(1e-20, 1e-19, VERIFY_MOST - 1, width)   # none left


def test_a_chains_next_shaped_guess_waits_until_its_width_should_fit():
    """A shaped guess 16 times too wide, then one 4 times too wide two sweeps later: the
    width halves a sweep, so the next is tried 2 sweeps on; with no earlier guess, or one
    that was no wider, nothing is predicted and the next waits only as any guess does."""
    from rtplan.mdp.reachloops import shaped_wait
    assert shaped_wait(4.0, 16.0, 2) == 2
    assert shaped_wait(4.0 * (1 + 1e-9), 16.0, 2) == 3        # rounded up, not down
    assert shaped_wait(1.5, 6.0, 1) == 1
    assert shaped_wait(4.0, 0.0, 2) == 0
    assert shaped_wait(4.0, 3.0, 2) == 0
    assert shaped_wait(4.0, 16.0, 0) == 0
    assert shaped_wait(0.5, 16.0, 2) == 0
