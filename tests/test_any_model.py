"""Models of any shape (factors, rules, reward terms from the model file): random shapes against
the generic engine on the unrolled export, Storm on the DRN and PRISM exports, the occupancy LP,
finite differences, Monte Carlo and a fit; a one-factor model through every subcommand; the
bad inputs of the new sections."""

import json
import re
from pathlib import Path

import numpy as np
import pytest
from helpers import (
    random_factor_model_text,
    recovered_within,
    simulated_fit,
    storm_drn_values,
    storm_prism_values,
)
from hypothesis import example, given, settings
from hypothesis import strategies as st

from rtplan import compile_episodic, load_model
from rtplan.checking.kernel import check_kernel, kernel_model
from rtplan.cli.main import main
from rtplan.mdp.constrained import lagrangian, occupancy_lp
from rtplan.mdp.props.check import check
from rtplan.mdp.props.parse import parse_property
from rtplan.model import to_explicit_toml
from rtplan.pwd.evaluate import evaluate, stop_bounds
from rtplan.pwd.exported import explicit_model
from rtplan.strategies.rows import strategy_rows

ROOT = Path(__file__).resolve().parent.parent


def random_model(tmp: Path, seed: int, **kw):
    path = tmp / f"shape-{seed}.toml"
    csv = tmp / f"shape-{seed}.csv" if seed % 2 else None
    path.write_text(random_factor_model_text(seed, csv_path=csv, **kw))
    return load_model(path), path


def queries(model) -> list[str]:
    label = next(iter(model.space.level_labels()))
    component = next(iter(model.reward_components("A")))
    return ['Pmax=? [F "stopped"]', 'Pmin=? [F "stopped"]', 'Pmax=? [F<=3 "bad"]',
            f'Pmin=? [G !"{label}"]', 'Pmax=? ["listed" U "stopped"]',
            'R{"A"}max=? [C<=5]', 'R{"B"}min=? [C<=5]', f'R{{"{component}"}}max=? [C<=5]',
            'R{"good"}max=? [F "stopped" | "ended"]', 'R{"bad"}min=? [C<=5]']


@settings(max_examples=10, deadline=None)
@given(st.integers(0, 10**6))
def test_random_shapes_check_as_the_generic_engine_on_the_unrolled_export(tmp_path_factory, seed):
    model, _ = random_model(tmp_path_factory.mktemp("m"), seed)
    kernel = kernel_model(model, "A")
    explicit = explicit_model(model, reward_set=None)
    for q in queries(model):
        ours = check_kernel(kernel, parse_property(q)).value
        generic = check(explicit, parse_property(q)).value
        assert ours == pytest.approx(generic, abs=1e-9), q


@pytest.mark.oracle("stormpy")
@pytest.mark.parametrize("seed", [3, 8, 16, 28])
def test_random_shapes_against_storm_on_the_drn_and_prism_exports(tmp_path, capsys, seed):
    from rtplan.pwd.structures import structure
    model, path = random_model(tmp_path, seed)
    aug = compile_episodic(model, "A")
    # Storm drops a reward structure that is zero everywhere ("empty"), so none is asked for
    qs = [q for q in queries(model) if not q.startswith("R{")
          or structure(aug, q[3:q.index('"', 3)]).any()]
    ours = [check_kernel(kernel_model(model, "A"), parse_property(q)).value for q in qs]
    drn, prism = tmp_path / "m.drn", tmp_path / "m.prism"
    assert main(["export", "--model", str(path), "-o", str(drn), "--quiet"]) == 0
    assert main(["export", "--model", str(path), "--format", "prism", "-o", str(prism),
                 "--quiet"]) == 0
    capsys.readouterr()
    assert storm_drn_values(drn, qs) == pytest.approx(ours, abs=1e-6)
    assert storm_prism_values(prism, qs) == pytest.approx(ours, abs=1e-6)


@settings(max_examples=6, deadline=None)
@given(st.integers(0, 10**6), st.floats(0.1, 0.9))
@example(1618, 0.5)      # the least cost is the unconstrained one's, 1 ulp apart by two passes
def test_random_shapes_constrained_optimum_and_front_equal_the_occupancy_lp(
        tmp_path_factory, seed, share):
    from rtplan.mdp.constrained import pareto_front
    model, _ = random_model(tmp_path_factory.mktemp("m"), seed)
    aug = compile_episodic(model, "A")
    h, mdp, cost = aug.finite, aug.mdp, aug.stop_step
    low, free = stop_bounds(aug).p_min, lagrangian(h, mdp.reward, cost, np.inf)
    budget = low + share * (free.cost - low)
    ours = lagrangian(h, mdp.reward, cost, budget)
    lp = occupancy_lp(h, mdp.reward, cost, budget)
    assert ours.feasible and lp is not None
    assert ours.value == pytest.approx(lp[0], abs=1e-6)
    vertices = pareto_front(h, mdp.reward, cost)
    x, y = [v.cost for v in vertices], [v.reward for v in vertices]
    if len(x) > 1 and x[0] < budget < x[-1]:
        assert np.interp(budget, x, y) == pytest.approx(lp[0], abs=1e-6)


