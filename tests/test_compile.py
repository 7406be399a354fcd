"""The compiled augmented MDP follows the rules of the semantics, on random PwD models."""

from collections import defaultdict

import networkx as nx
import numpy as np
import pytest
from helpers import random_pwd_model
from hypothesis import given
from hypothesis import strategies as st

from rtplan import compile_model
from rtplan.mdp import backward_induction, linear_program, policy_iteration, value_iteration
from rtplan.mdp.graph import layers_from_edges
from rtplan.mdp.tabular import Layout, Tabular
from rtplan.pwd.evaluate import evaluate
from rtplan.pwd.forms import ABSORB
from rtplan.pwd.simulate import simulate
from rtplan.strategies.rows import strategy_rows

seeds = st.integers(0, 2**31 - 1)
episodes = st.tuples(st.integers(1, 9), st.integers(1, 4), st.integers(1, 3))


def expected_rows(model, R, s, k, m, form):
    """The rows of augmented state (s, k, m), derived from the rules, as
    {action: {target: (prob, reward)}} with targets ('pwd', s, k, m) / 'stopped' / 'ended'."""
    S, A, K = model.n_states, model.n_actions, model.episode.choice_after
    M = model.episode.max_triggers
    bad = model.masks()["bad"]
    m_next = m if form == "episodic" else 1
    rows = {}
    if k < K:
        for a in range(A):
            dist = defaultdict(lambda: [0.0, None])
            for s2 in range(S):
                p = model.transitions[a, s, s2]
                if p > 0:
                    target = ("pwd", s2, k + 1 if bad[s2] else 0, m_next)
                    dist[target][0] += p
                    dist[target][1] = R[a, s2]
            rows[a] = {t: tuple(v) for t, v in dist.items()}
    else:
        stop, cont, change = model.choice[s]
        if form == "episodic":
            change_to = "ended" if m == M else ("pwd", model.change_to, 0, m + 1)
        else:
            change_to = ("pwd", model.change_to, 0, 1)
        dist = {}
        for target, p, r in (("stopped", stop, model.stop_reward),
                             (("pwd", s, 1, m_next), cont, R[A, s]),
                             (change_to, change, R[A, model.change_to])):
            if p > 0:
                dist[target] = (p, r)
        rows[A] = dist
    return rows


def compiled_rows(aug, x):
    mdp = aug.mdp
    out = {}
    for r in range(mdp.row_start[x], mdp.row_start[x + 1]):
        dist = {}
        for j in range(mdp.indptr[r], mdp.indptr[r + 1]):
            y = mdp.indices[j]
            target = ("stopped" if y == aug.stopped else "ended" if aug.terminal[y]
                      else ("pwd", aug.pwd[y], aug.k[y], aug.m[y]))
            assert target not in dist, "a row lists one target twice"
            dist[target] = (mdp.data[j], mdp.entry_reward[j])
        out[mdp.row_action[r]] = dist
    return out


@given(seeds, episodes, st.sampled_from(["episodic", "stationary"]))
def test_rows_follow_the_rules(seed, episode, form):
    rounds, triggers, choice_after = episode
    model = random_pwd_model(seed, rounds, triggers, choice_after)
    aug = compile_model(model, "R2", form)
    R = model.reward_table("R2")
    K = choice_after
    M = triggers if form == "episodic" else 1
    assert aug.n_states == model.n_states * (K + 1) * M + (2 if form == "episodic" else 1)
    for x in range(aug.n_states):
        if aug.terminal[x]:
            rows = compiled_rows(aug, x)
            name = "stopped" if x == aug.stopped else "ended"
            assert rows == {ABSORB: {name: (1.0, 0.0)}}
            continue
        s, k, m = aug.pwd[x], aug.k[x], aug.m[x]
        got, want = compiled_rows(aug, x), expected_rows(model, R, s, k, m, form)
        assert got.keys() == want.keys()
        for a in want:
            assert got[a].keys() == want[a].keys()
            for target in want[a]:
                assert got[a][target] == pytest.approx(want[a][target], abs=1e-15)
    sums = np.add.reduceat(aug.mdp.data, aug.mdp.indptr[:-1])
    np.testing.assert_allclose(sums, 1.0, atol=1e-12)
    # labels say what the PwD state is
    masks = model.masks()
    for name in ("bad", "negative", "confused", "relevant"):
        live = aug.pwd >= 0
        np.testing.assert_array_equal(aug.mdp.labels[name][live], masks[name][aug.pwd[live]])
        assert not aug.mdp.labels[name][~live].any()
    assert aug.mdp.initial == aug.state(model.initial, 0, 1)


