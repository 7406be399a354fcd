"""models/yuan2021.toml: Section 2 of the paper holds in every state, the exact optimum
reproduces the strategy the paper reports, and the file's header says so truthfully."""

import dataclasses
import re

import numpy as np
import pytest
from helpers import BUNDLED

from rtplan import load_model
from rtplan.model.checks import SECTION2, section2
from rtplan.paper.fidelity import paper_facts
from rtplan.pwd.exact import solve_exact


@pytest.fixture(scope="module")
def model():
    return load_model(BUNDLED)


@pytest.fixture(scope="module")
def optimum(model):
    return {rs: solve_exact(model, rs) for rs in model.reward_sets}


@pytest.mark.parametrize("check", sorted(SECTION2))
def test_section2_holds_in_every_state(model, check):
    assert SECTION2[check](model) == []


def swapped(model, a, b):
    P = np.array(model.transitions)
    i, j = model.actions.index(a), model.actions.index(b)
    P[[i, j]] = P[[j, i]]
    return dataclasses.replace(model, transitions=P)


@pytest.mark.parametrize("a, b, check", [("easy", "difficult", "difficulty"),
                                         ("comfort", "difficult", "comfort"),
                                         ("repeat", "difficult", "clarify")])
def test_the_checks_can_fail(model, a, b, check):
    assert section2(swapped(model, a, b))[check] != []


def test_bad_state_check_can_fail(model):
    # give the confused states the rows of their clear counterparts
    P = np.array(model.transitions)
    names = model.state_names
    for s, name in enumerate(names):
        if name.endswith("-Yes"):
            clear = names.index(name[:-len("Yes")] + "No")
            P[:, s] = P[:, clear]
    assert section2(dataclasses.replace(model, transitions=P))["bad_state"] != []


@pytest.fixture(scope="module")
def fidelity(model):
    from rtplan.paper.fidelity import fidelity
    return fidelity(model)


@pytest.mark.parametrize("fact", paper_facts(load_model(BUNDLED)), ids=" ".join)
def test_exact_optimum_reproduces_the_paper(model, optimum, fact):
    """Every fact of the text and of Table 2, read off the solver's own strategy table."""
    _, reward, state, action = fact
    at_k = optimum[reward].decision_k()[state]
    assert optimum[reward].strategy()[state][at_k] == action


def test_r1_and_r2_differ_only_where_the_calibration_allows(optimum, fidelity):
    from rtplan.paper.facts import DIFFERING
    strategies = {r: optimum[r].strategy() for r in ("R1", "R2")}
    at_k = optimum["R1"].decision_k()
    differ = {s for s in strategies["R1"]
              if strategies["R1"][s][at_k[s]] != strategies["R2"][s][at_k[s]]}
    assert differ == set(fidelity.differing)
    assert differ <= set(DIFFERING) and len(differ) <= 4


def test_the_header_states_what_the_model_meets(fidelity):
    """The file's fidelity block is, line for line, what rtplan.paper.fidelity computes now."""
    from rtplan.paper.fidelity import report_lines
    text = BUNDLED.read_text()
    block = text[text.index("# Fidelity ("):text.index("# (end of the fidelity block)")]
    stated = [line.removeprefix("#").strip() for line in block.splitlines()[1:]]
    assert stated == report_lines(fidelity)


def test_every_knob_quotes_the_paper_or_says_it_is_an_assumption():
    text = BUNDLED.read_text()
    knobs = text[text.index("[transitions.knobs]"):text.index("[choice]")]
    blocks = re.split(r"\n(?=# [a-z_]+: )", knobs.strip())[1:]
    assert len(blocks) == len(load_model(BUNDLED).knobs)
    for block in blocks:
        assert 'Sec. 2: "' in block or "Reconstruction assumption" in block \
            or "levels of" in block, block


def test_the_optimum_is_better_than_simple_strategies(model, optimum):
    from rtplan.pwd.evaluate import evaluate
    from rtplan.strategies.rows import strategy_rows
    best = optimum["R1"]
    for action in model.actions:
        fixed = evaluate(best.aug, strategy_rows(best.aug, [action] * model.n_states))
        assert fixed.value < best.evaluation.value


@pytest.mark.parametrize("reward", ["R1", "R2"])
def test_backward_induction_equals_the_unrolled_mdp(model, reward):
    """On the bundled model itself: backward induction over the kernel = policy iteration and
    value iteration over the explicit unrolled MDP (the LP is cross-checked on smaller
    models: it takes minutes here)."""
    from rtplan import compile_model
    from rtplan.mdp import backward_induction, policy_iteration, value_iteration
    aug = compile_model(model, reward)
    bi = backward_induction(aug.mdp, aug.horizon)
    unrolled = aug.unroll()
    t_of, x_of = np.nonzero(aug.live)
    for sol in (policy_iteration(unrolled), value_iteration(unrolled, precision=1e-9)):
        assert sol.converged
        np.testing.assert_allclose(sol.values[:t_of.size], bi.values[t_of, x_of], atol=1e-6)


def test_decision_margins(optimum):
    res = optimum["R1"]
    margins = res.margins()
    strategy = res.strategy()
    q = res.aug.mdp.q_values(res.solution.values[1])
    for state, by_k in margins.items():
        for k, entry in by_k.items():
            assert entry["best"] == strategy[state][k]
            assert entry["margin"] >= 0 and entry["runner_up"] != entry["best"]
    # the margin is the gap between the two best rows of that state
    x = res.aug.state(res.model.state_names.index("RR-Neu-No"), 0, 1)
    rows = np.sort(q[res.aug.mdp.row_start[x]:res.aug.mdp.row_start[x + 1]])
    assert margins["RR-Neu-No"][0]["margin"] == pytest.approx(rows[-1] - rows[-2])


def test_decision_k_of_the_bundled_model(model, optimum):
    assert optimum["R1"].decision_k() == {st.name: 1 if bad else 0 for st, bad in
                                               zip(model.states, model.rules["bad"], strict=True)}
