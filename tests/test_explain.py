"""``rtplan explain``: the best rule of each depth against brute force on small random models,
"proven" tested, every reported value re-evaluated through the files it writes, bad input."""

from __future__ import annotations

import itertools
import json

import numpy as np
import pytest
from helpers import random_factor_model_text, random_kinds_model_text

from rtplan.cli.main import main
from rtplan.explain.cells import Cells, candidate_tests
from rtplan.explain.report import explain
from rtplan.explain.rule import Leaf, Rule, Split
from rtplan.explain.search import Objective, Search
from rtplan.model import load_model
from rtplan.model.rules import condition_mask
from rtplan.pwd.evaluate import evaluate
from rtplan.pwd.forms import compile_episodic


def trees(n_tests: int, n_actions: int, depth: int):
    """Every tree of at most ``depth`` tests (repeats and useless tests included)."""
    yield from (Leaf(a) for a in range(n_actions))
    if depth == 0:
        return
    below = list(trees(n_tests, n_actions, depth - 1))
    for g in range(n_tests):
        for then, otherwise in itertools.product(below, below):
            yield Split(g, then, otherwise)


def brute_force(search: Search, cells: Cells, depth: int, budget: float = np.inf) -> float:
    """The best value over every tree of that depth and every choice beside it, each rule
    evaluated by the evaluator every command uses (not the search's own pass)."""
    aug = cells.aug
    best = -np.inf
    for tree in trees(len(search.tests), search.n_actions, depth):
        for offer, first in search.variants:
            rows = Rule(tree, search.tests, offer, first).rows(cells)
            ev = evaluate(aug, rows)
            if ev.p_stop <= budget + 1e-12 and ev.value > best:
                best = ev.value
    return best


def small_model(tmp_path, seed: int, kinds: bool = False):
    text = random_kinds_model_text(seed, 2, "cycle", max_states=6, max_rounds=4,
                                   first="robot") if kinds else \
        random_factor_model_text(seed, max_states=8, max_rounds=4)
    path = tmp_path / f"m{seed}.toml"
    path.write_text(text)
    return load_model(path)


@pytest.mark.parametrize("seed,kinds", [(3, False), (11, False), (5, True)])
def test_the_best_rule_of_depth_two_is_what_brute_force_finds(tmp_path, seed, kinds):
    model = small_model(tmp_path, seed, kinds)
    aug = compile_episodic(model)
    cells = Cells.of(aug)
    factors = tuple(f.name for f in model.space.factors)[:2]
    tests = candidate_tests(cells, (*factors, "run", "round"), round_step=2)[:4]
    search = Search(cells, tests)
    previous: list = []
    for depth in (0, 1, 2):
        found = search.best_of_depth(depth, previous)
        previous = [found.rule.tree]
        assert found.proven
        truth = brute_force(search, cells, depth)
        assert found.value == pytest.approx(truth, rel=1e-9, abs=1e-9)
        # the reported value is the rule's as every command evaluates it
        assert evaluate(aug, found.rule.rows(cells)).value == pytest.approx(found.value,
                                                                             abs=1e-9)


def test_under_a_constraint_the_rule_meets_it_and_brute_force_finds_no_better(tmp_path):
    model = small_model(tmp_path, 3)
    aug = compile_episodic(model)
    cells = Cells.of(aug)
    tests = candidate_tests(cells, (model.space.factors[0].name, "run"), round_step=2)[:3]
    free = Search(cells, tests).best_of_depth(2, [])
    p_free = evaluate(aug, free.rule.rows(cells)).p_stop
    p_min = aug.finite.optimum(reward=aug.stop_step, gamma=1.0, minimise=True).values[
        0, aug.mdp.initial]
    budget = float(p_min + 0.5 * (p_free - p_min))
    found = explain(model, constraint=f'P<={budget!r} [F "stopped"]', max_depth=2,
                    features=(model.space.factors[0].name, "run"), round_step=2,
                    all_depths=True)
    search = Search(cells, found.tests, Objective(cost=aug.stop_step, budget=budget))
    for size in found.sizes:
        assert size.evaluation.p_stop <= budget + 1e-12
        if size.found.proven:
            truth = brute_force(search, cells, size.found.depth, budget)
            assert size.found.value == pytest.approx(truth, rel=1e-9, abs=1e-9)