@settings(max_examples=8, deadline=None)
@given(st.integers(0, 10**6))
def test_random_shapes_round_trip_exactly_through_model_explicit(tmp_path_factory, seed):
    folder = tmp_path_factory.mktemp("m")
    model, _ = random_model(folder, seed)
    again_path = folder / "again.toml"
    again_path.write_text(to_explicit_toml(model))
    again = load_model(again_path)
    assert again.space.factors == model.space.factors and again.states == model.states
    assert (again.initial, again.change_to) == (model.initial, model.change_to)
    assert np.array_equal(again.transitions, model.transitions)
    assert np.array_equal(again.choice, model.choice)
    assert set(again.rules) == set(model.rules)
    assert all(np.array_equal(again.rules[n], model.rules[n]) for n in model.rules)
    assert np.array_equal(again.clinician, model.clinician)
    for rs in model.reward_sets:
        assert np.array_equal(again.reward_table(rs), model.reward_table(rs))
    assert again.reward_sets == model.reward_sets and again.stop_reward == model.stop_reward
    assert to_explicit_toml(again).split("\n", 2)[2] == to_explicit_toml(model).split("\n", 2)[2]


@pytest.mark.parametrize("seed", [2, 5, 19])
def test_components_and_stop_sum_to_the_reward_set(tmp_path, seed):
    model, _ = random_model(tmp_path, seed)
    from rtplan.pwd.structures import structure
    for rs in model.reward_sets:
        aug = compile_episodic(model, rs)
        total = sum(structure(aug, c) for c in model.reward_components(rs))
        stops = aug.stop_step * model.stop_reward
        assert np.allclose(total + stops, aug.mdp.reward, atol=1e-12)


@pytest.mark.parametrize("seed", [3, 9, 21])
def test_exact_values_agree_with_monte_carlo(tmp_path, seed):
    from rtplan.pwd.simulate import simulate
    model, _ = random_model(tmp_path, seed)
    aug = compile_episodic(model, "A")
    rows = strategy_rows(aug, model.clinician)
    exact = evaluate(aug, rows)
    returns = simulate(aug, rows, 4000, seed=seed).returns
    se = returns.std(ddof=1) / np.sqrt(returns.size)
    assert abs(returns.mean() - exact.value) <= 4 * se + 1e-12


@pytest.mark.parametrize("seed", [4, 15])
def test_simulate_then_fit_recovers_the_rows_visited_often(tmp_path, capsys, seed):
    model, path = random_model(tmp_path, seed, max_rounds=20)
    fit, counts = simulated_fit(tmp_path, path, 3000, 1)
    capsys.readouterr()
    assert (counts >= 1000).any()
    assert recovered_within(model, fit, counts, 1000)       # within 5 standard errors


def test_sweep_rows_equal_per_point_solves(tmp_path, capsys):
    from rtplan.pwd.exact import solve_exact
    from rtplan.sweep.params import point_model
    model, path = random_model(tmp_path, 8)
    level = model.space.factors[0].levels[0]
    name = f"rewards.{model.space.factors[0].name}.{level}"
    study = tmp_path / "study.toml"
    study.write_text(f'[study]\nname = "s"\nanalyses = ["solve"]\n\n'
                     f'[grid]\nmodel = ["{path}"]\n"{name}" = [-1.0, 0.0, 2.5]\n')
    out = tmp_path / "out"
    assert main(["sweep", str(study), "--out", str(out), "--quiet", "--workers", "1"]) == 0
    capsys.readouterr()
    import csv
    rows = list(csv.DictReader((out / "results.csv").open()))
    assert len(rows) == 3
    for row in rows:
        point = point_model(model, {name: float(row[name])}, "continue")
        exact = solve_exact(point, model.default_reward)
        assert float(row["value"]) == pytest.approx(exact.value, abs=1e-9)


