"""The command line: what `rtplan solve --exact` and `rtplan model` print."""

import json
import subprocess
import sys

import numpy as np
import pytest
from helpers import BUNDLED

from rtplan import load_model
from rtplan.cli.main import main
from rtplan.model import to_explicit_toml
from rtplan.output.jsonout import jsonable
from rtplan.pwd.exact import solve_exact


def run_json(capsys, *argv):
    assert main(list(argv)) == 0
    out = capsys.readouterr().out

    def no_nan(value):
        raise AssertionError(f"JSON holds {value}")
    return json.loads(out, parse_constant=no_nan)


@pytest.fixture(scope="module")
def small_model(tmp_path_factory):
    """The bundled model with a short session, as an explicit file (LP cross-checks)."""
    text = to_explicit_toml(load_model(BUNDLED))
    text = text.replace("max_rounds = 50", "max_rounds = 6").replace("max_triggers = 15",
                                                                     "max_triggers = 2")
    path = tmp_path_factory.mktemp("m") / "small.toml"
    path.write_text(text)
    return path


@pytest.mark.parametrize("reward", ["R1", "R2"])
def test_solve_json_carries_the_answer(capsys, reward):
    r = run_json(capsys, "solve", "--exact", "--reward", reward, "--json")
    for key in ("value", "value_undiscounted", "p_stop", "p_stop_min", "p_stop_max",
                "expected_rounds", "method", "residual", "policy", "gamma", "precision",
                "stopping_rule", "read", "wrote"):
        assert key in r
    assert r["method"] == "backward-induction" and r["reward"] == reward
    assert r["p_stop_min"] <= r["p_stop"] <= r["p_stop_max"]
    assert 0 < r["expected_rounds"] <= 50
    model = load_model("yuan2021")
    assert set(r["policy"]) == set(model.state_names)
    assert all(set(by_k) == {"0", "1"} for by_k in r["policy"].values())
    exact = solve_exact(model, reward)
    assert r["value"] == exact.solution.values[0, exact.aug.mdp.initial]
    assert r["policy"] == jsonable(exact.strategy())
    assert all(a in model.actions for by_k in r["policy"].values() for a in by_k.values())


def test_solve_table_shows_the_numbers_and_every_state(capsys):
    assert main(["solve", "--exact"]) == 0
    out = capsys.readouterr().out
    exact = solve_exact(load_model("yuan2021"), "R1")
    shown = {line[:31].strip(): float(line[31:]) for line in out.splitlines()
             if line[:31].strip() in QUANTITIES}
    assert set(shown) == set(QUANTITIES)
    want = {"value at the start (discounted)": exact.value,
            "expected return, undiscounted": exact.evaluation.value_undiscounted,
            "P(stop), optimal strategy": exact.evaluation.p_stop,
            "P(stop), min over strategies": exact.bounds.p_min,
            "P(stop), max over strategies": exact.bounds.p_max,
            "expected rounds": exact.evaluation.expected_rounds,
            "expected relevant responses": exact.evaluation.expected_good,
            "share of bad moments": exact.evaluation.bad_share}
    for name, value in want.items():
        assert shown[name] == pytest.approx(value, rel=1e-5)      # printed to 6 digits
    strategy = exact.strategy()
    rows = {line.split()[0]: line for line in out.splitlines()
            if line.split() and line.split()[0] in strategy}
    assert set(rows) == set(strategy)
    for state, by_k in strategy.items():
        cells = rows[state].split()
        assert [c for c in cells if c in by_k.values()][:2] == [by_k[0], by_k[1]]


QUANTITIES = ("value at the start (discounted)", "expected return, undiscounted",
              "P(stop), optimal strategy", "P(stop), min over strategies",
              "P(stop), max over strategies", "expected rounds", "expected relevant responses",
              "share of bad moments")


def test_stationary_methods_agree(capsys):
    runs = {m: run_json(capsys, "solve", "--exact", "--form", "stationary", "--method", m,
                        "--json") for m in ("policy-iteration", "value-iteration", "lp")}
    for method, r in runs.items():
        assert r["method"] == method and r["converged"] and r["form"] == "stationary"
        assert r["value"] == pytest.approx(runs["policy-iteration"]["value"], abs=1e-6)
        assert r["bound"] <= 1e-6
    # with no trigger or round limit the PwD stops almost surely, whatever the strategy
    assert runs["lp"]["p_stop_min"] == 1.0 == runs["lp"]["p_stop_max"]


def test_value_iteration_precision_is_reported(capsys):
    r = run_json(capsys, "solve", "--exact", "--form", "stationary", "--method",
                 "value-iteration", "--precision", "1e-4", "--json")
    assert r["precision"] == 1e-4 and r["bound"] <= 1e-4 and r["converged"]


@pytest.mark.parametrize("method", ["backward-induction", "lp"])
def test_the_lp_meets_the_precision_it_reports(capsys, small_model, method):
    """The LP's answer is its greedy strategy evaluated exactly: a precision the solver alone
    could not promise (1e-12) is met and proven, and "converged" agrees with the numbers."""
    form = ["--form", "stationary"] if method == "backward-induction" else []
    r = run_json(capsys, "solve", "--exact", "--model", str(small_model), *form, "--method",
                 "lp", "--precision", "1e-12", "--json")
    assert r["precision"] == 1e-12
    assert r["converged"] == (r["bound"] <= r["precision"]) and r["converged"]
    assert r["lp_vs_strategy"] > r["bound"]     # the LP's own values are less exact