@pytest.mark.parametrize("seed", [9, 15])
def test_a_bound_no_single_action_meets_is_still_searched_at_every_depth(tmp_path, seed):
    # no start rule meets the bound, so the incumbent is -inf: the search must go on, not
    # report the first start rule as proven
    model = small_model(tmp_path, seed)
    aug = compile_episodic(model)
    cells = Cells.of(aug)
    tests = candidate_tests(cells, (model.space.factors[0].name, "run"), round_step=2)[:3]
    p_min = aug.finite.optimum(reward=aug.stop_step, gamma=1.0, minimise=True).values[
        0, aug.mdp.initial]
    single = min(evaluate(aug, Rule(Leaf(a), tests).rows(cells)).p_stop
                 for a in range(len(model.actions)))
    assert single > p_min + 1e-3, "the case needs a bound between the two"
    budget = float(p_min + 0.5 * (single - p_min))
    search = Search(cells, tests, Objective(cost=aug.stop_step, budget=budget))
    previous: list = []
    for depth in (0, 1, 2):
        found = search.best_of_depth(depth, previous)
        previous = [found.rule.tree]
        assert found.proven
        truth = brute_force(search, cells, depth, budget)
        if np.isfinite(truth):
            assert found.value == pytest.approx(truth, rel=1e-9, abs=1e-9)
            assert evaluate(aug, found.rule.rows(cells)).p_stop <= budget + 1e-9
        else:
            assert found.value == -np.inf
    assert np.isfinite(truth), "the case must reach a depth where some rule meets the bound"


def test_a_search_stopped_by_its_time_limit_says_so_and_its_bound_holds():
    aug = compile_episodic(load_model())
    cells = Cells.of(aug)
    tests = candidate_tests(cells)
    search = Search(cells, tests)
    proven = search.best_of_depth(1, [])
    stopped = Search(cells, tests).best_of_depth(1, [], time_limit=1e-4)
    assert proven.proven and not stopped.proven
    assert stopped.value <= proven.value + 1e-12 <= stopped.bound + 1e-9


def test_order_tests_in_the_rule_language():
    model = load_model()
    cells = Cells.of(compile_episodic(model))
    assert np.array_equal(condition_mask("emotion >= Neu", model.space),
                          condition_mask("emotion in {Neu, Pos}", model.space))
    late = condition_mask("round > 40", cells)
    assert np.array_equal(late, cells.levels[:, -1] >= 40)


def run_json(capsys, *argv) -> dict:
    capsys.readouterr()
    assert main(list(argv)) == 0
    return json.loads(capsys.readouterr().out)


def test_the_printed_values_are_those_of_the_files_it_writes(tmp_path, capsys):
    out = tmp_path / "explained"
    policy, rule = out / "strategy.json", out / "rule.toml"
    d = run_json(capsys, "explain", "--max-depth", "2", "--all-depths", "--time-limit", "60",
                 "--out", str(out), "--policy-out", str(tmp_path / "same.json"), "--json",
                 "--quiet")
    assert sorted(d["wrote"]) == sorted([str(tmp_path / "same.json"), str(policy), str(rule),
                                         str(out / "rule.png")])
    assert (tmp_path / "same.json").read_text() == policy.read_text()
    assert [s["proven"] for s in d["sizes"]] == [True, True, True]
    values = [s["value"] for s in d["sizes"]]
    assert values == sorted(values) and values[-1] <= d["optimum"] + 1e-9
    answer = d["sizes"][-1]
    checked = run_json(capsys, "check", "--policy", str(policy), 'P=? [F "stopped"]',
                       "R=? [C<=50]", "--json")["results"]
    assert checked[0]["value"] == pytest.approx(answer["p_stop"], abs=1e-12)
    assert checked[1]["value"] == pytest.approx(answer["value_undiscounted"], abs=1e-9)
    scored = run_json(capsys, "explain", "--rule", str(rule), "--json")
    assert scored["value"] == pytest.approx(answer["value"], abs=1e-9)
    assert scored["loss_share"] == pytest.approx(answer["loss_share"], abs=1e-12)
    assert (out / "rule.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_the_clinician_rule_scored_from_a_file_departs_where_the_optimum_differs(
        tmp_path, capsys):
    rule = tmp_path / "clinician.toml"
    rule.write_text('rule = [{when = "emotion = Neg", do = "comfort"},\n'
                    '        {when = "confusion = Yes", do = "repeat"}, {do = "easy"}]\n')
    d = run_json(capsys, "explain", "--rule", str(rule), "--json")
    named = run_json(capsys, "check", "--policy", "clinician-rule", 'P=? [F "stopped"]',
                     "--json")["results"][0]
    assert d["p_stop"] == pytest.approx(named["value"], abs=1e-12)
    assert d["departures"] and all(a["rule"] != a["optimum"] for a in d["departures"])
    assert all(a["worth"] >= -1e-9 for a in d["departures"])


