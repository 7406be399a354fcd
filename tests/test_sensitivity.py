"""Sensitivities: derivatives against finite differences, robust DP against its definition."""

import dataclasses

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from helpers import random_pwd_model
from rtplan import compile_model, load_model
from rtplan.evaluate import evaluate
from rtplan.sensitivity.gradient import gradients, knob_gradients, top_directions, with_knob
from rtplan.solve import backward_induction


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
def test_value_and_stop_derivatives_against_finite_differences(seed, a, s, s_to):
    model = random_pwd_model(seed, 8, 3, 2, sparsity=0.0)
    aug, sol = optimum(model)
    g = gradients(aug, sol)
    s_from = int(np.argmax(model.transitions[a, s]))
    if s_from == s_to:
        return
    eps = 1e-6
    up, down = moved(model, a, s, s_from, s_to, eps), moved(model, a, s, s_from, s_to, -eps)
    v = [optimum(m)[1].values[0, aug.mdp.initial] for m in (up, down)]
    fd = (v[0] - v[1]) / (2 * eps)
    assert fd == pytest.approx(g.value[a, s, s_to] - g.value[a, s, s_from], rel=1e-4, abs=1e-6)
    # P(stop) with the strategy held fixed
    p = [evaluate(compile_model(m, "R1"), sol.policy).p_stop for m in (up, down)]
    fd_stop = (p[0] - p[1]) / (2 * eps)
    assert fd_stop == pytest.approx(g.p_stop[a, s, s_to] - g.p_stop[a, s, s_from],
                                    rel=1e-4, abs=1e-7)


def test_knob_derivatives_against_finite_differences():
    model = load_model("yuan2021")
    aug, sol = optimum(model)
    grads = knob_gradients(aug, gradients(aug, sol))
    assert set(grads) == set(model.knobs)
    for knob in ("rel_easy", "emo_comfort_bad", "conf_carry", "rel_cut_rr"):
        h = 1e-5
        v = [optimum(with_knob(model, knob, model.knobs[knob] + d))[1].values[0, aug.mdp.initial]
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