@given(seeds, episodes)
def test_layers_are_exactly_the_states_reached(seed, episode):
    model = random_pwd_model(seed, *episode)
    aug = compile_model(model)
    mdp = aug.mdp
    # brute force: follow every positive-probability transition, one round at a time
    frontier = {mdp.initial}
    for t in range(aug.horizon + 1):
        assert set(np.flatnonzero(aug.layers[t])) == frontier
        frontier = {int(mdp.indices[j]) for x in frontier
                    for r in range(mdp.row_start[x], mdp.row_start[x + 1])
                    for j in range(mdp.indptr[r], mdp.indptr[r + 1])}
    # the unrolled MDP holds the reachable states only (networkx agrees)
    unrolled = aug.unroll()
    g = nx.DiGraph()
    src = unrolled.row_state[unrolled.entry_row]
    g.add_edges_from(zip(src.tolist(), unrolled.indices.tolist()))
    g.add_nodes_from(range(unrolled.n_states))
    reached = nx.descendants(g, unrolled.initial) | {unrolled.initial}
    live_count = unrolled.n_states - 2
    assert set(range(live_count)) <= reached


@given(seeds)
def test_the_tabular_fast_paths_layers_equal_the_generic_forward_layers(seed):
    rng = np.random.default_rng(seed)
    n, S, C = int(rng.integers(3, 40)), int(rng.integers(1, 5)), int(rng.integers(1, 4))
    states = rng.permutation(n)
    n_choice = int(rng.integers(0, n - 1))
    n_fixed = int(rng.integers(0, n - n_choice - 1))
    choice, fixed = states[:n_choice], states[n_choice:n_choice + n_fixed]
    absorbing = states[n_choice + n_fixed:]
    layout = Layout(choice=choice, cls=rng.integers(0, C, n_choice),
                    succ=rng.integers(0, n, (n_choice, S)), fixed=fixed,
                    fixed_targets=rng.integers(0, n, (n_fixed, 3)),
                    fixed_first=np.ones(n_fixed, dtype=bool), rgroup=np.zeros(C, dtype=int),
                    target=int(absorbing[0]), n=n, initial=int(states[0]))
    support, fixed_support = rng.random((C, S)) < 0.6, rng.random((n_fixed, 3)) < 0.6
    start = rng.random(n) < 0.3
    horizon = int(rng.integers(1, 12))
    got = Tabular.layers(layout, start, horizon, support, fixed_support, absorbing)
    i, j = np.nonzero(support[layout.cls])
    f, e = np.nonzero(fixed_support)
    src = np.concatenate([choice[i], fixed[f], absorbing])
    dst = np.concatenate([layout.succ[i, j], layout.fixed_targets[f, e], absorbing])
    assert np.array_equal(got, layers_from_edges(n, src, dst, start, horizon))


@given(seeds, episodes, st.sampled_from([0.8, 0.95]))
def test_backward_induction_equals_the_unrolled_mdp_solved_three_ways(seed, episode, gamma):
    model = random_pwd_model(seed, *episode, gamma=gamma)
    aug = compile_model(model, "R1")
    bi = backward_induction(aug.mdp, aug.horizon)
    unrolled = aug.unroll()
    t_of, x_of = np.nonzero(aug.live)
    want = bi.values[t_of, x_of]
    for sol in (policy_iteration(unrolled), value_iteration(unrolled, precision=1e-10),
                linear_program(unrolled)):
        np.testing.assert_allclose(sol.values[:t_of.size], want, atol=1e-6)
        assert sol.values[unrolled.initial] == pytest.approx(bi.values[0, aug.mdp.initial],
                                                             abs=1e-6)


@given(seeds, episodes)
def test_stationary_form_solved_three_ways(seed, episode):
    model = random_pwd_model(seed, *episode, gamma=0.9)
    aug = compile_model(model, "R1", "stationary")
    pi = policy_iteration(aug.mdp)
    np.testing.assert_allclose(value_iteration(aug.mdp, precision=1e-10).values, pi.values,
                               atol=1e-6)
    np.testing.assert_allclose(linear_program(aug.mdp).values, pi.values, atol=1e-6)
    # evaluating the optimal strategy exactly gives its value
    assert evaluate(aug, pi.policy).value == pytest.approx(pi.values[aug.mdp.initial], abs=1e-8)


def backward_evaluation(aug, rows, reward, gamma):
    """Value from the start of a fixed strategy, by the backward recursion (independent of the
    forward propagation that `evaluate` uses)."""
    v = np.zeros(aug.n_states)
    for t in range(aug.horizon - 1, -1, -1):
        chosen = rows[t] if rows.ndim == 2 else rows
        v = reward[chosen] + gamma * aug.mdp.expect(v, chosen)
    return v[aug.mdp.initial]


