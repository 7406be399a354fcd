"""Q-learning: the update rules, sampling from the compiled model, reproducibility, and what
the learners find."""

import dataclasses

import numpy as np
import pytest
from helpers import random_pwd_model

from rtplan import compile_model, load_model
from rtplan.mdp.errors import ModelError
from rtplan.mdp.sampleloops import LANES
from rtplan.pwd.evaluate import evaluate
from rtplan.pwd.exact import solve_exact
from rtplan.ql import contract, loops
from rtplan.ql.arrays import sim_arrays
from rtplan.ql.learner import QLearner
from rtplan.ql.protocol import ProtocolSettings, play, q_rows, run_protocol, streams
from rtplan.strategies.rows import strategy_rows

SHORT = ProtocolSettings(epochs=60, episodes=30, last_n=300, top_runs=200)


@pytest.fixture(scope="module")
def bundled():
    return compile_model(load_model("yuan2021"), "R1")


def test_alias_tables_reproduce_every_row(bundled):
    sim = sim_arrays(bundled)
    mdp = bundled.mdp
    rebuilt = np.zeros(mdp.indices.size)
    n = np.repeat(np.diff(mdp.indptr), np.diff(mdp.indptr)).astype(float)
    np.add.at(rebuilt, np.arange(rebuilt.size), sim.env.keep / n)
    np.add.at(rebuilt, sim.env.alias, (1.0 - sim.env.keep) / n)
    np.testing.assert_allclose(rebuilt, mdp.data, atol=1e-12)
    # aliases stay inside their row
    row = mdp.entry_row
    assert (row[sim.env.alias] == row).all()


def session_log(aug, variant, seed, epsilon=0.3):
    """One learning session from random Q values, with its per-round log."""
    sim = sim_arrays(aug)
    K = sim.choice_after
    q = np.random.default_rng(seed).normal(size=(sim.n_pwd * (K if variant == 2 else 1),
                                                 sim.n_actions))
    before = q.copy()
    log = np.full((sim.horizon, len(contract.LOG_FIELDS)), -1, dtype=np.int64)
    rng, _ = streams(seed)
    offers = np.zeros((sim.n_pwd, 1))   # one forced row per state
    loops.learn(sim.env, q_rows(sim, variant), variant, q, offers, 0.5, epsilon, sim.initial,
                 sim.horizon, sim.gamma, rng, np.zeros((1, 2)), np.zeros(1), log)
    rounds = int((log[:, 0] >= 0).sum())
    assert (log[:rounds, 0] == np.arange(rounds)).all()
    return sim, before, q, log[:rounds]


@pytest.mark.parametrize("seed", range(12))
def test_revised_update_credits_the_previous_pair_exactly_when_the_choice_is_forced(seed):
    aug = compile_model(random_pwd_model(seed, 30, 4, 2), "R1")
    sim, before, after, log = session_log(aug, contract.REVISED, seed)
    forced_seen = 0
    last_pair = None
    touched = set()
    for _step, s, _k, a, cq, ca in log:
        if a == sim.n_actions:                       # the forced choice
            forced_seen += 1
            expected = last_pair if last_pair is not None else (-1, -1)
            assert (cq, ca) == expected
        else:
            assert (cq, ca) == (s, a)
            last_pair = (s, a)
        if cq >= 0:
            touched.add((cq, ca))
    changed = {tuple(ix) for ix in np.argwhere(after != before)}
    assert changed <= touched                        # nothing else moved
    if seed == 0:
        assert forced_seen > 0


