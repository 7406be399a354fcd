"""The first trigger's kind drawn or chosen by the robot (``[kinds] first``): the opening
against Storm on both exports, Monte Carlo and the engine's other paths; a drawn first kind is
worth the average of the given ones, a chosen one their maximum; identical kinds give the
one-kind model's answers; the learners, the environment and strategy files take the choice;
the model file's faults."""

import json
import re
from pathlib import Path

import numpy as np
import pytest
from helpers import (
    assert_kernel_is_unrolled,
    every_subcommand,
    random_kinds_model_text,
    storm_on_both_exports,
)
from hypothesis import given, settings
from hypothesis import strategies as st

from rtplan import compile_episodic, load_model
from rtplan.checking.kernel import check_kernel, kernel_model
from rtplan.cli.main import main
from rtplan.mdp.props.parse import parse_property
from rtplan.model import to_explicit_toml
from rtplan.pwd.evaluate import evaluate
from rtplan.pwd.exact import solve_exact
from rtplan.strategies.rows import strategy_rows

# (kinds, next kind, first kind)
WAYS = [(2, "cycle", "robot"), (3, "drawn", "robot"), (3, "robot", "robot"),
        (2, "cycle", "drawn"), (3, "robot", "drawn"), (3, "drawn", "drawn")]
QUERIES = ['Pmax=? [F "stopped"]', 'Pmin=? [F "stopped"]', 'Pmax=? [F "trigger_k1"]',
           'Pmin=? [!"trigger_k0" U "stopped"]', 'R{"A"}max=? [C<=5]', 'R{"A"}min=? [C<=5]',
           'R{"bad"}max=? [C<=5]', 'Pmax=? [F<=3 "bad"]', 'Pmin=? [F<=1 "trigger_k0"]']


def opening_model(tmp: Path, seed: int, n_kinds: int, next_kind: str, first: str, **kw):
    path = tmp / f"open-{seed}-{n_kinds}-{next_kind}-{first}.toml"
    path.write_text(random_kinds_model_text(seed, n_kinds, next_kind, first=first, **kw))
    return load_model(path), path


def test_the_opening_is_one_state_whose_rows_copy_the_start_states(tmp_path):
    model, _ = opening_model(tmp_path, 1, 3, "cycle", "drawn")
    aug = compile_episodic(model, "A")
    opening, mdp = aug.opening, aug.mdp
    assert mdp.initial == opening.state and mdp.labels["opening"].sum() == 1
    assert mdp.row_start[opening.state + 1] - mdp.row_start[opening.state] == \
        model.n_actions ** 3                      # one row per plan of an action per kind
    assert not mdp.labels["trigger_k0"][opening.state]
    p = model.kinds.first_probabilities
    for i in (0, 7, model.n_actions ** 3 - 1):
        row = mdp.row_start[opening.state] + i
        got = mdp.csr()[row].toarray().ravel()
        want = sum(p[j] * mdp.csr()[aug.action_rows[s, opening.actions[i, j]]].toarray().ravel()
                   for j, s in enumerate(opening.starts))
        assert np.allclose(got, want, atol=1e-15)


@settings(max_examples=10, deadline=None)
@given(st.integers(0, 10**6), st.sampled_from(WAYS))
def test_the_kernel_checker_equals_the_generic_engine_on_the_unrolled_export(
        tmp_path_factory, seed, way):
    model, _ = opening_model(tmp_path_factory.mktemp("o"), seed, *way)
    assert_kernel_is_unrolled(model, QUERIES)


