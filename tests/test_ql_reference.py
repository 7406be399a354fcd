"""The compiled learners against a plain-Python reference of the same rules, session by
session, on random models: same streams, so the same numbers to the last bit (up to float
rounding in the Q sums)."""

import numpy as np
import pytest
from helpers import random_pwd_model

from rtplan import compile_model
from rtplan.pwd.evaluate import evaluate
from rtplan.ql import contract, loops
from rtplan.ql.arrays import sim_arrays
from rtplan.ql.protocol import play, q_rows, streams
from rtplan.strategies.rows import strategy_rows, uniform_random

MASK = (1 << 64) - 1


class Stream:
    """splitmix64, as the kernel draws it."""

    def __init__(self, state: np.ndarray):
        self.state = int(state[0])

    def uniform(self) -> float:
        self.state = (self.state + 0x9E3779B97F4A7C15) & MASK
        z = self.state
        z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & MASK
        z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & MASK
        z = z ^ (z >> 31)
        return (z >> 11) * (1.0 / 9007199254740992.0)


def draw(sim, row, stream):
    lo, hi = int(sim.env.indptr[row]), int(sim.env.indptr[row + 1])
    v = stream.uniform() * (hi - lo)
    j = lo + int(v)
    return j if v - int(v) < sim.env.keep[j] else int(sim.env.alias[j])


def reference_session(sim, variant, Q, alpha, epsilon, stream, boot_ended):
    """One training session, the rules written out: states are read through the model's own
    labels (kind, PwD state, k), not through the kernel's q_rows table."""
    K, A, gamma = sim.choice_after, sim.n_actions, sim.gamma

    def row_of_q(x):
        if variant == contract.COUNTER:
            return int(sim.env.pwd[x]) * K + int(sim.env.k[x])
        return int(sim.env.pwd[x])

    def bootstrap(x):
        if sim.env.kind[x] == 1:
            return 0.0
        if sim.env.kind[x] == 2:
            return Q[sim.reset * (K if variant == contract.COUNTER else 1)].max() \
                if boot_ended else 0.0
        if variant == contract.COUNTER and sim.env.forced_row[x] >= 0:
            return 0.0
        return Q[row_of_q(x)].max()

    x, t, G, Gd = sim.initial, 0, 0.0, 0.0
    prev = None
    while t < sim.horizon and sim.env.kind[x] == 0:
        if sim.env.forced_row[x] >= 0:
            j = draw(sim, sim.env.forced_row[x], stream)
            x2, r = int(sim.env.indices[j]), sim.env.reward[j]
            if variant == contract.REVISED and prev is not None:
                Q[prev] += alpha * (r + gamma * bootstrap(x2) - Q[prev])
            G, Gd, t, x = G + r, Gd + gamma ** t * r, t + 1, x2
            continue
        q = row_of_q(x)
        if stream.uniform() < epsilon:
            a = min(int(stream.uniform() * A), A - 1)
        else:
            a = int(np.argmax(Q[q]))
        j = draw(sim, sim.env.action_rows[x, a], stream)
        x2, r = int(sim.env.indices[j]), sim.env.reward[j]
        G, Gd, t = G + r, Gd + gamma ** t * r, t + 1
        target, g = r, gamma
        if variant == contract.COUNTER:
            while sim.env.forced_row[x2] >= 0 and sim.env.kind[x2] == 0 and t < sim.horizon:
                j = draw(sim, sim.env.forced_row[x2], stream)
                r2 = sim.env.reward[j]
                G, Gd, t = G + r2, Gd + gamma ** t * r2, t + 1
                target, g = target + g * r2, g * gamma
                x2 = int(sim.env.indices[j])
        Q[q, a] += alpha * (target + g * bootstrap(x2) - Q[q, a])
        prev, x = (q, a), x2
    return G, Gd


@pytest.mark.parametrize("seed, rounds, triggers, choice_after", [
    (0, 12, 2, 2), (1, 6, 1, 1), (2, 20, 3, 3), (3, 9, 1, 2)])