@pytest.mark.parametrize("seed", range(6))
def test_standard_and_counter_aware_do_not_credit_the_forced_step(seed):
    aug = compile_model(random_pwd_model(seed, 30, 4, 2), "R1")
    for variant in (contract.STANDARD, contract.COUNTER):
        sim, before, after, log = session_log(aug, variant, seed)
        K = sim.choice_after
        touched = set()
        for _step, s, k, a, cq, ca in log:
            if a == sim.n_actions:
                assert (cq, ca) == (-1, -1)
            else:
                q = s * K + k if variant == contract.COUNTER else s
                assert (cq, ca) == (q, a)
                touched.add((q, a))
        changed = {tuple(ix) for ix in np.argwhere(after != before)}
        assert changed <= touched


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
    log = np.full((2, len(contract.LOG_FIELDS)), -1, dtype=np.int64)
    returns = np.zeros((1, 2))
    q0 = q.copy()
    offers = np.zeros((sim.n_pwd, 1))   # one forced row per state
    loops.learn(sim.env, q_rows(sim, contract.REVISED), contract.REVISED, q, offers, 1.0, 0.0,
                 sim.initial, 2, 0.9, rng, returns, np.zeros(1), log)
    a0 = int(np.argmax(q0[start]))
    assert log[0, 3] == a0 and log[1, 3] == sim.n_actions
    # round 0, ordinary: Q(s0, a0) = R(a0, bad) + gamma max Q(bad)
    first = R[a0, bad] + 0.9 * q0[bad].max()
    # round 1, forced (continue: stays in `bad`, truncated afterwards -> bootstrap):
    # Q(s0, a0) = R(choice, bad) + gamma max Q(bad)
    second = R[model.n_actions, bad] + 0.9 * q0[bad].max()
    assert first != second
    assert q[start, a0] == pytest.approx(second)
    changed = np.argwhere(q != q0)
    assert [tuple(c) for c in changed] == [(start, a0)]
    # the session's returns: both rewards, the second discounted once
    r0, r1 = R[a0, bad], R[model.n_actions, bad]
    np.testing.assert_allclose(returns[0], [r0 + r1, r0 + 0.9 * r1])


@pytest.mark.parametrize("boot", [False, True])
def test_a_session_that_runs_out_of_triggers_bootstraps_only_when_asked(boot):
    """One action into a bad moment, then the forced choice, which always changes the trigger;
    with one trigger that ends the session. The revised target of that last step is
    r + gamma max Q(NR-Neu-No) with ``boot_ended``, r without."""
    model = random_pwd_model(6, 5, 1, 1, gamma=0.9, sparsity=0.0)
    bad = model.state_names.index("NR-Neg-No")
    P = np.zeros_like(model.transitions)
    P[:, :, bad] = 1.0
    model = dataclasses.replace(model, transitions=P,
                                choice=np.tile([0.0, 0.0, 1.0], (model.n_states, 1)))
    aug = compile_model(model, "R1")
    sim = sim_arrays(aug)
    q = np.random.default_rng(0).normal(size=(sim.n_pwd, sim.n_actions))
    q0 = q.copy()
    log = np.full((sim.horizon, len(contract.LOG_FIELDS)), -1, dtype=np.int64)
    offers = np.zeros((sim.n_pwd, 1))   # one forced row per state
    loops.learn(sim.env, q_rows(sim, contract.REVISED, boot), contract.REVISED, q, offers, 1.0,
                 0.0, sim.initial, sim.horizon, 0.9, streams(0)[0], np.zeros((1, 2)),
                 np.zeros(1), log)
    assert (log[:, 0] >= 0).sum() == 2                # the session ended after the choice
    start, a0 = model.initial, int(np.argmax(q0[model.initial]))
    R = model.reward_table("R1")
    after_first = q0.copy()                           # round 0: the ordinary update
    after_first[start, a0] = R[a0, bad] + 0.9 * q0[bad].max()
    r_end = R[model.n_actions, model.change_to]
    expected = r_end + (0.9 * after_first[model.change_to].max() if boot else 0.0)
    assert q[start, a0] == pytest.approx(expected)


@pytest.mark.parametrize("variant", [contract.REVISED, contract.STANDARD, contract.COUNTER])
@pytest.mark.parametrize("boot", [False, True])
def test_q_rows_name_the_row_each_state_reads(variant, boot):
    aug = compile_model(random_pwd_model(2, 6, 2, 2), "R1")
    sim = sim_arrays(aug)
    rows = q_rows(sim, variant, boot)
    K = sim.choice_after
    for x in range(sim.env.kind.size):
        if sim.env.kind[x] == 1:
            expected = -1
        elif sim.env.kind[x] == 2:
            expected = (sim.reset * (K if variant == contract.COUNTER else 1)) if boot else -1
        elif variant == contract.COUNTER:
            expected = -1 if sim.env.forced_row[x] >= 0 else sim.env.pwd[x] * K + sim.env.k[x]
        else:
            expected = sim.env.pwd[x]
        assert rows[x] == expected, x
    assert rows.max() < sim.n_pwd * (K if variant == contract.COUNTER else 1)