@pytest.mark.oracle("stormpy")
@pytest.mark.parametrize("seed, way", list(enumerate(WAYS, start=30)))
def test_against_storm_on_the_drn_and_prism_exports(tmp_path, capsys, seed, way):
    model, path = opening_model(tmp_path, seed, *way)
    # Storm drops a label that holds nowhere and a reward structure of zeros: such a model
    # (no bad moment) is asked the rest
    queries = [q for q in QUERIES if "bad" not in q or model.masks()["bad"].any()]
    ours = [check_kernel(kernel_model(model, "A"), parse_property(q)).value for q in queries]
    drn, prism = storm_on_both_exports(path, tmp_path, queries)
    capsys.readouterr()
    assert drn == pytest.approx(ours, abs=1e-6)
    assert prism == pytest.approx(ours, abs=1e-6)


@pytest.mark.parametrize("seed, way", [(5, WAYS[0]), (6, WAYS[2]), (7, WAYS[3]), (8, WAYS[5])])
def test_exact_values_agree_with_monte_carlo(tmp_path, seed, way):
    from rtplan.pwd.simulate import record, simulate
    model, _ = opening_model(tmp_path, seed, *way)
    aug = compile_episodic(model)
    for rows in (strategy_rows(aug, model.clinician), aug.finite.optimum().policy):
        exact = evaluate(aug, rows)
        sessions = simulate(aug, rows, 4000, seed=seed)
        for sample, value in ((sessions.returns, exact.value),
                              (sessions.rounds, exact.expected_rounds)):
            se = sample.std(ddof=1) / np.sqrt(sample.size)
            assert abs(sample.mean() - value) <= 4 * se + 1e-12
    # every session's first round is in the start state of a kind, never in the opening
    rounds = record(aug, strategy_rows(aug, model.clinician), 4000, seed=seed)
    first = rounds.state[rounds.step == 0]
    assert set(first) <= set(aug.opening.starts)
    if aug.opening.drawn:
        p = model.kinds.first_probabilities
        share = (first[:, None] == aug.opening.starts[None, :]).mean(axis=0)
        assert np.all(np.abs(share - p) <= 4 * np.sqrt(p * (1 - p) / first.size) + 1e-12)


def given_firsts(folder: Path, seed: int, n_kinds: int, next_kind: str):
    """The model with each kind given as the first, and with the first kind drawn and chosen
    (the same tables)."""
    firsts = {f"k{j}": opening_model(folder, seed, n_kinds, next_kind, f"k{j}")[0]
              for j in range(n_kinds)}
    return firsts, {way: opening_model(folder, seed, n_kinds, next_kind, way)[0]
                    for way in ("drawn", "robot")}


@settings(max_examples=8, deadline=None)
@given(st.integers(0, 10**6), st.integers(2, 3), st.sampled_from(["cycle", "robot"]))
def test_a_drawn_first_kind_is_worth_the_average_and_a_chosen_one_the_best(
        tmp_path_factory, seed, n_kinds, next_kind):
    firsts, ways = given_firsts(tmp_path_factory.mktemp("o"), seed, n_kinds, next_kind)
    given_values = np.array([solve_exact(m, "A").value for m in firsts.values()])
    p = ways["drawn"].kinds.first_probabilities
    drawn, robot = (solve_exact(ways[w], "A") for w in ("drawn", "robot"))
    assert drawn.value == pytest.approx(p @ given_values, abs=1e-9)
    assert robot.value == pytest.approx(given_values.max(), abs=1e-9)
    assert robot.value >= drawn.value - 1e-9            # a choice never hurts
    bounds = np.array([[b.p_min, b.p_max] for b in
                       (solve_exact(m, "A").bounds for m in firsts.values())])
    assert (robot.bounds.p_min, robot.bounds.p_max) == pytest.approx(
        (bounds[:, 0].min(), bounds[:, 1].max()), abs=1e-9)
    assert (drawn.bounds.p_min, drawn.bounds.p_max) == pytest.approx(p @ bounds, abs=1e-9)


