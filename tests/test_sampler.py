"""The one row sampler: simulated sessions, the Gymnasium environment and the learners'
sessions of a fixed strategy draw the same sessions from the same seed, each session from its
own stream (so a session does not depend on how many others run, or in what order)."""

import numpy as np
import pytest
from helpers import random_pwd_model

from rtplan import compile_episodic
from rtplan.mdp.sampleloops import LANES
from rtplan.pwd.simulate import record, simulate
from rtplan.ql.arrays import sim_arrays
from rtplan.ql.protocol import play
from rtplan.strategies.rows import strategy_rows


def _model(seed: int):
    aug = compile_episodic(random_pwd_model(seed, max_rounds=9, max_triggers=2), "R1")
    rng = np.random.default_rng(seed)
    policy = rng.integers(0, aug.model.n_actions, (aug.model.n_states, aug.choice_after))
    return aug, policy


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_simulate_and_the_learners_draw_the_same_sessions(seed):
    aug, policy = _model(seed)
    n = 3 * LANES + 1
    sessions = simulate(aug, strategy_rows(aug, policy), n, seed=seed + 100)
    returns, _ = play(sim_arrays(aug), policy, n, seed + 100)
    np.testing.assert_array_equal(sessions.returns_undiscounted, returns[:, 0])
    np.testing.assert_array_equal(sessions.returns, returns[:, 1])
    # so does the random strategy, its rows drawn from the same stream before the entries
    from rtplan.strategies.rows import uniform_random
    random = simulate(aug, uniform_random(aug), n, seed=seed)
    np.testing.assert_array_equal(random.returns, play(sim_arrays(aug), None, n, seed)[0][:, 1])


@pytest.mark.parametrize("seed", [0, 3])
def test_the_environment_draws_the_sessions_simulate_draws(seed):
    from rtplan.gym import ReminiscenceEnv
    aug, policy = _model(seed)
    env = ReminiscenceEnv(aug.model, "R1", observe_counter=True)
    n = 12
    want = simulate(aug, strategy_rows(aug, policy), n, seed=seed)
    for i in range(n):
        obs, info = env.reset(seed=seed) if i == 0 else env.reset()
        total, over = 0.0, False
        while not over:
            obs, reward, terminated, truncated, info = env.step(int(policy[obs[0], obs[1]]))
            total += reward
            over = terminated or truncated
        assert total == pytest.approx(want.returns_undiscounted[i], abs=1e-12), i
        assert info["rounds"] == want.rounds[i]


def test_a_session_is_the_same_whatever_runs_beside_it():
    aug, policy = _model(4)
    rows = strategy_rows(aug, policy)
    many = simulate(aug, rows, 40, seed=9)
    sim = sim_arrays(aug)
    later, _ = play(sim, policy, 7, 9, first=20)            # sessions 20..26 alone
    np.testing.assert_array_equal(later[:, 1], many.returns[20:27])
    kept = record(aug, rows, 40, seed=9)
    assert np.bincount(kept.session, minlength=40).tolist() == many.rounds.tolist()
    # and another seed draws other sessions
    assert not np.array_equal(simulate(aug, rows, 40, seed=10).returns, many.returns)
