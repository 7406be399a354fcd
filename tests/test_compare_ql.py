"""`rtplan compare-ql`: every row an exact evaluation, none better than the optimum."""

import json

import pytest

from rtplan import load_model
from rtplan.cli.main import main
from rtplan.pwd.exact import solve_exact

SHORT = ["--epochs", "40", "--episodes", "30", "--quiet"]
NAMES = ["optimum", "stationary-optimum", "revised", "standard", "counter-aware", "random",
         "always-easy", "clinician-rule"]


def run_json(capsys, *argv):
    assert main(["compare-ql", *SHORT, "--json", *argv]) == 0
    return json.loads(capsys.readouterr().out)


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    import contextlib
    import io
    out = tmp_path_factory.mktemp("cq")
    buffer = io.StringIO()
    with contextlib.redirect_stdout(buffer):
        assert main(["compare-ql", *SHORT, "--json", "--seeds", "2", "--out", str(out)]) == 0
    return json.loads(buffer.getvalue()), out


def test_rows_and_fields(report):
    r, _ = report
    assert [row["name"] for row in r["rows"]] == NAMES
    for row in r["rows"]:
        for key in ("value", "value_undiscounted", "gap_pct", "p_stop", "expected_rounds",
                    "expected_rr", "bad_share", "differs"):
            assert key in row
    by = {row["name"]: row for row in r["rows"]}
    for name in ("stationary-optimum", "revised", "standard", "counter-aware", "always-easy",
                 "clinician-rule"):
        assert set(by[name]["policy"]) == set(load_model("yuan2021").state_names)
    assert "policy" not in by["random"] and by["random"]["differs"] is None
    assert by["revised"]["seeds"] == 2 and "value" in by["revised"]["sd"]


def test_nothing_beats_the_optimum(report):
    r, _ = report
    exact = solve_exact(load_model("yuan2021"), "R1")
    by = {row["name"]: row for row in r["rows"]}
    assert by["optimum"]["value"] == pytest.approx(exact.value, abs=1e-9)
    assert by["optimum"]["gap_pct"] == 0 and by["optimum"]["differs"] == 0
    for row in r["rows"]:
        assert row["value"] <= exact.value + 1e-9
        assert row["gap_pct"] >= -1e-9
        assert exact.bounds.p_min - 1e-9 <= row["p_stop"] <= exact.bounds.p_max + 1e-9
    assert by["random"]["gap_pct"] > by["clinician-rule"]["gap_pct"] > 0


def test_outputs_are_written(report):
    r, out = report
    names = {p.name for p in out.iterdir()}
    for variant in ("revised", "standard", "counter-aware"):
        assert f"fig1_learning_{variant}.png" in names
        csv = (out / f"table2_{variant}.csv").read_text().splitlines()
        assert csv[0] == "session,step,state,index_form,k,action,action_name,choice"
        table = (out / f"table2_{variant}.md").read_text()
        assert "| Step | State [rel, emo, conf] | Action |" in table
    for png in ("fig2_policy.png", "exact_value_curve.png", "fig1_learning_revised.png"):
        assert (out / png).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert not [n for n in names if n.startswith(".")]          # no temporary files left
    assert sorted(r["wrote"]) == sorted(str(out / n) for n in names)


def test_one_variant_and_reproducible(capsys):
    a = run_json(capsys, "--variant", "revised", "--seed", "4")
    b = run_json(capsys, "--variant", "revised", "--seed", "4")
    assert [row["name"] for row in a["rows"]] == [n for n in NAMES
                                                 if n not in ("standard", "counter-aware")]
    assert a["rows"] == b["rows"]


def test_table_output(capsys):
    assert main(["compare-ql", *SHORT, "--variant", "standard"]) == 0
    out = capsys.readouterr().out
    assert "clinician-rule" in out and "gap %" in out and "within 1 %" in out


@pytest.mark.parametrize("argv, needle", [(["--seeds", "0"], "--seeds"),
                                          (["--epochs", "0"], "--epochs"),
                                          (["--reward", "R7"], "--reward")])
def test_bad_options(capsys, argv, needle):
    assert main(["compare-ql", *SHORT, *argv]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and needle in err


def test_out_must_be_a_folder(tmp_path, capsys):
    target = tmp_path / "file"
    target.write_text("x")
    assert main(["compare-ql", *SHORT, "--out", str(target)]) == 2
    assert "is a file" in capsys.readouterr().err


def test_the_progress_bar_reaches_its_total(capsys, monkeypatch):
    """The bar is drawn when stderr is a terminal; it ticks for each run and each exact curve,
    and ends full."""
    import io

    import rtplan.output.progress

    class Tty(io.StringIO):
        def isatty(self):
            return True

    err = Tty()
    monkeypatch.setattr(rtplan.output.progress.sys, "stderr", err)
    argv = ["compare-ql", "--epochs", "20", "--episodes", "30", "--seeds", "2",
            "--variant", "revised"]
    assert main(argv) == 0
    import re
    frames = [re.search(r"\] (\d+)/(\d+) ", f) for f in err.getvalue().split("\r")[1:]]
    done = [int(f[1]) for f in frames]
    assert all(int(f[2]) == 4 for f in frames)
    # drawn at most ten times a second: some ticks may share a frame, never go back
    assert done[0] == 0 and done[-1] == 4 and done == sorted(done)


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_batched_values_equal_one_by_one_evaluation(seed):
    """The curves' batched forward pass (numba, parallel over strategies) against
    evaluate() of each strategy, on random PwD models (sparse rows, other K and horizons)."""
    import numpy as np
    from helpers import random_pwd_model

    from rtplan import compile_episodic
    from rtplan.pwd.evaluate import evaluate, values_of_strategies
    from rtplan.strategies.rows import strategy_rows
    model = random_pwd_model(seed, max_rounds=6 + seed, choice_after=1 + seed % 3)
    aug = compile_episodic(model)
    rng = np.random.default_rng(seed)
    policies = rng.integers(0, model.n_actions, size=(40, model.n_states, aug.choice_after))
    batch = values_of_strategies(aug, policies)
    for p, (value, undiscounted) in zip(policies, batch, strict=True):
        e = evaluate(aug, strategy_rows(aug, p))
        assert value == pytest.approx(e.value, abs=1e-12)
        assert undiscounted == pytest.approx(e.value_undiscounted, abs=1e-12)