@settings(max_examples=6, deadline=None)
@given(st.integers(0, 10**6), st.sampled_from(WAYS))
def test_identical_kinds_give_the_one_kind_models_answers(tmp_path_factory, seed, way):
    folder = tmp_path_factory.mktemp("o")
    many, _ = opening_model(folder, seed, *way, same=True)
    one = load_model(_write(folder, random_kinds_model_text(seed, 1, "cycle", same=True)))
    a, b = solve_exact(many, "A"), solve_exact(one, "A")
    assert a.value == pytest.approx(b.value, abs=1e-9)
    assert (a.bounds.p_min, a.bounds.p_max) == pytest.approx((b.bounds.p_min, b.bounds.p_max),
                                                             abs=1e-9)
    km, ko = kernel_model(many, "A"), kernel_model(one, "A")
    for q in ['Pmax=? [F<=4 "bad"]', 'R{"good"}min=? [C<=5]', 'Pmin=? [F "stopped"]']:
        assert check_kernel(km, parse_property(q)).value == \
            pytest.approx(check_kernel(ko, parse_property(q)).value, abs=1e-9)


def _write(folder: Path, text: str) -> Path:
    path = folder / f"m{abs(hash(text))}.toml"
    path.write_text(text)
    return path


@settings(max_examples=8, deadline=None)
@given(st.integers(0, 10**6), st.sampled_from(WAYS))
def test_the_structured_kernel_equals_the_generic_engine(tmp_path_factory, seed, way):
    from rtplan.pwd.batch import Shape, solve_models
    model, _ = opening_model(tmp_path_factory.mktemp("o"), seed, *way, max_triggers=3)
    exact = solve_exact(model, "A")
    got = solve_models(Shape.of_model(model), [model], ["A"])
    assert got.value[0] == pytest.approx(exact.value, abs=1e-9)
    assert got.p_target[0] == pytest.approx(exact.evaluation.p_stop, abs=1e-9)
    assert (got.p_min[0], got.p_max[0]) == pytest.approx((exact.bounds.p_min,
                                                          exact.bounds.p_max), abs=1e-9)


@pytest.mark.parametrize("way", [WAYS[2], WAYS[4]])
def test_drawn_models_at_infinite_concentration_are_the_model_and_gradients_are_exact(
        tmp_path, way):
    import dataclasses

    from rtplan.mdp import backward_induction
    from rtplan.sensitivity.gradient import gradients
    from rtplan.sensitivity.sampling import sample_models
    model, path = opening_model(tmp_path, 18, *way, max_triggers=4, max_rounds=10)
    exact = solve_exact(model, "A")
    aug = compile_episodic(model, "A")
    solution = backward_induction(aug.mdp, aug.horizon)
    got = sample_models(aug, solution, exact.decision_k(), 4, 1e14, seed=1)
    assert np.allclose(got.value, exact.value, rtol=1e-6, atol=1e-9)
    assert np.abs(got.regret).max() < 1e-6
    from rtplan.sensitivity.robust import (
        nominal_actions,
        nominal_offers,
        robust_backward_induction,
    )
    V, _ = robust_backward_induction(aug, 0.0)      # radius 0: the optimum, its own worst case
    worst, _ = robust_backward_induction(aug, 0.0, nominal_actions(aug, solution.policy),
                                         nominal_offers(aug, solution.policy))
    assert V[0, aug.mdp.initial] == pytest.approx(exact.value, abs=1e-9)
    assert worst[0, aug.mdp.initial] == pytest.approx(exact.value, abs=1e-9)
    wider, _ = robust_backward_induction(aug, 0.1)
    assert wider[0, aug.mdp.initial] <= exact.value + 1e-9
    # dV/dP(s'|s,a) of the opening's rows, against a difference quotient of the start's row
    grads = gradients(aug, solution)
    start = aug.pwd[aug.opening.starts[-1]]
    a = int(np.argmax(np.abs(grads.value[:, start]).sum(axis=1)))
    nz = np.flatnonzero(model.transitions[a, start] > 0)
    assert nz.size >= 2          # a direction within the row to move mass along
    h, (i, j) = 1e-6, nz[:2]
    values = []
    for d in (h, -h):
        P = model.transitions.copy()
        P[a, start, i] += d
        P[a, start, j] -= d
        moved = dataclasses.replace(model, transitions=P)
        values.append(solve_exact(moved, "A").value)
    quotient = (values[0] - values[1]) / (2 * h)
    assert grads.value[a, start, i] - grads.value[a, start, j] == pytest.approx(
        quotient, rel=1e-4, abs=1e-6)


