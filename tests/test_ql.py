"""Q-learning: the update rules, sampling from the compiled model, reproducibility, and what
the learners find."""

import dataclasses

import numpy as np
import pytest

from helpers import random_pwd_model
from rtplan import compile_model, load_model
from rtplan.evaluate import evaluate, strategy_rows
from rtplan.exact import solve_exact
from rtplan.ql import kernel
from rtplan.ql.arrays import sim_arrays
from rtplan.ql.protocol import ProtocolSettings, env_tuple, run_protocol, streams

SHORT = ProtocolSettings(epochs=60, episodes=30, last_n=300, top_runs=200)


@pytest.fixture(scope="module")
def bundled():
    return compile_model(load_model("yuan2021"), "R1")


def test_alias_tables_reproduce_every_row(bundled):
    sim = sim_arrays(bundled)
    mdp = bundled.mdp
    rebuilt = np.zeros(mdp.indices.size)
    n = np.repeat(np.diff(mdp.indptr), np.diff(mdp.indptr)).astype(float)
    np.add.at(rebuilt, np.arange(rebuilt.size), sim.keep / n)
    np.add.at(rebuilt, sim.alias, (1.0 - sim.keep) / n)
    np.testing.assert_allclose(rebuilt, mdp.data, atol=1e-12)
    # aliases stay inside their row
    row = mdp.entry_row
    assert (row[sim.alias] == row).all()


def session_log(aug, variant, seed, epsilon=0.3):
    """One learning session with its per-round log and trajectory."""
    sim = sim_arrays(aug)
    K = sim.choice_after
    q = np.random.default_rng(seed).normal(size=(sim.n_pwd * (K if variant == 2 else 1),
                                                 sim.n_actions))
    before = q.copy()
    log = np.full((sim.horizon, 4), -1, dtype=np.int64)
    traj = np.full((sim.horizon, 5), -1, dtype=np.int64)
    rng, _ = streams(seed)
    kernel.session(env_tuple(sim), sim.initial, sim.horizon, sim.gamma, K, sim.reset, q,
                   variant, 0.5, epsilon, True, kernel.EPS_GREEDY, np.zeros((1, 1), np.int64),
                   False, rng, log, traj)
    rounds = int((traj[:, 0] >= 0).sum())
    return sim, before, q, log[:rounds], traj[:rounds]


@pytest.mark.parametrize("seed", range(12))
def test_revised_update_credits_the_previous_pair_exactly_when_the_choice_is_forced(seed):
    aug = compile_model(random_pwd_model(seed, 30, 4, 2), "R1")
    sim, before, after, log, traj = session_log(aug, kernel.REVISED, seed)
    forced_seen = 0
    last_pair = None
    touched = set()
    for t in range(len(traj)):
        step, s, k, a, outcome = traj[t]
        if a == sim.n_actions:                       # the forced choice
            forced_seen += 1
            assert log[t, 1] == 1
            expected = last_pair if last_pair is not None else (-1, -1)
            assert tuple(log[t, 2:]) == expected
        else:
            assert log[t, 1] == 0 and tuple(log[t, 2:]) == (s, a)
            last_pair = (s, a)
        if log[t, 2] >= 0:
            touched.add(tuple(log[t, 2:]))
    changed = {tuple(ix) for ix in np.argwhere(after != before)}
    assert changed <= touched                        # nothing else moved
    if seed == 0:
        assert forced_seen > 0


@pytest.mark.parametrize("seed", range(6))
def test_standard_and_counter_aware_do_not_credit_the_forced_step(seed):
    aug = compile_model(random_pwd_model(seed, 30, 4, 2), "R1")
    for variant in (kernel.STANDARD, kernel.COUNTER):
        sim, before, after, log, traj = session_log(aug, variant, seed)
        K = sim.choice_after
        for t in range(len(traj)):
            step, s, k, a, outcome = traj[t]
            if a == sim.n_actions:
                assert tuple(log[t, 2:]) == (-1, -1)
            else:
                q = s * K + k if variant == kernel.COUNTER else s
                assert tuple(log[t, 2:]) == (q, a)


def test_revised_update_arithmetic_on_a_scripted_session():
    """A two-round session by hand: an action into a bad moment (k reaches 2 in one step with
    choice_after=1), then the forced choice. With alpha=1 the revised rule sets
    Q(s0, a0) = r_choice + gamma * max_a Q(s2, a) after first setting it by the ordinary rule."""
    model = random_pwd_model(4, 2, 1, 1, gamma=0.9, sparsity=0.0)
    # make every learnable action lead to NR-Neg-No (bad) and the choice always continue
    bad = model.state_names.index("NR-Neg-No")
    P = np.zeros_like(model.transitions)
    P[:, :, bad] = 1.0
    choice = np.tile([0.0, 1.0, 0.0], (model.n_states, 1))
    model = dataclasses.replace(model, transitions=P, choice=choice)
    aug = compile_model(model, "R1")
    sim = sim_arrays(aug)
    R = model.reward_table("R1")
    q = np.arange(sim.n_pwd * sim.n_actions, dtype=float).reshape(sim.n_pwd, sim.n_actions) / 10
    start = model.initial
    rng, _ = streams(1)
    log = np.full((2, 4), -1, dtype=np.int64)
    traj = np.full((2, 5), -1, dtype=np.int64)
    q0 = q.copy()
    kernel.session(env_tuple(sim), sim.initial, 2, 0.9, 1, sim.reset, q, kernel.REVISED, 1.0,
                   0.0, True, kernel.EPS_GREEDY, np.zeros((1, 1), np.int64), False, rng, log,
                   traj)
    a0 = int(np.argmax(q0[start]))
    assert traj[0, 3] == a0 and traj[1, 3] == sim.n_actions
    # round 0, ordinary: Q(s0, a0) = R(a0, bad) + gamma max Q(bad)
    first = R[a0, bad] + 0.9 * q0[bad].max()
    # round 1, forced (continue: stays in `bad`, truncated afterwards -> bootstrap):
    # Q(s0, a0) = R(choice, bad) + gamma max Q(bad)
    second = R[model.n_actions, bad] + 0.9 * q0[bad].max()
    assert first != second
    assert q[start, a0] == pytest.approx(second)
    changed = np.argwhere(q != q0)
    assert [tuple(c) for c in changed] == [(start, a0)]


