"""Sensitivities: derivatives against finite differences, robust DP against its definition."""

import dataclasses

import numpy as np
import pytest
from helpers import random_pwd_model
from hypothesis import example, given, settings
from hypothesis import strategies as st

from rtplan import compile_model, load_model
from rtplan.mdp import backward_induction
from rtplan.model.family import with_knobs
from rtplan.pwd.evaluate import evaluate
from rtplan.sensitivity.gradient import gradients, knob_gradients, top_directions


def optimum(model, reward="R1"):
    aug = compile_model(model, reward)
    return aug, backward_induction(aug.mdp, aug.horizon)


def moved(model, a, s, s_from, s_to, eps):
    P = np.array(model.transitions)
    P[a, s, s_from] -= eps
    P[a, s, s_to] += eps
    return dataclasses.replace(model, transitions=P)


@settings(max_examples=12)
@given(st.integers(0, 2**31 - 1), st.integers(0, 5), st.integers(0, 17), st.integers(0, 17))
@example(seed=1162, a=3, s=14, s_to=7)      # P(s_to) < eps: the backward step is cut short
def test_value_and_stop_derivatives_against_finite_differences(seed, a, s, s_to):
    model = random_pwd_model(seed, 8, 3, 2, sparsity=0.0)
    aug, sol = optimum(model)
    g = gradients(aug, sol)
    s_from = int(np.argmax(model.transitions[a, s]))
    if s_from == s_to:
        return
    # a difference quotient over [-back, +ahead] in the moved mass; the backward step stops
    # where P(s_to) would turn negative (a refused model), so the quotient is one-sided there
    ahead = 1e-6
    back = min(ahead, float(model.transitions[a, s, s_to]))
    up, down = moved(model, a, s, s_from, s_to, ahead), moved(model, a, s, s_from, s_to, -back)
    v = [optimum(m)[1].values[0, aug.mdp.initial] for m in (up, down)]
    fd = (v[0] - v[1]) / (ahead + back)
    assert fd == pytest.approx(g.value[a, s, s_to] - g.value[a, s, s_from], rel=1e-4, abs=1e-6)
    # P(stop) with the strategy held fixed
    p = [evaluate(compile_model(m, "R1"), sol.policy).p_stop for m in (up, down)]
    fd_stop = (p[0] - p[1]) / (ahead + back)
    assert fd_stop == pytest.approx(g.p_stop[a, s, s_to] - g.p_stop[a, s, s_from],
                                    rel=1e-4, abs=1e-7)


def test_knob_derivatives_against_finite_differences():
    model = load_model("yuan2021")
    aug, sol = optimum(model)
    grads = knob_gradients(aug, gradients(aug, sol))
    assert set(grads) == set(model.knobs)
    for knob in ("rel_easy", "emo_comfort_bad", "conf_carry", "rel_cut_rr"):
        h = 1e-5
        v = [optimum(with_knobs(model, {knob: model.knobs[knob] + d}))[1].values[0, aug.mdp.initial]
             for d in (h, -h)]
        assert (v[0] - v[1]) / (2 * h) == pytest.approx(grads[knob]["value"], rel=1e-4,
                                                        abs=1e-6)


def test_top_directions_are_ranked_and_feasible():
    model = load_model("yuan2021")
    aug, sol = optimum(model)
    top = top_directions(aug, gradients(aug, sol), 20)
    assert len(top) == 20
    assert all(abs(x["dvalue"]) >= abs(y["dvalue"]) for x, y in zip(top, top[1:]))
    for d in top:
        a, s = model.actions.index(d["action"]), model.state_names.index(d["state"])
        assert model.transitions[a, s, model.state_names.index(d["from"])] > 0


@pytest.mark.oracle("cvxpy")
def test_worst_case_against_cvxpy_on_random_rows():
    import cvxpy as cp

    from rtplan.sensitivity.robust import worst_case
    rng = np.random.default_rng(0)
    for _ in range(30):
        n = int(rng.integers(2, 10))
        p = rng.dirichlet(np.ones(n) * 0.5)
        z = rng.normal(size=n)
        rho = float(rng.uniform(0, 2.2))
        q, value = worst_case(p, z, rho)
        x = cp.Variable(n, nonneg=True)
        prob = cp.Problem(cp.Minimize(z @ x), [cp.sum(x) == 1, cp.norm1(x - p) <= rho])
        prob.solve(solver=cp.CLARABEL)
        assert value == pytest.approx(prob.value, abs=1e-7)
        assert q.min() >= -1e-12 and q.sum() == pytest.approx(1.0)
        assert np.abs(q - p).sum() <= rho + 1e-9