def test_the_learners_choose_the_first_kind_and_their_strategies_are_exact(tmp_path):
    from rtplan.ql.learner import QLearner
    from rtplan.ql.protocol import play
    for way in (WAYS[0], WAYS[4]):
        model, _ = opening_model(tmp_path, 19, *way, max_rounds=8, max_triggers=3)
        aug = compile_episodic(model)
        learner = QLearner(aug, "counter-aware", seed=2)
        learner.train(3000)
        policy = learner.greedy_policy()
        width = aug.choice_after + (1 if len(model.offers) > 1 else 0) + \
            (0 if aug.opening.drawn else 1)
        assert policy.shape == (model.n_states, width)
        exact = evaluate(aug, strategy_rows(aug, policy)).value
        returns, _ = play(learner.sim, policy, 4000, seed=3)
        se = returns[:, 1].std(ddof=1) / np.sqrt(4000)
        assert abs(returns[:, 1].mean() - exact) <= 4 * se + 1e-12
        if not aug.opening.drawn:       # the greedy first kind: the best start by its Q
            starts = aug.pwd[aug.opening.starts]
            assert policy[0, -1] == int(np.argmax(learner.q[starts * aug.choice_after].max(1)))


def test_the_environment_opens_as_the_simulator_does(tmp_path):
    pytest.importorskip("gymnasium")
    from gymnasium.utils.env_checker import check_env

    from rtplan.gym import ReminiscenceEnv
    from rtplan.pwd.simulate import simulate
    for way in (WAYS[0], WAYS[3], WAYS[4]):
        model, _ = opening_model(tmp_path, 20, *way, max_rounds=12, max_triggers=3)
        env = ReminiscenceEnv(model, observe_counter=True)
        check_env(env, skip_render_check=True)
        aug = env.aug
        robot = not aug.opening.drawn
        rows = strategy_rows(aug, model.clinician, first=1 if robot else None)
        sessions = simulate(aug, rows, 40, seed=4)
        for i in range(40):
            obs, _ = env.reset(seed=4 if i == 0 else None)
            if robot:
                assert obs[0] == model.n_states           # no kind yet
            total, done = 0.0, False
            while not done:
                x = aug.opening.starts[1] if env.unwrapped._x == aug.opening.state else \
                    env.unwrapped._x
                action = int(aug.mdp.row_action[rows[x]])
                step = action if env.action_space.shape == () else \
                    np.array([action, 1 if robot and x != env.unwrapped._x else 0])
                obs, reward, terminated, truncated, _ = env.step(step)
                total += reward
                done = terminated or truncated
            assert total == pytest.approx(sessions.returns_undiscounted[i], abs=1e-9)