def tiny_model():
    """easy always leads to RR-Pos-No, every other action to NR-Neg-Yes: the optimum is easy
    in every state, whatever the rewards of the paper say."""
    model = load_model("yuan2021")
    good, bad = model.state_names.index("RR-Pos-No"), model.state_names.index("NR-Neg-Yes")
    P = np.zeros_like(model.transitions)
    P[:, :, bad] = 0.9
    P[:, :, good] = 0.1
    easy = model.actions.index("easy")
    P[easy] = 0.0
    P[easy, :, good] = 0.9
    P[easy, :, bad] = 0.1
    return dataclasses.replace(model, transitions=P, family=None), easy


@pytest.mark.parametrize("variant", ["revised", "standard", "counter-aware"])
def test_every_variant_learns_the_known_optimum_of_a_tiny_model(variant):
    model, easy = tiny_model()
    aug = compile_model(model, "R1")
    optimum = solve_exact(model, "R1")
    reached = optimum.reachable()
    for state, ks in reached.items():
        for k in ks:
            assert optimum.strategy()[state][str(k)] == "easy"
    # NR-Neu-No is visited about once a session: it needs a few hundred epochs to settle
    result = run_protocol(aug, variant, seed=3,
                          settings=dataclasses.replace(SHORT, epochs=300))
    for s, state in enumerate(model.state_names):
        for k in reached[state]:
            assert result.best.policy[s, k] == easy, (state, k)


def test_revised_ql_is_close_to_the_exact_optimum_on_the_bundled_model(bundled):
    """Measured over seeds 0-7 (paper protocol, R1): pi*' of revised QL is 2.0 % below the
    optimum in discounted value on average, 4.0 % at worst; asserted with margin at 6 %. Its
    Monte Carlo returns agree with its exact evaluation within their confidence interval."""
    result = run_protocol(bundled, "revised", seed=11)
    exact_opt = solve_exact(bundled.model, "R1").value
    ev = evaluate(bundled, strategy_rows(bundled, result.best.policy))
    gap = (exact_opt - ev.value) / abs(exact_opt)
    assert 0 <= gap < 0.06
    sim = sim_arrays(bundled)
    _, eval_rng = streams(99)
    g, gd, _ = kernel.run_policy(env_tuple(sim), sim.initial, sim.horizon, sim.gamma,
                                 sim.choice_after, sim.reset, result.best.policy,
                                 kernel.POLICY, 40_000, eval_rng, 0)
    for sample, exact in ((g, ev.value_undiscounted), (gd, ev.value)):
        se = sample.std(ddof=1) / np.sqrt(sample.size)
        assert abs(sample.mean() - exact) < 4.5 * se


def test_random_strategy_sessions_agree_with_exact_evaluation(bundled):
    from rtplan.evaluate import uniform_random
    sim = sim_arrays(bundled)
    _, eval_rng = streams(5)
    g, gd, _ = kernel.run_policy(env_tuple(sim), sim.initial, sim.horizon, sim.gamma,
                                 sim.choice_after, sim.reset, np.zeros((1, 1), np.int64),
                                 kernel.RANDOM, 40_000, eval_rng, 0)
    ev = evaluate(bundled, uniform_random(bundled))
    for sample, exact in ((g, ev.value_undiscounted), (gd, ev.value)):
        se = sample.std(ddof=1) / np.sqrt(sample.size)
        assert abs(sample.mean() - exact) < 4.5 * se


def test_same_seed_same_numbers_and_evaluation_does_not_change_learning(bundled):
    a = run_protocol(bundled, "revised", 7, SHORT)
    b = run_protocol(bundled, "revised", 7, SHORT)
    for field in ("q", "train_returns", "greedy_returns", "random_returns", "qsum",
                  "last_policies", "trajectories"):
        np.testing.assert_array_equal(getattr(a, field), getattr(b, field))
    c = run_protocol(bundled, "revised", 8, SHORT)
    assert not np.array_equal(a.q, c.q)
    fewer = run_protocol(bundled, "revised", 7, dataclasses.replace(SHORT, greedy_runs=3))
    np.testing.assert_array_equal(fewer.q, a.q)
    np.testing.assert_array_equal(fewer.train_returns, a.train_returns)
    assert not np.array_equal(fewer.greedy_returns, a.greedy_returns)


def test_trajectories_follow_the_rules(bundled):
    result = run_protocol(bundled, "revised", 2, SHORT)
    A = bundled.model.n_actions
    for traj in result.trajectories:
        rows = traj[traj[:, 0] >= 0]
        assert (rows[:, 0] == np.arange(len(rows))).all()
        for prev, row in zip(rows, rows[1:]):
            if row[3] == A:                          # a choice is offered only after K bad
                assert row[2] == bundled.choice_after
        for row in rows:
            assert (row[4] >= 0) == (row[3] == A)


def test_settings_are_checked(bundled):
    with pytest.raises(ValueError, match="greedy_after"):
        run_protocol(bundled, "revised", 0, dataclasses.replace(SHORT, greedy_after=99))
    with pytest.raises(ValueError, match="unknown variant"):
        run_protocol(bundled, "sarsa", 0, SHORT)