def test_robust_values_reduce_to_nominal_and_fall_with_the_radius():
    from rtplan.sensitivity.robust import nominal_actions, robust_backward_induction
    model = random_pwd_model(4, 10, 3, 2)
    aug, sol = optimum(model)
    V0, _ = robust_backward_induction(aug, 0.0)
    np.testing.assert_allclose(V0[0], sol.values[0], atol=1e-9)
    nominal = nominal_actions(aug, sol.policy)
    start = aug.mdp.initial
    previous_opt, previous_nom = np.inf, np.inf
    for rho in (0.0, 0.05, 0.2, 0.5, 1.0):
        opt = robust_backward_induction(aug, rho)[0][0, start]
        nom = robust_backward_induction(aug, rho, nominal)[0][0, start]
        assert nom <= opt + 1e-9                    # the robust optimum is at least as good
        assert opt <= previous_opt + 1e-9 and nom <= previous_nom + 1e-9
        previous_opt, previous_nom = opt, nom
    assert previous_opt < sol.values[0, start]


def test_switching_points_against_a_brute_force_grid():
    from rtplan.pwd.exact import solve_exact
    from rtplan.sensitivity.switching import first_round_strategy, knob_intervals
    model = load_model("yuan2021")
    at_k = solve_exact(model, "R1").decision_k()
    knob = "rel_difficult"
    (iv,) = knob_intervals(model, "R1", at_k, [knob], span=2.0, tol=1e-3)
    base = first_round_strategy(model, "R1", at_k)
    grid = np.linspace(iv.nominal - 2.0 * max(1, abs(iv.nominal)),
                       iv.nominal + 2.0 * max(1, abs(iv.nominal)), 41)
    for x in grid:
        s = first_round_strategy(with_knobs(model, {knob: x}), "R1", at_k)
        if iv.low + 2e-3 < x < iv.high - 2e-3:
            assert s == base, x                       # inside: the nominal strategy
    for edge, is_limit, side in ((iv.low, iv.low_is_limit, -1), (iv.high, iv.high_is_limit, 1)):
        if not is_limit:
            beyond = first_round_strategy(with_knobs(model, {knob: edge + side * 2e-3}), "R1", at_k)
            assert beyond != base                     # just outside: another strategy
            assert (iv.below if side < 0 else iv.above)
    assert iv.low < iv.nominal < iv.high


def test_sampled_models_agree_with_the_generic_exact_path():
    """The batched solver against compile + backward induction + exact evaluation of the same
    drawn tables."""
    from rtplan.pwd.evaluate import evaluate
    from rtplan.pwd.exact import solve_exact
    from rtplan.sensitivity.sampling import draw, sample_models
    model = random_pwd_model(8, 12, 3, 2, sparsity=0.3)
    nominal = solve_exact(model, "R1")
    at_k = nominal.decision_k()
    samples = sample_models(nominal.aug, nominal.solution, at_k, 4, 20.0, seed=5)
    rng = np.random.default_rng(np.random.SeedSequence(5).spawn(1)[0])
    drawn = draw(model.transitions, 20.0, 4, rng).transpose(0, 2, 1, 3)
    for b in range(4):
        m = dataclasses.replace(model, transitions=drawn[b])
        exact = solve_exact(m, "R1")
        assert samples.value[b] == pytest.approx(exact.value, abs=1e-9)
        assert samples.p_stop[b] == pytest.approx(exact.evaluation.p_stop, abs=1e-9)
        nominal_there = evaluate(exact.aug, nominal.solution.policy).value
        assert samples.nominal_value[b] == pytest.approx(nominal_there, abs=1e-9)
        table = exact.strategy()
        assert [model.actions[a] for a in samples.strategy[b]] == \
            [table[st.name][at_k[st.name]] for st in model.states]
        assert samples.regret[b] >= -1e-9


def test_infinite_concentration_reproduces_the_nominal_answer():
    from rtplan.pwd.exact import solve_exact
    from rtplan.sensitivity.sampling import sample_models
    nominal = solve_exact(load_model("yuan2021"), "R2")
    s = sample_models(nominal.aug, nominal.solution, nominal.decision_k(), 50, 1e14, seed=1)
    np.testing.assert_allclose(s.value, nominal.value, rtol=1e-6)
    np.testing.assert_allclose(s.p_stop, nominal.evaluation.p_stop, atol=1e-6)
    assert (s.stability == 1.0).all()
    assert np.abs(s.regret).max() < 1e-6
    again = sample_models(nominal.aug, nominal.solution, nominal.decision_k(), 50, 1e14, seed=1)
    np.testing.assert_array_equal(again.value, s.value)