@pytest.mark.parametrize("variant, changes", [
    ("revised", dict(epochs=40, last_n=95, top_runs=50, boot_ended=True)),
    ("counter-aware", dict(epochs=40, last_n=95, top_runs=50, boot_ended=True)),
    ("standard", dict(epochs=3, episodes=1, greedy_after=1, last_n=3, top_runs=9)),
    ("revised", dict(epochs=5, episodes=7, greedy_after=7, last_n=30, top_runs=9)),
    ("revised", dict(epochs=4, episodes=5, greedy_after=2, last_n=1, top_runs=9, top=1)),
])
def test_the_protocol_is_the_paper_loop_written_with_a_qlearner(bundled, variant, changes):
    """The compiled protocol runs its sessions in chunks between measurements; written as the
    literal loop over sessions with a QLearner, one session per call, it gives the same
    numbers: the same kernel calls on the same streams in the same order."""
    s = dataclasses.replace(SHORT, **changes)
    result = run_protocol(bundled, variant, 4, s)
    learner = QLearner(bundled, variant, 4, s.alpha, s.epsilon, s.boot_ended)
    E, N = s.epochs, s.episodes
    train, sums = np.zeros((E, N, 2)), np.zeros((E, N))
    greedy, random, policies, last = np.zeros((E, 2)), np.zeros((E, 2)), [], []
    for e in range(E):
        for i in range(N):
            returns, qsum = learner.train(1)
            train[e, i], sums[e, i] = returns[0], qsum[0]
            if i == s.greedy_after - 1:
                policies.append(learner.greedy_policy())
                greedy[e] = learner.play(policies[-1], s.greedy_runs)[0].mean(axis=0)
            if e * N + i >= E * N - s.last_n:
                last.append(learner.greedy_policy())
        random[e] = learner.play(None, N)[0].mean(axis=0)
    assert learner.sessions == E * N
    np.testing.assert_array_equal(result.q, learner.q)
    np.testing.assert_array_equal(result.train_returns, train)
    np.testing.assert_array_equal(result.greedy_policies, np.array(policies))
    np.testing.assert_array_equal(result.last_policies, np.array(last))
    np.testing.assert_allclose(result.qsum, sums.mean(axis=1), rtol=1e-13)
    np.testing.assert_allclose(result.greedy_returns, greedy, rtol=1e-13)
    np.testing.assert_allclose(result.random_returns, random, rtol=1e-13)
    for c in result.candidates:
        mean = learner.play(c.policy, s.top_runs)[0].mean(axis=0)
        np.testing.assert_allclose([c.mean_return, c.mean_discounted], mean, rtol=1e-13)
    _, trajectories = learner.play(result.best.policy, s.trajectories, s.trajectories)
    np.testing.assert_array_equal(result.trajectories, trajectories)


def test_qlearner_checks_its_settings(bundled):
    with pytest.raises(ModelError, match="^variant: sarsa: is not a learner"):
        QLearner(bundled, "sarsa")
    with pytest.raises(ModelError, match="^alpha: 0.0: must be above 0"):
        QLearner(bundled, "revised", alpha=0.0)


@pytest.mark.parametrize("policy", ["best", None])
def test_recording_sessions_does_not_change_them(bundled, policy):
    sim = sim_arrays(bundled)
    pol = run_protocol(bundled, "revised", 1, SHORT).best.policy if policy else None
    plain, _ = play(sim, pol, 50, streams(3)[1])
    recorded, traj = play(sim, pol, 50, streams(3)[1], record=11)
    np.testing.assert_array_equal(plain, recorded)
    assert traj.shape == (11, sim.horizon, 5)
    for i in range(11):
        rounds = traj[i][traj[i, :, 0] >= 0]
        assert len(rounds) > 0
        if pol is not None:
            learnable = rounds[rounds[:, 3] < sim.n_actions]
            assert (learnable[:, 3] == pol[learnable[:, 1], learnable[:, 2]]).all()