def test_a_strategy_file_keeps_the_first_kind(tmp_path, capsys):
    model, path = opening_model(tmp_path, 21, 3, "robot", "robot", max_triggers=3)
    policy = tmp_path / "p.json"
    assert main(["solve", "--model", str(path), "--reward", "A", "--json", "--policy-out",
                 str(policy)]) == 0
    solved = json.loads(capsys.readouterr().out)
    written = json.loads(policy.read_text())
    assert written["first"] == solved["first"] in model.kinds.names
    assert main(["check", "--model", str(path), "--reward", "A", "--policy", str(policy),
                 "R=? [C<=5]", "--json"]) == 0
    checked = json.loads(capsys.readouterr().out)
    assert checked["results"][0]["value"] == pytest.approx(
        solve_exact(model, "A").evaluation.value_undiscounted, abs=1e-9)
    # another first kind is another strategy, and worth no more
    other = next(k for k in model.kinds.names if k != written["first"])
    policy.write_text(json.dumps({**written, "first": other}))
    assert main(["check", "--model", str(path), "--reward", "A", "--policy", str(policy),
                 'R=? [C<=5]', "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["results"][0]["value"] <= \
        checked["results"][0]["value"] + 1e-9


@settings(max_examples=6, deadline=None)
@given(st.integers(0, 10**6), st.sampled_from(WAYS))
def test_a_model_with_an_opening_round_trips_exactly(tmp_path_factory, seed, way):
    folder = tmp_path_factory.mktemp("o")
    model, _ = opening_model(folder, seed, *way)
    again = load_model(_write(folder, to_explicit_toml(model)))
    assert again.kinds.opening == model.kinds.opening
    assert np.array_equal(again.kinds.first_probabilities, model.kinds.first_probabilities) \
        if model.kinds.first_probabilities is not None else \
        again.kinds.first_probabilities is None
    assert solve_exact(again, "A").value == solve_exact(model, "A").value


@pytest.mark.parametrize("way", [WAYS[2], WAYS[3]])
def test_a_model_with_an_opening_through_every_subcommand(tmp_path, capsys, way):
    model, path = opening_model(tmp_path, 14, *way, max_rounds=8, max_triggers=3)
    every_subcommand(path, tmp_path / "out", capsys, ('Pmax=? [F "trigger_k1"]',
                                                      'R{"A"}min=? [C<=8]',
                                                      'Pmin=? [F "opening"]'))
    fitted = load_model(tmp_path / "out" / "fit.toml")
    assert fitted.kinds.opening == model.kinds.opening


# -- bad input -------------------------------------------------------------------------------

@pytest.mark.parametrize("change, entry, fault", [
    (lambda t: re.sub(r"first_probabilities = \{k0 = [^,]*,", "first_probabilities = {k0 = 2.0,",
                      t), "kinds.first_probabilities", "sum to"),
    (lambda t: t.replace('first = "drawn"', 'first = "k1"'), "kinds.first_probabilities",
     'first = "drawn" only'),
    (lambda t: re.sub(r"first_probabilities = .*\n", "", t), "kinds.first_probabilities",
     "missing"),
    (lambda t: t.replace('first = "drawn"', 'first = "magic"'), "kinds.first",
     '"robot" or "drawn"'),
    (lambda t: t.replace('names = ["k0", "k1"]', 'names = ["k0", "robot"]'), "kinds.names[1]",
     "cannot name a kind"),
    (lambda t: re.sub(r"\b(a0)\b", r"first_\1", t), "space.actions", "the session's opening"),
])
def test_bad_openings_are_one_line_naming_the_entry(tmp_path, capsys, change, entry, fault):
    text = change(random_kinds_model_text(3, 2, "cycle", first="drawn"))
    path = tmp_path / "bad.toml"
    path.write_text(text)
    code = main(["model", "show", "--model", str(path)])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1
    assert str(path) in err and entry in err and fault in err, err


def test_an_opening_that_would_not_fit_in_memory_is_refused_with_the_estimate(
        tmp_path, monkeypatch):
    import dataclasses

    from rtplan.mdp.errors import ModelError
    from rtplan.pwd import forms
    model, _ = opening_model(tmp_path, 4, 3, "cycle", "drawn")
    wide = dataclasses.replace(model, actions=tuple(f"a{i}" for i in range(60)))
    need, entry = forms.memory_needed(wide)
    assert entry == "kinds.first"         # 60**3 plans of an action per kind
    assert need >= 60 ** 3 * 3 * model.kinds.base.n_states * forms.BYTES_PER_ENTRY
    monkeypatch.setattr(forms, "available_memory", lambda: need - 1)
    with pytest.raises(ModelError, match=r"kinds\.first.*GiB"):
        forms.check_memory(wide)
