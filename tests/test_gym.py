"""rtplan.gym: the Gymnasium environment passes Gymnasium's own checker, vectorises, samples
the compiled model (its returns agree with exact evaluation), and a tabular Q-learner written
against the Gymnasium API alone learns a strategy within a few % of the exact optimum."""

import subprocess
import sys

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import rtplan.gym  # noqa: F401  (registers the environment)
from rtplan.pwd.evaluate import evaluate
from rtplan.pwd.exact import solve_exact
from rtplan.strategies.rows import strategy_rows


@pytest.mark.parametrize("observe_counter", [False, True])
def test_gymnasiums_checker_passes(observe_counter):
    env = gymnasium.make("rtplan/Reminiscence-v0", observe_counter=observe_counter)
    check_env(env.unwrapped, skip_render_check=True)
    obs, info = env.reset(seed=3)
    assert env.observation_space.contains(obs)
    assert info["action_names"] == ["easy", "moderate", "difficult", "repeat", "explain",
                                    "comfort"]


def test_the_module_path_form_of_make_and_the_ansi_render():
    env = gymnasium.make("rtplan.gym:rtplan/Reminiscence-v0", render_mode="ansi")
    env.reset(seed=0)
    assert env.render().startswith("round 0, trigger 1: the PwD gives no response")


def run(env, policy, episodes, seed):
    """Undiscounted returns of ``policy[s, k]`` over ``episodes`` sessions."""
    returns, choices = [], 0
    for e in range(episodes):
        obs, _ = env.reset(seed=seed + e)
        total, done = 0.0, False
        while not done:
            obs, r, term, trunc, info = env.step(int(policy[obs[0], obs[1]]))
            total += r
            choices += "choice" in info
            done = term or trunc
        returns.append(total)
    return np.array(returns), choices


def test_returns_agree_with_exact_evaluation():
    env = gymnasium.make("rtplan/Reminiscence-v0", observe_counter=True).unwrapped
    K = env.aug.choice_after
    policy = np.repeat(env.model.clinician[:, None], K, axis=1)
    returns, choices = run(env, policy, 3000, seed=100)
    exact = evaluate(env.aug, strategy_rows(env.aug, policy)).value_undiscounted
    se = returns.std(ddof=1) / np.sqrt(returns.size)
    assert abs(returns.mean() - exact) < 4 * se
    assert choices > 0                                  # the choice happens inside step


def test_the_same_seed_gives_the_same_session():
    env = gymnasium.make("rtplan/Reminiscence-v0")

    def session(seed):
        seen, done, i = [env.reset(seed=seed)[0]], False, 0
        while not done:
            obs, r, term, trunc, _ = env.step(i % 6)
            seen.append((obs, r))
            done, i = term or trunc, i + 1
        return seen
    assert session(9) == session(9)
    assert any(session(9) != session(s) for s in range(10, 15))


def test_a_vectorised_env_runs():
    envs = gymnasium.make_vec("rtplan/Reminiscence-v0", num_envs=3, vectorization_mode="sync")
    obs, _ = envs.reset(seed=0)
    assert obs.shape == (3,)
    for _ in range(60):                                 # past the end: autoreset
        obs, reward, term, trunc, _ = envs.step(envs.action_space.sample())
    assert obs.shape == (3,) and reward.shape == (3,)
    envs.close()


def test_a_tabular_q_learner_gets_within_a_few_percent_of_the_optimum():
    """Q-learning over (PwD state, k) with a visit-count learning rate and decaying
    exploration, 4000 sessions; its greedy strategy, evaluated exactly, against the exact
    optimum (seeded: the same gap every run, ~1 % here)."""
    env = gymnasium.make("rtplan/Reminiscence-v0", observe_counter=True).unwrapped
    S, K, A = env.model.n_states, env.aug.choice_after, env.action_space.n
    gamma = env.aug.mdp.gamma
    rng = np.random.default_rng(0)
    q, n = np.zeros((S, K, A)), np.zeros((S, K, A))
    episodes = 4000
    for e in range(episodes):
        obs, _ = env.reset(seed=int(rng.integers(2**31)))
        eps = max(0.05, 1 - e / (0.6 * episodes))
        done = False
        while not done:
            s, k = obs[0], obs[1]
            a = int(rng.integers(A)) if rng.random() < eps else int(np.argmax(q[s, k]))
            obs, r, term, trunc, _ = env.step(a)
            target = r if term else r + gamma * q[obs[0], obs[1]].max()
            n[s, k, a] += 1
            q[s, k, a] += (target - q[s, k, a]) / n[s, k, a] ** 0.6
            done = term or trunc
    learned = evaluate(env.aug, strategy_rows(env.aug, q.argmax(-1))).value
    optimum = solve_exact(env.model).value
    assert learned <= optimum + 1e-9
    assert learned >= 0.97 * optimum


def test_without_gymnasium_the_error_names_the_extra():
    code = ("import sys; sys.modules['gymnasium'] = None\n"
            "try:\n    import rtplan.gym\nexcept ModuleNotFoundError as e:\n    print(e)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout
    assert "pip install 'rtplan[gym]'" in out