def test_gym_environment_passes_check_env_with_factor_observations(tmp_path):
    pytest.importorskip("gymnasium")
    from gymnasium.utils.env_checker import check_env

    from rtplan.gym import ReminiscenceEnv
    model, _ = random_model(tmp_path, 28, max_rounds=40)
    for counter in (False, True):
        env = ReminiscenceEnv(model, observe_factors=True, observe_counter=counter)
        check_env(env, skip_render_check=True)
        obs, info = env.reset(seed=3)
        assert len(obs) == len(model.space.factors) + (2 if counter else 0)
        assert list(info["factors"]) == [f.name for f in model.space.factors]


def test_compare_ql_rows_are_exact_evaluations_of_their_strategies(tmp_path, capsys):
    model, path = random_model(tmp_path, 16)
    assert main(["compare-ql", "--model", str(path), "--epochs", "5", "--seeds", "1",
                 "--quiet", "--json", "--out", str(tmp_path / "out")]) == 0
    rows = {r["name"]: r for r in json.loads(capsys.readouterr().out)["rows"]}
    aug = compile_episodic(model)
    clinician = evaluate(aug, strategy_rows(aug, model.clinician)).as_dict()
    assert rows["clinician-rule"]["value"] == pytest.approx(clinician["value"], abs=1e-12)
    assert rows["clinician-rule"]["expected_good"] == \
        pytest.approx(clinician["expected_good"], abs=1e-12)
    simple = model.actions[0]
    always = evaluate(aug, strategy_rows(aug, [simple] * model.n_states))
    assert rows[f"always-{simple}"]["value"] == pytest.approx(always.value, abs=1e-12)


def test_sensitivity_gradients_equal_finite_differences_on_a_random_shape(tmp_path):
    import dataclasses

    from rtplan.mdp import backward_induction
    from rtplan.sensitivity.gradient import gradients
    model, _ = random_model(tmp_path, 19)
    aug = compile_episodic(model, "A")
    sol = backward_induction(aug.mdp, aug.horizon)
    g = gradients(aug, sol)
    a, s = 0, 0
    s_from = int(np.argmax(model.transitions[a, s]))
    s_to = (s_from + 1) % model.n_states
    eps = min(1e-6, float(model.transitions[a, s, s_from]) / 2)
    values = []
    for sign in (1, -1):
        P = np.array(model.transitions)
        P[a, s, s_from] -= sign * eps
        P[a, s, s_to] += sign * eps
        moved = compile_episodic(dataclasses.replace(model, transitions=P), "A")
        values.append(backward_induction(moved.mdp, moved.horizon).values[0, moved.mdp.initial])
    fd = (values[0] - values[1]) / (2 * eps)
    assert fd == pytest.approx(g.value[a, s, s_to] - g.value[a, s, s_from], rel=1e-4, abs=1e-6)


# -- one factor, every subcommand ------------------------------------------------------------

ONE_FACTOR = '''[model]
name = "mood-only"

[space]
factors = {mood = ["VeryLow", "Low", "Fair", "Good", "Great"]}
initial = "Fair"
actions = ["chat", "sing", "rest"]
forced_action = "offer"

[rules]
bad = "mood in {VeryLow, Low}"
good = "mood in {Good, Great}"
clinician = [{when = "bad", do = "rest"}, {do = "chat"}]

[transitions]
csv = "mood.csv"

[choice]
stop = 0.3
continue = 0.5
change = 0.2

[rewards]
mood = {VeryLow = -3.0, Low = -1.0, Fair = 0.5, Good = 1.5, Great = 3.0}
stop_reward = -1.0

[rewards.table]
calm = "calm.csv"

[episode]
max_rounds = 12
max_triggers = 3
choice_after = 2
gamma = 0.9
'''
# the paper model's names ("choice" is also the model file's section of the choice outcomes)
PAPER_WORDS = re.compile(r"\b(NR|IR|RR|Neg|Neu|Pos|emotion|confusion|relevance|relevant|"
                         r"negative|confused|easy|moderate|difficult|repeat|explain|comfort|"
                         r"R1|R2|yuan2021)\b")


def one_factor(tmp_path: Path) -> Path:
    rng = np.random.default_rng(7)
    levels = ["VeryLow", "Low", "Fair", "Good", "Great"]
    lines = ["action,state,next_state,prob"]
    for a in ("chat", "sing", "rest"):
        for s in levels:
            p = rng.dirichlet(np.ones(5))
            lines += [f"{a},{s},{t},{float(x)!r}" for t, x in zip(levels, p, strict=True)]
    (tmp_path / "mood.csv").write_text("\n".join(lines) + "\n")
    (tmp_path / "calm.csv").write_text("action,next_state,reward\nrest,Fair,1.0\nrest,Good,0.5\n")
    path = tmp_path / "mood.toml"
    path.write_text(ONE_FACTOR)
    return path