@given(seeds, episodes, st.integers(0, 5))
def test_exact_evaluation_forward_equals_backward(seed, episode, action):
    model = random_pwd_model(seed, *episode)
    aug = compile_model(model, "R1")
    mdp = aug.mdp
    terminal = mdp.labels["stopped"] | mdp.labels["ended"]
    to_stop = mdp.expect(mdp.labels["stopped"].astype(float)) * ~terminal[mdp.row_state]
    live = (~terminal[mdp.row_state]).astype(float)
    for rows in (strategy_rows(aug, np.full(model.n_states, action)),
                 backward_induction(mdp, aug.horizon).policy):
        ev = evaluate(aug, rows)
        assert ev.value == pytest.approx(backward_evaluation(aug, rows, mdp.reward, mdp.gamma),
                                         abs=1e-9)
        assert ev.value_undiscounted == pytest.approx(
            backward_evaluation(aug, rows, mdp.reward, 1.0), abs=1e-9)
        assert ev.p_stop == pytest.approx(backward_evaluation(aug, rows, to_stop, 1.0), abs=1e-12)
        assert ev.expected_rounds == pytest.approx(backward_evaluation(aug, rows, live, 1.0),
                                                   abs=1e-9)
        assert 0 <= ev.bad_share <= 1 and 0 <= ev.p_stop <= 1
        assert ev.expected_good <= ev.expected_rounds + 1e-12


def test_strategies_over_pwd_states_and_over_k():
    model = random_pwd_model(5, 6, 2, 2)
    aug = compile_model(model)
    by_state = strategy_rows(aug, np.arange(model.n_states) % model.n_actions)
    by_k = strategy_rows(aug, np.stack([np.arange(model.n_states) % model.n_actions] * 2, 1))
    np.testing.assert_array_equal(by_state, by_k)
    names = strategy_rows(aug, np.array(["easy"] * model.n_states))
    forced = aug.mdp.labels["forced"]
    assert (aug.mdp.row_action[names][forced] == model.n_actions).all()
    assert (aug.mdp.row_action[names][(aug.pwd >= 0) & ~forced] == 0).all()
    with pytest.raises(ValueError, match="unknown action"):
        strategy_rows(aug, np.array(["shout"] * model.n_states))


def test_monte_carlo_agrees_with_exact_evaluation():
    """Sessions sampled from the compiled arrays agree with exact evaluation within their
    confidence intervals (4.5 standard errors: a false alarm about once in 10^5 runs)."""
    from rtplan import load_model
    model = load_model("yuan2021")
    aug = compile_model(model, "R1")
    for rows in (backward_induction(aug.mdp, aug.horizon).policy,
                 strategy_rows(aug, np.full(model.n_states, 2))):
        ev = evaluate(aug, rows)
        sessions = simulate(aug, rows, n=40_000, seed=12345)
        for sample, exact in ((sessions.returns, ev.value),
                              (sessions.returns_undiscounted, ev.value_undiscounted),
                              (sessions.rounds, ev.expected_rounds),
                              (sessions.stopped.astype(float), ev.p_stop)):
            se = sample.std(ddof=1) / np.sqrt(sample.size)
            assert abs(sample.mean() - exact) < 4.5 * se, (sample.mean(), exact, se)


def test_simulation_is_reproducible():
    model = random_pwd_model(3, 10, 3, 2)
    aug = compile_model(model)
    rows = backward_induction(aug.mdp, aug.horizon).policy
    a, b = simulate(aug, rows, 500, seed=9), simulate(aug, rows, 500, seed=9)
    np.testing.assert_array_equal(a.returns, b.returns)
    assert not np.array_equal(a.returns, simulate(aug, rows, 500, seed=10).returns)


def test_stationary_strategy_that_never_stops_has_infinite_rounds():
    import dataclasses
    model = random_pwd_model(2, 5, 2, 2, gamma=0.9)
    choice = np.array(model.choice)
    choice[:, 1] += choice[:, 0]
    choice[:, 0] = 0.0                          # the PwD never chooses to stop
    aug = compile_model(dataclasses.replace(model, choice=choice), "R1", "stationary")
    ev = evaluate(aug, strategy_rows(aug, np.zeros(model.n_states, dtype=int)))
    assert ev.p_stop == 0.0 and ev.expected_rounds == float("inf")
    assert np.isnan(ev.value_undiscounted) and np.isfinite(ev.value)


@given(seeds, episodes, st.sampled_from(["episodic", "stationary"]))
def test_successor_table_is_what_the_rows_use(seed, episode, form):
    model = random_pwd_model(seed, *episode)
    aug = compile_model(model, "R1", form)
    mdp = aug.mdp
    bad = model.masks()["bad"]
    for i, x in enumerate(aug.decision_states):
        for s2 in range(model.n_states):
            y = aug.successor[i, s2]
            assert aug.pwd[y] == s2
            assert aug.k[y] == (aug.k[x] + 1 if bad[s2] else 0)
            assert aug.m[y] == aug.m[x]
        for r in range(mdp.row_start[x], mdp.row_start[x + 1]):
            targets = mdp.indices[mdp.indptr[r]:mdp.indptr[r + 1]]
            assert set(targets) <= set(aug.successor[i])
