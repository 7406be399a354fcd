"""Memory-trigger kinds: random models of 1-3 kinds, the next kind in turn or drawn, against
Storm on the exports, Monte Carlo and a fit; identical kinds give the one-kind model's answers;
the model file's faults."""

import dataclasses
import re
from pathlib import Path

import numpy as np
import pytest
from helpers import (
    assert_kernel_is_unrolled,
    every_subcommand,
    random_factor_model_text,
    random_kinds_model_text,
    recovered_within,
    simulated_fit,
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

WAYS = [(1, "cycle"), (2, "cycle"), (2, "drawn"), (3, "cycle"), (3, "drawn"), (2, "robot"),
        (3, "robot")]


def kinds_model(tmp: Path, seed: int, n_kinds: int, next_kind: str, **kw):
    path = tmp / f"kinds-{seed}-{n_kinds}-{next_kind}.toml"
    path.write_text(random_kinds_model_text(seed, n_kinds, next_kind, **kw))
    return load_model(path), path


def queries(model) -> list[str]:
    kinds = model.kinds    # the kind after the first: reached in an export (Storm drops a
    last = kinds.names[(kinds.first + 1) % kinds.n_kinds]     # label that holds nowhere)
    return ['Pmax=? [F "stopped"]', 'Pmin=? [F "stopped"]', f'Pmax=? [F "trigger_{last}"]',
            f'Pmin=? [!"trigger_{last}" U "stopped"]', 'R{"A"}max=? [C<=5]',
            'R{"A"}min=? [C<=5]', 'R{"bad"}max=? [C<=5]', 'Pmax=? [F<=3 "bad"]']


@settings(max_examples=10, deadline=None)
@given(st.integers(0, 10**6), st.sampled_from(WAYS))
def test_the_kernel_checker_equals_the_generic_engine_on_the_unrolled_export(
        tmp_path_factory, seed, way):
    model, _ = kinds_model(tmp_path_factory.mktemp("k"), seed, *way)
    assert_kernel_is_unrolled(model, queries(model))


@pytest.mark.oracle("stormpy")
@pytest.mark.parametrize("seed, way", [(1, WAYS[2]), (2, WAYS[3]), (3, WAYS[4]), (4, WAYS[1]),
                                       (8, WAYS[5]), (9, WAYS[6])])
def test_against_storm_on_the_drn_and_prism_exports(tmp_path, capsys, seed, way):
    model, path = kinds_model(tmp_path, seed, *way)
    qs = queries(model)
    ours = [check_kernel(kernel_model(model, "A"), parse_property(q)).value for q in qs]
    drn, prism = storm_on_both_exports(path, tmp_path, qs)
    capsys.readouterr()
    assert drn == pytest.approx(ours, abs=1e-6)
    assert prism == pytest.approx(ours, abs=1e-6)


@pytest.mark.parametrize("seed, way", [(5, WAYS[2]), (6, WAYS[3]), (7, WAYS[4]), (8, WAYS[6])])
def test_exact_values_agree_with_monte_carlo(tmp_path, seed, way):
    from rtplan.pwd.simulate import simulate
    model, _ = kinds_model(tmp_path, seed, *way)
    aug = compile_episodic(model)
    rows = strategy_rows(aug, model.clinician)
    exact = evaluate(aug, rows)
    sessions = simulate(aug, rows, 4000, seed=seed)
    for sample, value in ((sessions.returns, exact.value), (sessions.rounds,
                                                             exact.expected_rounds)):
        se = sample.std(ddof=1) / np.sqrt(sample.size)
        assert abs(sample.mean() - value) <= 4 * se + 1e-12


@settings(max_examples=8, deadline=None)
@given(st.integers(0, 10**6), st.sampled_from(WAYS[1:]))
def test_identical_kinds_give_the_one_kind_models_answers(tmp_path_factory, seed, way):
    folder = tmp_path_factory.mktemp("k")
    many, _ = kinds_model(folder, seed, *way, same=True)
    one, _ = kinds_model(folder, seed, 1, "cycle", same=True)
    a, b = solve_exact(many, "A"), solve_exact(one, "A")
    assert a.value == pytest.approx(b.value, abs=1e-9)
    assert (a.bounds.p_min, a.bounds.p_max) == pytest.approx((b.bounds.p_min, b.bounds.p_max),
                                                             abs=1e-9)
    km, ko = kernel_model(many, "A"), kernel_model(one, "A")
    for q in ['Pmax=? [F<=4 "bad"]', 'R{"good"}min=? [C<=5]', 'Pmin=? [F "stopped"]']:
        assert check_kernel(km, parse_property(q)).value == \
            pytest.approx(check_kernel(ko, parse_property(q)).value, abs=1e-9)


@settings(max_examples=6, deadline=None)
@given(st.integers(0, 10**6), st.sampled_from(WAYS))
def test_a_model_with_kinds_round_trips_exactly(tmp_path_factory, seed, way):
    folder = tmp_path_factory.mktemp("k")
    model, _ = kinds_model(folder, seed, *way)
    again_path = folder / "again.toml"
    again_path.write_text(to_explicit_toml(model))
    again = load_model(again_path)
    assert again.states == model.states and again.initial == model.initial
    assert np.array_equal(again.transitions, model.transitions)
    assert np.array_equal(again.kinds.change_to, model.kinds.change_to)
    assert again.kinds.next == model.kinds.next and again.kinds.first == model.kinds.first
    assert np.array_equal(again.reward_table("A"), model.reward_table("A"))
    assert all(np.array_equal(again.rules[n], model.rules[n]) for n in model.rules)


def test_simulate_then_fit_recovers_each_kinds_rows(tmp_path, capsys):
    model, path = kinds_model(tmp_path, 11, 3, "cycle", max_rounds=30, max_states=6,
                              max_triggers=10)
    fit, counts = simulated_fit(tmp_path, path, 8000, 2)
    capsys.readouterr()
    often = counts >= 1000
    kinds_seen = {model.kinds.names[s // model.kinds.base.n_states]
                  for s in np.flatnonzero(often.any(axis=0))}
    assert kinds_seen == set(model.kinds.names)        # every kind has rows seen that often
    assert recovered_within(model, fit, counts, 1000)       # within 5 standard errors
    # the fit keeps the kinds' blocks: nothing moves between kinds
    S = model.kinds.base.n_states
    for j in range(3):
        block = fit.transitions[:, j * S:(j + 1) * S]
        assert np.allclose(block.sum(-1), 1.0)
        assert np.all(np.delete(block, np.s_[j * S:(j + 1) * S], axis=2) == 0)


def test_a_kinds_family_knobs_move_only_its_block_and_their_gradients(tmp_path):
    from rtplan.model.family import knobs_of, with_knobs
    from rtplan.sensitivity.gradient import gradients, knob_gradients
    text = Path("models/yuan2021.toml").read_text()
    knobs = text[text.index("[transitions.knobs]") + len("[transitions.knobs]"):
                 text.index("[choice]")]
    body = re.sub(r"\[transitions\]\nfamily = \"yuan2021\"\n\n\[transitions\.knobs\]\n.*?"
                  r"(?=\[choice\])", "", text, flags=re.S)
    kinds = ('[kinds]\nnames = ["photo", "music"]\nnext = "cycle"\n\n'
             '[kinds.photo.transitions]\nfamily = "yuan2021"\n[kinds.photo.transitions.knobs]'
             + knobs + '[kinds.music]\nchange_to = "NR-Pos-No"\n[kinds.music.transitions]\n'
             'family = "yuan2021"\n[kinds.music.transitions.knobs]'
             + knobs.replace("rel_easy = 0.4765", "rel_easy = 1.2") + "\n")
    path = tmp_path / "kinds.toml"
    path.write_text(body.replace("[choice]", kinds + "[choice]", 1).replace(
        "max_rounds = 50", "max_rounds = 12").replace("max_triggers = 15", "max_triggers = 3"))
    model = load_model(path)
    assert model.n_states == 36 and "music.rel_easy" in knobs_of(model)
    moved = with_knobs(model, {"music.rel_easy": 0.7})
    assert np.array_equal(moved.transitions[:, :18], model.transitions[:, :18])
    assert not np.array_equal(moved.transitions[:, 18:], model.transitions[:, 18:])
    aug = compile_episodic(model)
    from rtplan.mdp import backward_induction
    sol = backward_induction(aug.mdp, aug.horizon)
    grads = knob_gradients(aug, gradients(aug, sol))
    h = 1e-5
    values = [solve_exact(with_knobs(model, {"music.rel_easy": 1.2 + d})).value for d in (h, -h)]
    assert grads["music.rel_easy"]["value"] == pytest.approx((values[0] - values[1]) / (2 * h),
                                                             rel=1e-4, abs=1e-6)


@settings(max_examples=8, deadline=None)
@given(st.integers(0, 10**6), st.integers(2, 3))
def test_the_robots_choice_of_kind_is_worth_at_least_every_order_and_draw(tmp_path_factory,
                                                                         seed, n_kinds):
    folder = tmp_path_factory.mktemp("k")
    robot, _ = kinds_model(folder, seed, n_kinds, "robot", max_triggers=3)
    cycle, _ = kinds_model(folder, seed, n_kinds, "cycle", max_triggers=3)
    rng = np.random.default_rng(seed)
    drawn = dataclasses.replace(robot, kinds=dataclasses.replace(
        robot.kinds, next="drawn", probabilities=rng.dirichlet(np.ones(n_kinds))))
    best = solve_exact(robot, "A")
    for other in (cycle, drawn):
        assert solve_exact(other, "A").value <= best.value + 1e-9
    assert set(best.offers().values()) <= set(robot.offers)
    # with identical kinds the choice is worth nothing
    same, _ = kinds_model(folder, seed, n_kinds, "robot", same=True, max_triggers=3)
    one, _ = kinds_model(folder, seed, 1, "cycle", same=True, max_triggers=3)
    assert solve_exact(same, "A").value == pytest.approx(solve_exact(one, "A").value, abs=1e-9)


def test_a_strategy_file_keeps_the_robots_offers(tmp_path, capsys):
    import json
    model, path = kinds_model(tmp_path, 12, 3, "robot", max_triggers=3)
    policy = tmp_path / "p.json"
    assert main(["solve", "--model", str(path), "--reward", "A", "--json", "--policy-out",
                 str(policy)]) == 0
    solved = json.loads(capsys.readouterr().out)
    assert set(solved["offers"]) == set(model.state_names)
    assert "offers" in json.loads(policy.read_text())
    assert main(["check", "--model", str(path), "--reward", "A", "--policy", str(policy),
                 "R=? [C<=5]", "--json"]) == 0
    checked = json.loads(capsys.readouterr().out)
    assert checked["results"][0]["value"] == pytest.approx(
        solve_exact(model, "A").evaluation.value_undiscounted, abs=1e-9)


def test_the_environment_takes_the_kind_offered_with_each_prompt(tmp_path):
    pytest.importorskip("gymnasium")
    from gymnasium.utils.env_checker import check_env

    from rtplan.gym import ReminiscenceEnv
    model, _ = kinds_model(tmp_path, 13, 3, "robot", max_rounds=30, max_triggers=4)
    env = ReminiscenceEnv(model, observe_factors=True)
    check_env(env, skip_render_check=True)
    obs, info = env.reset(seed=1)
    assert info["offers"] == list(model.offers) and len(obs) == len(model.space.factors)
    done, seen = False, set()
    while not done:
        obs, _, terminated, truncated, step = env.step(np.array([0, 2]))
        done = terminated or truncated
        if step.get("choice", {}).get("outcome") == "change":
            seen.add(model.space.factors[-1].levels[obs[-1]])
    assert seen <= {"k2"}          # every change led to the kind offered


# -- bad input -------------------------------------------------------------------------------

def _base(tmp_path: Path) -> str:
    text = random_kinds_model_text(3, 2, "drawn")
    return text


@pytest.mark.parametrize("change, entry, fault", [
    (lambda t: t.replace('names = ["k0", "k1"]', 'names = ["k0"]'), "kinds.k1", "unknown key"),
    (lambda t: re.sub(r"\[kinds\.k1\.transitions\.table\.(\w+)\]\n(?:.*\n)*?\n", "", t),
     "kinds.k1.transitions", "missing"),
    (lambda t: re.sub(r"probabilities = \{k0 = [^,]*,", "probabilities = {k0 = 0.9,", t),
     "kinds.probabilities", "sum to"),
    (lambda t: t.replace('next = "drawn"', 'next = "magic"'), "kinds.next", "must be one of"),
    (lambda t: re.sub(r"probabilities = .*\n", "", t.replace('next = "drawn"', 'next = "robot"'))
     .replace("max_triggers = 2", "max_triggers = 1"), "kinds.next", "never changes trigger"),
    (lambda t: t.replace('names = ["k0", "k1"]', 'names = ["k0", "k0"]'), "kinds.names[1]",
     "listed twice"),
    (lambda t: t.replace("[kinds]", '[transitions]\ncsv = "x.csv"\n\n[kinds]'), "transitions",
     "its own transitions"),
])
def test_bad_kinds_are_one_line_naming_the_entry(tmp_path, capsys, change, entry, fault):
    text = change(_base(tmp_path))
    path = tmp_path / "bad.toml"
    path.write_text(text)
    code = main(["model", "show", "--model", str(path)])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1
    assert str(path) in err and entry in err and fault in err, err


@pytest.mark.parametrize("seed", [3, 8, 21])
def test_a_model_of_one_declared_kind_is_the_model_without_kinds(tmp_path, seed):
    text = random_factor_model_text(seed)
    plain = tmp_path / "plain.toml"
    plain.write_text(text)
    base = load_model(plain)
    assert base.kinds is None
    # the same tables as the one kind "only" (its states named with the kind)
    one = text.replace("[transitions.table.", "[kinds.only.transitions.table.")
    one = one.replace("[rules]", '[kinds]\nnames = ["only"]\n\n[rules]', 1)
    head, choice = one.split("[choice.per_state]\n", 1)
    rows, rest = choice.split("\n\n", 1)
    rows = re.sub(r'^"([^"]+)"', r'"\1-only"', rows, flags=re.M)
    (tmp_path / "one.toml").write_text(head + "[choice.per_state]\n" + rows + "\n\n" + rest)
    kinds = load_model(tmp_path / "one.toml")
    assert kinds.kinds.names == ("only",) and kinds.n_states == base.n_states
    for reward_set in base.reward_sets:
        a, b = solve_exact(base, reward_set), solve_exact(kinds, reward_set)
        assert a.value == pytest.approx(b.value, abs=1e-12)
        assert (a.bounds.p_min, a.bounds.p_max) == pytest.approx(
            (b.bounds.p_min, b.bounds.p_max), abs=1e-12)


@pytest.mark.parametrize("next_kind", ["drawn", "robot"])
def test_a_model_with_kinds_through_every_subcommand(tmp_path, capsys, next_kind):
    _, path = kinds_model(tmp_path, 14, 2, next_kind, max_rounds=8, max_triggers=3)
    every_subcommand(path, tmp_path / "out", capsys,
                     ('Pmax=? [F "trigger_k1"]', 'R{"A"}min=? [C<=8]'))


def test_the_learners_choose_the_offer_and_their_rows_are_exact_evaluations(tmp_path):
    from rtplan.ql.compare import compare
    from rtplan.ql.protocol import ProtocolSettings
    model, _ = kinds_model(tmp_path, 15, 3, "robot", max_rounds=12, max_triggers=4)
    settings = ProtocolSettings(epochs=60, episodes=20, last_n=50, top=3, top_runs=20,
                                greedy_runs=5, trajectories=2)
    c = compare(model, "A", ("revised", "counter-aware"), (0,), settings, threads=1)
    aug = c.aug
    K = aug.choice_after
    for variant in ("revised", "counter-aware"):
        policy = c.runs[variant][0].best.policy
        assert policy.shape == (model.n_states, K + 1)       # the offer in the last column
        assert set(policy[:, K]) <= set(range(3))
        row = next(r for r in c.rows if r.name == variant)
        exact = evaluate(aug, strategy_rows(aug, policy))
        assert row.metrics["value"] == pytest.approx(exact.value, abs=1e-12)
        assert row.offers == {s: model.offers[o] for s, o in zip(model.state_names,
                                                                 policy[:, K], strict=True)}
    optimum = next(r for r in c.rows if r.name == "optimum")
    assert optimum.offers == solve_exact(model, "A").offers()


@settings(max_examples=10, deadline=None)
@given(st.integers(0, 10**6), st.sampled_from(WAYS))
def test_the_structured_kernel_equals_the_generic_engine(tmp_path_factory, seed, way):
    from rtplan.pwd.batch import Shape, scalarised_solver, solve_models
    model, _ = kinds_model(tmp_path_factory.mktemp("k"), seed, *way, max_triggers=3)
    exact = solve_exact(model, "A")
    got = solve_models(Shape.of_model(model), [model], ["A"])
    assert got.value[0] == pytest.approx(exact.value, abs=1e-9)
    assert got.p_target[0] == pytest.approx(exact.evaluation.p_stop, abs=1e-9)
    assert (got.p_min[0], got.p_max[0]) == pytest.approx((exact.bounds.p_min,
                                                          exact.bounds.p_max), abs=1e-9)
    first = exact.first_round()
    assert [model.actions[a] for a in got.first_round[0]] == [first[s]
                                                               for s in model.state_names]
    aug = compile_episodic(model, "A")
    best = scalarised_solver(aug, aug.mdp.reward, aug.stop_step, aug.mdp.gamma)
    if best is not None:            # the constrained search's pass, where it takes the model
        generic = aug.finite.scalarised(aug.mdp.reward, aug.stop_step, aug.mdp.gamma)
        for lam in (None, 0.0, 3.0):
            a, b = best(lam), generic(lam)
            assert (a.reward, a.cost) == pytest.approx((b.reward, b.cost), abs=1e-9)


@pytest.mark.parametrize("way", [WAYS[4], WAYS[6]])
def test_drawn_models_around_a_kinds_model_at_infinite_concentration_are_it(tmp_path, way):
    from rtplan.mdp import backward_induction
    from rtplan.sensitivity.sampling import sample_models
    # seed 18: offering the first kind instead of the optimum's costs 0.33 here, so a nominal
    # value that ignored the offers would show a regret
    model, _ = kinds_model(tmp_path, 18, *way, max_triggers=4, max_rounds=12)
    exact = solve_exact(model, "A")
    aug = compile_episodic(model, "A")
    solution = backward_induction(aug.mdp, aug.horizon)
    got = sample_models(aug, solution, exact.decision_k(), 4, 1e14, seed=1)
    assert np.allclose(got.value, exact.value, rtol=1e-6, atol=1e-9)
    assert np.abs(got.regret).max() < 1e-6      # the nominal strategy, its offers too


def test_the_bundled_kinds_are_worth_what_the_model_file_page_says(capsys):
    import importlib.util
    spec = importlib.util.spec_from_file_location(
        "kinds_worth", Path(__file__).resolve().parent.parent / "analyses" / "kinds_worth.py")
    script = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(script)
    model = load_model("engagement_fatigue")
    values = {name: solve_exact(m).value for name, m in script.variants(model).items()}
    robot = values.pop("the robot chooses")
    assert all(v <= robot + 1e-9 for v in values.values())       # a choice never hurts
    # the model file reference's walkthrough states these numbers: they are this model's
    readme = (Path(__file__).resolve().parent.parent / "docs" / "reference"
              / "model-file.md").read_text()
    said = re.search(r"The optimum \(value ([\d.]+), P\(stop\) ([\d.]+)", readme)
    assert float(said[1]) == round(robot, 3)
    for name, text in (("always photo", "over always photographs"),
                       ("always video", "over always videos"), ("drawn uniformly",
                                                                "over a uniform draw")):
        worth = re.search(rf"([\d.]+) {text}", readme)
        assert float(worth[1]) == round(robot - values[name], 3), name
    # and the first kind chosen, against each given and a draw
    firsts = {name: solve_exact(m) for name, m in script.first_variants(model).items()}
    chosen = firsts.pop("the robot chooses the first")
    said = re.search(r"the optimum opens with (\w+), value ([\d.]+): ([\d.]+) over opening "
                     r"with photographs, ([\d.]+) over\s+videos and ([\d.]+) over a uniform",
                     readme)
    assert said[1] == chosen.first_kind() and float(said[2]) == round(chosen.value, 3)
    for got, name in zip(said.groups()[2:], ("first always photo", "first always video",
                                             "first drawn uniformly"), strict=True):
        assert float(got) == round(chosen.value - firsts[name].value, 3), name
    assert all(f.value <= chosen.value + 1e-9 for f in firsts.values())


@pytest.mark.parametrize("bench", ["kinds", "shapes"])
def test_the_shape_benchmarks_run_and_their_paths_agree(capsys, bench):
    import importlib.util
    import sys
    folder = Path(__file__).resolve().parent.parent / "analyses" / "bench"
    sys.path.insert(0, str(folder))
    try:
        spec = importlib.util.spec_from_file_location(bench, folder / f"{bench}.py")
        script = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(script)
        if bench == "shapes":      # the two smallest shapes only: a smoke test, not a timing
            script.SIZES = script.SIZES[:2]
        assert script.main(["--repeat", "1", "--no-storm"]) == 0
    finally:
        sys.path.remove(str(folder))
    out = capsys.readouterr().out
    assert "(False)" not in out          # the structured and generic paths agree (kinds)
    assert ("three kinds / one kind" if bench == "kinds" else "targets:") in out


def test_a_kinds_csv_names_the_factors_states_and_its_choice_rows_the_models(tmp_path, capsys):
    model, path = kinds_model(tmp_path, 19, 2, "robot", max_triggers=3)
    S = model.kinds.base.n_states
    base = model.kinds.base.names
    block = model.transitions[:, S:, S:]                   # k1's own table
    lines = ["action,state,next_state,prob"]
    lines += [f"{a},{base[s]},{base[t]},{float(block[i, s, t])!r}"
              for i, a in enumerate(model.actions) for s in range(S) for t in range(S)
              if block[i, s, t] > 0]
    (tmp_path / "k1.csv").write_text("\n".join(lines) + "\n")
    text = path.read_text()
    text = re.sub(r"(\[kinds\.k1\.transitions\.table\.\w+\]\n(?:.*\n)*?\n)+",
                  '[kinds.k1.transitions]\ncsv = "k1.csv"\n\n', text, count=1)
    rows = "".join(f'"{n}" = {{stop = 0.2, continue = 0.5, change = 0.3}}\n'
                   for n in model.state_names)
    text = text.replace("[choice]\nstop = 0.25\ncontinue = 0.45\nchange = 0.3\n",
                        "[choice.per_state]\n" + rows)
    (tmp_path / "csv.toml").write_text(text)
    again = load_model(tmp_path / "csv.toml")
    assert np.array_equal(again.transitions, model.transitions)
    assert np.all(again.choice == [0.2, 0.5, 0.3])
    # a kind's CSV names the factors' states, not the model's (kind and all)
    (tmp_path / "k1.csv").write_text("\n".join(lines).replace(
        f",{base[0]},", f",{model.state_names[S]},", 1) + "\n")
    assert main(["model", "show", "--model", str(tmp_path / "csv.toml")]) == 2
    err = capsys.readouterr().err
    assert "kinds.k1.transitions.csv" in err and "is not a state of the model" in err, err


def test_robust_values_at_radius_0_are_the_optimum_with_the_robots_offers(tmp_path):
    from rtplan.mdp import backward_induction
    from rtplan.sensitivity.robust import (
        nominal_actions,
        nominal_offers,
        robust_backward_induction,
    )
    # seed 18: offering the first kind instead of the optimum's costs 0.33 here
    model, _ = kinds_model(tmp_path, 18, 3, "robot", max_triggers=4, max_rounds=12)
    aug = compile_episodic(model, "A")
    sol = backward_induction(aug.mdp, aug.horizon)
    start, best = aug.mdp.initial, sol.values[0, aug.mdp.initial]
    assert robust_backward_induction(aug, 0.0)[0][0, start] == pytest.approx(best, abs=1e-9)
    fixed = robust_backward_induction(aug, 0.0, nominal_actions(aug, sol.policy),
                                      nominal_offers(aug, sol.policy))[0][0, start]
    assert fixed == pytest.approx(best, abs=1e-9)
    assert robust_backward_induction(aug, 0.3)[0][0, start] <= best + 1e-12