def test_a_one_factor_model_through_every_subcommand(tmp_path, capsys):
    path = one_factor(tmp_path)
    m, out = ["--model", str(path)], tmp_path / "out"
    out.mkdir()
    runs = [["solve", *m, "--json"], ["solve", *m, "--method", "lp"],
            ["solve", *m, "--form", "stationary"], ["solve", *m, "--reward", "calm"],
            ["solve", *m, "--constraint", 'P<=0.5 [F "stopped"]'],
            ["check", *m, 'Pmax=? [F "stopped"]', 'Pmin=? [F<=5 "mood_Great"]',
             'R{"good"}max=? [C<=12]', 'R{"mood"}max=? [C<=12]', "--policy", "clinician-rule"],
            ["check", *m, 'multi(R{"calm"}max=? [C<=12], Pmin=? [F "stopped"])'],
            ["export", *m, "-o", str(tmp_path / "m.drn")],
            ["export", *m, "--format", "prism", "-o", str(tmp_path / "m.prism")],
            ["export", *m, "--format", "json", "--form", "stationary", "-o",
             str(tmp_path / "m.json")],
            ["export", *m, "--format", "dot", "--policy", "clinician-rule", "--form",
             "stationary", "-o", str(tmp_path / "m.dot")],
            ["pareto", *m, "--out", str(out / "pareto")],
            ["simulate", *m, "--sessions", "200", "--seed", "1", "-o", str(tmp_path / "log.csv")],
            ["fit", str(tmp_path / "log.csv"), *m, "-o", str(tmp_path / "fit.toml")],
            ["compare-ql", *m, "--epochs", "5", "--seeds", "2", "--out", str(out / "cq")],
            ["sensitivity", *m, "--samples", "20", "--seed", "1", "--out", str(out / "sens")],
            ["study", *m, "--sessions", "20", "40", "--replicates", "2", "--seed", "1"],
            ["model", "show", *m], ["model", "show", *m, "--json"],
            ["model", "explicit", *m, "-o", str(tmp_path / "explicit.toml")]]
    for argv in runs:
        code = main([*argv, "--quiet"] if argv[0] not in ("model",) else argv)
        captured = capsys.readouterr()
        assert code == 0, (argv, captured.err)
        found = PAPER_WORDS.findall(captured.out)
        assert not found, (argv, sorted(set(found)))
    for written in ("m.drn", "m.prism", "m.json", "explicit.toml", "fit.toml", "log.csv"):
        text = (tmp_path / written).read_text()
        assert not PAPER_WORDS.findall(text.split("\n", 2)[-1]), written
    assert load_model(tmp_path / "explicit.toml").reward_sets == ("calm",)


# -- bad input -------------------------------------------------------------------------------

ROWS = "".join(f"{s} = [0.2, 0.2, 0.2, 0.2, 0.2]\n" for s in ("VeryLow", "Low", "Fair", "Good",
                                                              "Great"))
BASE = ONE_FACTOR.replace('[transitions]\ncsv = "mood.csv"', "[transitions.table.chat]\n" + ROWS
                          ).replace(
    'actions = ["chat", "sing", "rest"]', 'actions = ["chat"]').replace(
    'clinician = [{when = "bad", do = "rest"}, {do = "chat"}]', '').replace(
    '[rewards.table]\ncalm = "calm.csv"\n', '')