@pytest.mark.parametrize("variant", [contract.REVISED, contract.STANDARD, contract.COUNTER])
@pytest.mark.parametrize("boot", [False, True])
def test_the_kernel_learns_as_the_rules_say(seed, rounds, triggers, choice_after, variant,
                                            boot):
    aug = compile_model(random_pwd_model(seed, rounds, triggers, choice_after), "R1")
    sim = sim_arrays(aug)
    K = sim.choice_after
    shape = (sim.n_pwd * (K if variant == contract.COUNTER else 1), sim.n_actions)
    q_kernel, q_reference = np.zeros(shape), np.zeros(shape)
    n = 60
    returns = np.zeros((n, 2))
    rng = streams(seed)[0]
    stream = Stream(rng)
    offers = np.zeros((sim.n_pwd, 1))   # one forced row per state
    loops.learn(sim.env, q_rows(sim, variant, boot), variant, q_kernel, offers, 0.3, 0.2,
                 sim.initial, sim.horizon, sim.gamma, rng, returns, np.zeros(n),
                 np.zeros((0, 6), dtype=np.int64))
    expected = [reference_session(sim, variant, q_reference, 0.3, 0.2, stream, boot)
                for _ in range(n)]
    np.testing.assert_allclose(returns, expected, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(q_kernel, q_reference, rtol=1e-12, atol=1e-12)
    assert int(rng[0]) == stream.state                # the same number of draws
    assert np.abs(q_kernel).sum() > 0


@pytest.mark.parametrize("seed, rounds, triggers, choice_after", [
    (5, 10, 2, 2), (6, 7, 1, 1), (7, 15, 3, 3)])
def test_sessions_of_a_fixed_strategy_agree_with_exact_evaluation(seed, rounds, triggers,
                                                                   choice_after):
    """Monte Carlo of ``play`` (a fixed strategy and the random one) on random models, against
    exact evaluation, within 4.5 standard errors."""
    aug = compile_model(random_pwd_model(seed, rounds, triggers, choice_after), "R1")
    sim = sim_arrays(aug)
    policy = np.random.default_rng(seed).integers(0, sim.n_actions,
                                                  size=(sim.n_pwd, sim.choice_after))
    cases = ((policy, evaluate(aug, strategy_rows(aug, policy))),
             (None, evaluate(aug, uniform_random(aug))))
    for strategy, exact in cases:
        returns, _ = play(sim, strategy, 30_000, streams(seed)[1])
        for sample, value in ((returns[:, 0], exact.value_undiscounted),
                              (returns[:, 1], exact.value)):
            se = sample.std(ddof=1) / np.sqrt(sample.size)
            assert abs(sample.mean() - value) < 4.5 * se + 1e-12


@pytest.mark.parametrize("variant", [contract.REVISED, contract.COUNTER])
def test_these_models_do_run_out_of_triggers(variant):
    """So that the cases above exercise ``boot_ended``: with one trigger, bootstrapping at
    ``ended`` changes what is learned. (Not for STANDARD: only the forced choice leads to
    ``ended``, and STANDARD credits that step to no one.)"""
    aug = compile_model(random_pwd_model(1, 6, 1, 1), "R1")
    sim = sim_arrays(aug)
    learned = []
    for boot in (False, True):
        q = np.zeros((sim.n_pwd * (sim.choice_after if variant == contract.COUNTER else 1),
                      sim.n_actions))
        offers = np.zeros((sim.n_pwd, 1))   # one forced row per state
        loops.learn(sim.env, q_rows(sim, variant, boot), variant, q, offers, 0.3, 0.2,
                     sim.initial, sim.horizon, sim.gamma, streams(1)[0], np.zeros((60, 2)),
                     np.zeros(60), np.zeros((0, 6), dtype=np.int64))
        learned.append(q)
    assert not np.array_equal(*learned)