def test_precision_is_refused_where_it_means_nothing(capsys):
    for argv in (["solve"], ["solve", "--form", "stationary"], ["check", 'P=? [F "stopped"]',
                                                                  "--policy", "optimal"],
                 ["check", "--form", "stationary", "--method", "exact", 'Pmax=? [F "stopped"]']):
        assert main([*argv, "--precision", "1e-6"]) == 2
        err = capsys.readouterr().err
        assert err.startswith("rtplan: error: --precision: 1e-06:") and err.count("\n") == 1


def test_episodic_lp_cross_check(capsys, small_model):
    lp = run_json(capsys, "solve", "--exact", "--model", str(small_model), "--method", "lp",
                  "--json")
    bi = run_json(capsys, "solve", "--exact", "--model", str(small_model), "--json")
    assert lp["method"] == "lp" and lp["policy_method"] == "backward-induction"
    assert lp["converged"] and lp["bound"] <= lp["precision"] == 1e-9
    assert lp["value"] == pytest.approx(bi["value"], abs=lp["bound"] + 1e-12)
    assert lp["lp_vs_backward_induction"] <= lp["bound"] + 1e-12


def test_model_show_json_has_the_tables(capsys):
    r = run_json(capsys, "model", "show", "--json")
    model = load_model("yuan2021")
    assert r["states"] == model.state_names and r["actions"] == list(model.actions)
    for a, action in enumerate(model.actions):
        np.testing.assert_array_equal(np.array(r["transitions"][action]), model.transitions[a])
    assert set(r["choice"]["NR-Neg-No"]) == {"stop", "continue", "change"}
    assert r["episode"] == {"max_rounds": 50, "max_triggers": 15, "choice_after": 2,
                            "gamma": 0.95}
    assert r["rewards"]["relevance"]["R2"]["difficult"] == {"NR": -2.0, "IR": 3.0, "RR": 10.0}


def test_model_show_summary(capsys):
    from rtplan import compile_episodic, compile_stationary
    assert main(["model", "show"]) == 0
    out = capsys.readouterr().out
    model = load_model("yuan2021")
    assert out.startswith(f"rtplan model show: read {model.source} (model yuan2021)")
    for name in ("difficulty", "bad_state", "clarify", "comfort"):
        assert f"  {name}: holds" in out
    assert "choice (every state): P(stop) 0.3, P(continue) 0.4, P(change) 0.3" in out
    episodic, stationary = compile_episodic(model), compile_stationary(model)
    sizes = {line.split("  ")[0].strip(): line.split()[-4:] for line in out.splitlines()
             if line.startswith(("episodic", "stationary"))}
    assert sizes["episodic (per-round kernel)"] == [
        str(episodic.n_states), str(episodic.mdp.n_rows),
        str(int(episodic.mdp.labels["reachable"].sum())), str(int(episodic.live.sum()) + 2)]
    assert sizes["stationary"][-3:] == [str(stationary.n_states), str(stationary.mdp.n_rows),
                                        str(int(stationary.mdp.labels["reachable"].sum()))]
    # the unrolled count is the size of the explicit MDP the LP and the exports solve
    assert int(sizes["episodic (per-round kernel)"][-1]) == episodic.unroll().n_states


@pytest.mark.parametrize("argv", [[], ["solve"], ["model"], ["model", "show"],
                                  ["model", "explicit"], ["compare-ql"], ["sensitivity"],
                                  ["check"], ["pareto"], ["export"]])
def test_help_is_complete(capsys, argv):
    with pytest.raises(SystemExit) as info:
        main(argv + ["--help"])
    assert info.value.code == 0
    out = capsys.readouterr().out
    assert "usage: rtplan" in out
    options = {"solve": ("--exact", "--model", "--reward", "--form", "--method", "--json",
                         "--precision", "--constraint", "--policy-out", "--quiet"),
               "compare-ql": ("--variant", "--seeds", "--epochs", "--episodes", "--out",
                              "--json", "--quiet"),
               "sensitivity": ("--samples", "--concentration", "--radius", "--out", "--json"),
               "check": ("--file", "--drn", "--policy", "--policy-out", "--form", "--json"),
               "pareto": ("--x", "--with-ql", "--out", "--json"),
               "export": ("--format", "--from-drn", "--policy", "--prune", "--rounds")}
    for option in options.get(argv[0] if argv else "", ()):
        assert option in out


def test_version(capsys):
    with pytest.raises(SystemExit) as info:
        main(["--version"])
    assert info.value.code == 0 and capsys.readouterr().out.startswith("rtplan ")


@pytest.mark.parametrize("argv", [["solve", "--bogus"], ["solve", "--form", "weekly"], [],
                                  ["solve", "--precision", "-1"],
                                  ["solve", "--form", "stationary", "--method",
                                   "backward-induction"],
                                  ["model", "explicit"]])
def test_usage_errors_are_one_line_with_exit_2(capsys, argv):
    try:                                 # argparse exits; rtplan's own checks return
        code = main(argv)
    except SystemExit as exc:
        code = exc.code
    err = capsys.readouterr().err
    assert code == 2
    assert err.count("\n") == 1 and err.startswith("rtplan") and "Traceback" not in err


def test_python_dash_m_and_json_on_stdout_only():
    proc = subprocess.run([sys.executable, "-m", "rtplan", "solve", "--exact", "--json"],
                          capture_output=True, text=True, check=True)
    assert json.loads(proc.stdout)["model"] == "yuan2021"
    assert proc.stderr == ""