@pytest.mark.parametrize("change, entry, fault", [
    ('factors = {mood = []}', "space.factors.mood", "non-empty array of level names"),
    ('factors = {mood = ["VeryLow", "Low", "Low", "Good", "Great"]}', "space.factors.mood[2]",
     "listed twice"),
    ('factors = {mood = ["Very-Low", "Low", "Fair", "Good", "Great"]}', "space.factors.mood[0]",
     "ambiguous"),
    ('factors = {"mo-od" = ["VeryLow", "Low", "Fair", "Good", "Great"]}', "space.factors.mo-od",
     "ambiguous"),
    ('bad = "mood in {VeryLow, Low}"', "rules.bad", "unknown factor 'mod'"),
    ('bad = "mood in {VeryLow, Low}"', "rules.bad", "no level 'Awful'"),
    ('mood = {VeryLow', "rewards.mood.Awful", "no level 'Awful'"),
    ('initial = "Fair"', "space.initial", "not one of the model's listed states"),
    ('initial = "Fair"', "space.change_to", "not one of the model's listed states"),
    ('[rules]', "rules.bad", "missing key"),
])
def test_bad_input_is_one_line_naming_the_file_and_entry(tmp_path, capsys, change, entry, fault):
    text = BASE
    if fault == "unknown factor 'mod'":
        text = text.replace('bad = "mood in {VeryLow, Low}"', 'bad = "mod in {VeryLow, Low}"')
    elif fault == "no level 'Awful'" and entry == "rules.bad":
        text = text.replace('bad = "mood in {VeryLow, Low}"', 'bad = "mood in {Awful, Low}"')
    elif entry == "rewards.mood.Awful":
        text = text.replace("mood = {VeryLow = -3.0,", "mood = {Awful = 1.0, VeryLow = -3.0,")
    elif entry == "space.initial":
        text = text.replace('initial = "Fair"', 'initial = "Fair"\nstates = ["Low", "Good"]')
    elif entry == "space.change_to":
        text = text.replace('initial = "Fair"', 'initial = "Good"\nchange_to = "Fair"\n'
                            'states = ["Low", "Good"]')
        text = text.replace(ROWS, "Low = [0.5, 0.5]\nGood = [0.5, 0.5]\n")
    elif entry == "rules.bad" and fault == "missing key":
        text = text.replace('bad = "mood in {VeryLow, Low}"\n', "")
    else:
        text = re.sub(r"^factors = .*$", change, text, flags=re.M)
    path = tmp_path / "bad.toml"
    path.write_text(text)
    code = main(["model", "show", "--model", str(path)])
    err = capsys.readouterr().err
    assert code == 2
    assert err.count("\n") == 1 and str(path) in err and entry in err and fault in err, err


def test_a_row_with_mass_outside_the_listed_states_is_refused(tmp_path, capsys):
    (tmp_path / "p.csv").write_text("action,state,next_state,prob\nchat,Low,Low,0.5\n"
                                    "chat,Low,Fair,0.5\nchat,Good,Good,1.0\n")
    text = BASE.replace('initial = "Fair"', 'initial = "Low"\nstates = ["Low", "Good"]')
    text = text.replace("[transitions.table.chat]\n" + ROWS, '[transitions]\ncsv = "p.csv"\n')
    path = tmp_path / "bad.toml"
    path.write_text(text)
    code = main(["solve", "--model", str(path)])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1
    assert "line 3" in err and "'Fair' is not one of the model's listed states" in err, err


def test_the_second_bundled_model_is_what_its_script_writes_and_keeps_its_own_names(capsys):
    import importlib.util
    spec = importlib.util.spec_from_file_location(
        "make_engagement_model", ROOT / "analyses" / "make_engagement_model.py")
    script = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(script)
    assert script.main(["--check"]) == 0
    assert "as written" in capsys.readouterr().out
    model = load_model("engagement_fatigue")
    assert [f.name for f in model.space.factors] == ["engagement", "fatigue", "trigger"]
    assert model.n_states == 27 and model.reward_sets == ("standard", "gentle")
    assert model.kinds.names == ("photo", "music", "video") and model.kinds.robot_chooses
    assert main(["solve", "--model", "engagement_fatigue", "--json"]) == 0
    out = capsys.readouterr().out
    assert not PAPER_WORDS.findall(out)
    assert json.loads(out)["bad_states"] == [s for s, bad in zip(
        model.state_names, model.rules["bad"], strict=True) if bad]


def test_a_model_of_four_factors_and_72_states_through_the_command_line(tmp_path, capsys):
    import sys
    sys.path.insert(0, str(ROOT / "analyses" / "bench"))
    try:
        from shapes import random_model as bench_model
    finally:
        sys.path.remove(str(ROOT / "analyses" / "bench"))
    model = bench_model((3, 3, 2, 4), 6, 2, seed=3)
    path = tmp_path / "72.toml"
    path.write_text(to_explicit_toml(model))
    again = load_model(path)
    assert again.n_states == 72 and len(again.space.factors) == 4
    assert np.array_equal(again.transitions, model.transitions)
    m = ["--model", str(path), "--quiet"]
    for argv in (["solve", "--json"], ["check", 'Pmax=? [F "f3_L3"]', "--json"],
                 ["export", "-o", str(tmp_path / "72.drn")]):
        assert main([*argv, *m]) == 0, argv
    out = capsys.readouterr().out
    assert '"value"' in out