def test_play_checks_the_strategy(bundled):
    sim = sim_arrays(bundled)
    good = np.zeros((sim.n_pwd, sim.choice_after), dtype=int)
    with pytest.raises(ValueError, match="shape"):
        play(sim, good[:, :1], 5, streams(0)[1])
    with pytest.raises(ValueError, match="integer"):
        play(sim, good.astype(float), 5, streams(0)[1])
    with pytest.raises(ValueError, match="0..5"):
        play(sim, good + 6, 5, streams(0)[1])
    with pytest.raises(ValueError, match="0..5"):
        play(sim, good - 1, 5, streams(0)[1])


def test_play_runs_any_number_of_sessions(bundled):
    sim = sim_arrays(bundled)
    for n in (0, 1, LANES - 1, LANES + 1):
        returns, _ = play(sim, None, n, streams(0)[1])
        assert returns.shape == (n, 2)
        assert (returns[:, 0] != 0).all()            # every session ran and was recorded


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
            assert optimum.strategy()[state][k] == "easy"
    # NR-Neu-No is visited about once a session: it needs a few hundred epochs to settle
    result = run_protocol(aug, variant, seed=3,
                          settings=dataclasses.replace(SHORT, epochs=300))
    for s, state in enumerate(model.state_names):
        for k in reached[state]:
            assert result.best.policy[s, k] == easy, (state, k)


def test_revised_ql_is_close_to_the_exact_optimum_on_the_bundled_model(bundled):
    """Measured over seeds 0-7 (paper protocol, R1): pi*' of revised QL is 2.0 % below the
    optimum in discounted value on average, 3.8 % at worst; asserted with margin at 6 %. Its
    Monte Carlo returns agree with its exact evaluation within their confidence interval."""
    result = run_protocol(bundled, "revised", seed=11)
    exact_opt = solve_exact(bundled.model, "R1").value
    ev = evaluate(bundled, strategy_rows(bundled, result.best.policy))
    gap = (exact_opt - ev.value) / abs(exact_opt)
    assert 0 <= gap < 0.06
    _, eval_rng = streams(99)
    returns, _ = play(sim_arrays(bundled), result.best.policy, 40_000, eval_rng)
    for sample, exact in ((returns[:, 0], ev.value_undiscounted), (returns[:, 1], ev.value)):
        se = sample.std(ddof=1) / np.sqrt(sample.size)
        assert abs(sample.mean() - exact) < 4.5 * se


def test_random_strategy_sessions_agree_with_exact_evaluation(bundled):
    from rtplan.strategies.rows import uniform_random
    _, eval_rng = streams(5)
    returns, _ = play(sim_arrays(bundled), None, 40_000, eval_rng)
    ev = evaluate(bundled, uniform_random(bundled))
    for sample, exact in ((returns[:, 0], ev.value_undiscounted), (returns[:, 1], ev.value)):
        se = sample.std(ddof=1) / np.sqrt(sample.size)
        assert abs(sample.mean() - exact) < 4.5 * se


def test_same_seed_same_numbers_and_evaluation_does_not_change_learning(bundled):
    """Same seed, same numbers: run again, and run with the evaluations pipelined beside the
    training (threads=2) or after it, piece by piece (threads=1)."""
    a = run_protocol(bundled, "revised", 7, SHORT, threads=2)
    b = run_protocol(bundled, "revised", 7, SHORT, threads=1)
    for field in ("q", "train_returns", "greedy_returns", "random_returns", "qsum",
                  "last_policies", "trajectories"):
        np.testing.assert_array_equal(getattr(a, field), getattr(b, field))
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
        for _prev, row in zip(rows, rows[1:]):
            if row[3] == A:                          # a choice is offered only after K bad
                assert row[2] == bundled.choice_after
        for row in rows:
            assert (row[4] >= 0) == (row[3] == A)


def test_settings_are_checked(bundled):
    with pytest.raises(ModelError, match="^greedy_after: 99: must be at most"):
        run_protocol(bundled, "revised", 0, dataclasses.replace(SHORT, greedy_after=99))
    with pytest.raises(ModelError, match="^variant: sarsa"):
        run_protocol(bundled, "sarsa", 0, SHORT)