def test_why_the_optimum_acts_as_it_does_in_a_state(capsys):
    d = run_json(capsys, "explain", "--state", "NR-Neg-Yes", "--json")
    aug = compile_episodic(load_model())
    policy = aug.finite.optimum().policy
    assert d["rows"]
    for row in d["rows"]:
        q = row["q"]
        assert q[row["best"]] == max(q.values())
        assert row["margin"] == pytest.approx(q[row["best"]] - q[row["runner_up"]])
        x = aug.state(aug.model.space.index("NR-Neg-Yes"), row["run"], row["changes"] + 1)
        taken = aug.mdp.action_names[aug.mdp.row_action[policy[row["round"] - 1, x]]]
        assert q[taken] == pytest.approx(q[row["best"]], abs=1e-12)


@pytest.mark.parametrize("text,entry", [
    ('rule = [{when = "mood = Neg", do = "comfort"}, {do = "easy"}]', "rule[0].when, column 1"),
    ('rule = [{when = "emotion = Sad", do = "comfort"}, {do = "easy"}]',
     "rule[0].when, column 11"),
    ('rule = [{when = "emotion = Neg", do = "hug"}, {do = "easy"}]', "rule[0].do"),
    ('rule = [{when = "emotion = Neg", do = "comfort"}]', "rule"),
    ('rule = [{when = "round > 99", do = "comfort"}, {do = "easy"}]', "rule[0].when"),
    ('rule = [\n{do = "easy"}\n', "line 3"),
    ('rules = []', "rules"),
])
def test_a_bad_rule_file_is_one_line_naming_the_entry(tmp_path, capsys, text, entry):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    capsys.readouterr()
    assert main(["explain", "--rule", str(path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and str(path) in err and entry in err, err


@pytest.mark.parametrize("argv,option", [
    (["--loss", "-0.1"], "--loss"), (["--max-depth", "40"], "--max-depth"),
    (["--features", "emotion,mood"], "--features"), (["--round-step", "0"], "--round-step"),
    (["--state", "XX-Neg-Yes"], "--state"), (["--time-limit", "0"], "--time-limit"),
])
def test_bad_options_are_one_line_and_exit_2(capsys, argv, option):
    capsys.readouterr()
    assert main(["explain", *argv, "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and option in err, err


def dtcontrol_tree(folder, features: np.ndarray, actions: np.ndarray) -> tuple[int, np.ndarray]:
    """dtControl's CART tree (axis-aligned, entropy) of the controller ``features -> actions``
    given as its CSV format: its node count and its action on every row."""
    import shutil
    import subprocess
    csv = folder / "optimum.csv"
    lines = ["#NON-PERMISSIVE", f"#BEGIN {features.shape[1]} 1"]
    lines += [",".join(map(str, [*row, a])) for row, a in zip(features, actions, strict=True)]
    csv.write_text("\n".join(lines) + "\n")
    dtcontrol = shutil.which("dtcontrol")
    assert dtcontrol is not None, "dtcontrol (the test extra) is not installed"
    subprocess.run([dtcontrol, "--input", csv.name, "--output", "out", "--use-preset", "cart"],
                   cwd=folder, check=True, capture_output=True)
    stats = json.loads((folder / "benchmark.json").read_text())["optimum"]["classifiers"]
    tree = json.loads((folder / "out" / "cart" / "optimum" / "cart.json").read_text())

    def act(node, row) -> int:
        while node["children"]:
            split = node["split"]
            i = int(split["lhs"]["var"].split("_")[1])
            assert split["op"] == "<=" and split["lhs"]["coeff"] == 1
            node = node["children"][0 if row[i] <= split["rhs"] else 1]
        return int(node["actual_label"][0])

    return stats["cart"]["stats"]["nodes"], np.array([act(tree, row) for row in features])


@pytest.mark.parametrize("which", ["bundled", 3, 11])
def test_the_exact_tree_of_the_optimum_is_no_larger_than_dtcontrols(tmp_path, which):
    from rtplan.explain.report import _optimal_cells, exact_tree
    from rtplan.explain.rule import leaves
    model = load_model() if which == "bundled" else small_model(tmp_path, int(which))
    cells = Cells.of(compile_episodic(model))
    target, _ = _optimal_cells(cells)
    reached = np.flatnonzero(target >= 0)
    ours = exact_tree(cells)
    assert np.array_equal(ours.per_cell(cells)[reached], target[reached])
    nodes, theirs = dtcontrol_tree(tmp_path, cells.levels[reached], target[reached])
    assert np.array_equal(theirs, target[reached])
    assert 2 * leaves(ours.tree) - 1 <= nodes
