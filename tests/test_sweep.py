"""Studies (`rtplan sweep`): the batched solver against the generic path, the study file's
faults, failed points as rows, resuming, and the executors (in-process, local processes, a real
Dask scheduler with two workers) giving the same table — also when a worker is killed."""

from __future__ import annotations

import csv
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest
from helpers import random_pwd_model

from rtplan import load_model
from rtplan.mdp.errors import ModelError
from rtplan.pwd.batch import Shape, solve_models
from rtplan.pwd.exact import solve_exact
from rtplan.sweep.run import run_study
from rtplan.sweep.study_file import read_study


def _write(tmp_path: Path, text: str, name: str = "study.toml") -> Path:
    p = tmp_path / name
    p.write_text(textwrap.dedent(text))
    return p


def _rows(folder: Path) -> list[dict]:
    with open(folder / "results.csv", newline="") as f:
        return list(csv.DictReader(f))


# --- the batched solver -------------------------------------------------------------------

@pytest.mark.parametrize("seed", range(6))
def test_batch_equals_generic_path_on_random_models(seed):
    """Random tables with zeros, choice rows with zeros, other episode sizes and gamma = 1:
    every number of the batched sweep is the generic path's (solve_exact)."""
    rng = np.random.default_rng(seed)
    model = random_pwd_model(seed, max_rounds=int(rng.integers(3, 15)),
                             max_triggers=int(rng.integers(1, 4)),
                             choice_after=int(rng.integers(1, 4)),
                             gamma=[0.9, 1.0, 0.6][seed % 3], sparsity=0.4)
    shape = Shape.of_model(model)
    got = solve_models(shape, [model])
    exact = solve_exact(model)
    # the structure laid out without rows is the compile's: what a session reaches, when
    from rtplan.mdp import forward_layers
    aug = exact.aug
    assert (shape.decision_k == aug.decision_k).all()
    start = np.zeros(aug.n_states, dtype=bool)
    start[[aug.mdp.initial, *shape.table_states]] = True
    assert (shape.active == forward_layers(aug.mdp, start, aug.horizon)[:aug.horizon]).all()
    assert got.value[0] == pytest.approx(exact.value, abs=1e-9)
    assert got.p_target[0] == pytest.approx(exact.evaluation.p_stop, abs=1e-12)
    assert got.steps[0] == pytest.approx(exact.evaluation.expected_rounds, abs=1e-9)
    assert got.p_min[0] == pytest.approx(exact.bounds.p_min, abs=1e-12)
    assert got.p_max[0] == pytest.approx(exact.bounds.p_max, abs=1e-12)
    margins, at_k = exact.margins(), exact.decision_k()
    for s, st in enumerate(model.states):
        if margins[st.name][at_k[st.name]]["margin"] > 1e-9:
            assert model.actions[got.first_round[0, s]] == exact.first_round()[st.name]


def test_batch_of_many_models_equals_one_by_one():
    """A batch solves each model as if alone (each reward set its own), bit for bit."""
    from rtplan.model.family import with_knobs
    base = load_model()
    models = [with_knobs(base, {"rel_easy": x}) for x in np.linspace(0.0, 1.5, 7)]
    rewards = ["R1", "R2"] * 3 + ["R1"]
    shape = Shape.of_model(base)
    together = solve_models(shape, models, rewards)
    for j, m in enumerate(models):
        alone = solve_models(shape, [m], [rewards[j]])
        assert together.value[j] == alone.value[0]
        assert together.p_max[j] == alone.p_max[0]
        assert (together.first_round[j] == alone.first_round[0]).all()
        assert together.value[j] == pytest.approx(solve_exact(m, rewards[j]).value, abs=1e-9)


# --- the study file -----------------------------------------------------------------------

GOOD = """
[study]
name = "t"
seeds = 2
analyses = ["solve", "check"]
[grid]
"rewards.emotion.Pos" = [1.0, 3.0]
knobs.rel_easy = [0.2, 0.5, 0.8]
[check]
properties = ['Pmax=? [F "stopped"]']
"""


@pytest.mark.parametrize("text, entry", [
    ("[study]\nanalyses = ['solve']\n[grid]\nfoo = [1]\n", "grid.foo"),
    ("[study]\n[grid]\nknobs.nope = [1.0]\n", "grid.knobs.nope"),
    ("[study]\n[grid]\nknobs.rel_easy = ['a']\n", "grid.knobs.rel_easy[0]"),
    ("[study]\n[grid]\nknobs.rel_easy = []\n", "grid.knobs.rel_easy"),
    ("[study]\n[ranges]\nknobs.rel_easy = [0, 1]\n", "ranges.knobs.rel_easy"),
    ("[study]\ndesign = 'sobol'\nsamples = 4\n[ranges]\nknobs.rel_easy = [1, 0]\n",
     "ranges.knobs.rel_easy"),
    ("[study]\ndesign = 'sobol'\nsamples = 4\n[ranges]\n'episode.max_rounds' = [1, 9]\n",
     "ranges.episode.max_rounds"),
    ("[study]\nanalyses = ['solve', 'nope']\n", "study.analyses[1]"),
    ("[study]\nseeds = -1\n", "study.seeds"),
    ("[study]\nanalyses = ['check']\n[check]\nproperties = ['P=? [F']\n",
     "check.properties[0]"),
    ("[study]\nanalyses = ['check']\n[check]\nproperties = ['P=? [F \"nolabel\"]']\n",
     "check.properties[0]"),
    ("[study]\n[grid]\nmodel = ['no_such_model']\n", "grid.model[0]"),
    ("[study]\n[grid]\nreward = ['R9']\n", "grid.reward[0]"),
    ("[study]\n[grid]\n'episode.gamma' = [1.5]\n", "grid.episode.gamma[0]"),
    ("[study]\n[grid]\n'ql.alpha' = [2.0]\n", "grid.ql.alpha[0]"),
    ("[study]\n[grid]\n'choice.continue' = [0.5]\n", "study.choice_rest"),
    ("[study]\n[bogus]\n", "bogus"),
    ("[study]\n[grid]\nknobs.rel_easy = [0.3]\n'knobs.rel_easy' = [0.5]\n",
     "grid.knobs.rel_easy"),
    ("[study]\ndesign = 'sobol'\nsamples = 4\n[grid]\nknobs.rel_easy = [0.3]\n[ranges]\n"
     "knobs.rel_easy = [0, 1]\n", "ranges.knobs.rel_easy"),
    ("[study]\n[compare-ql]\nepochs = 5\n", "compare-ql"),
])
def test_study_faults_name_the_entry(tmp_path, text, entry):
    with pytest.raises(ModelError) as err:
        read_study(_write(tmp_path, text))
    assert err.value.entry == entry, str(err.value)
    assert "\n" not in str(err.value)


def test_toml_syntax_fault_gives_line_and_column(tmp_path):
    with pytest.raises(ModelError, match=r"line 2, column"):
        read_study(_write(tmp_path, "[study]\nseeds = = 3\n"))


def test_cli_fault_is_one_line_exit_2(tmp_path):
    study = _write(tmp_path, "[study]\n[grid]\nknobs.nope = [1.0]\n")
    proc = subprocess.run([sys.executable, "-m", "rtplan", "sweep", str(study), "--out",
                           str(tmp_path / "out")], capture_output=True, text=True)
    assert proc.returncode == 2
    assert proc.stderr.count("\n") == 1 and "grid.knobs.nope" in proc.stderr
    assert not (tmp_path / "out").exists()


def test_points_cover_the_grid_and_the_draws(tmp_path):
    study = read_study(_write(tmp_path, """
        [study]
        design = "latin-hypercube"
        samples = 5
        [grid]
        knobs.rel_easy = [0.2, 0.5]
        [ranges]
        knobs.stay_easy = [0.0, 0.3]
        "choice.stop" = [0.1, 0.4]
        """))
    assert study.n_points == 10
    points = [study.point(i) for i in range(10)]
    assert [p["knobs.rel_easy"] for p in points] == [0.2] * 5 + [0.5] * 5
    draws = np.array([[p["knobs.stay_easy"], p["choice.stop"]] for p in points[:5]])
    # a Latin hypercube: one draw in each fifth of each range
    assert sorted(np.floor((draws[:, 0] / 0.3) * 5).astype(int)) == list(range(5))
    assert sorted(np.floor(((draws[:, 1] - 0.1) / 0.3) * 5).astype(int)) == list(range(5))
    assert all(p["knobs.stay_easy"] == q["knobs.stay_easy"] for p, q in zip(points[:5], points[5:]))


# --- running a study ------------------------------------------------------------------------

def test_solve_rows_are_the_exact_answers_and_bad_points_are_rows(tmp_path):
    """Every solve row equals solve_exact on the point's model; points whose values leave the
    model's domain, and an infeasible constraint, are rows carrying their error."""
    from rtplan.model.family import with_knobs
    study_file = _write(tmp_path, """
        [study]
        analyses = ["solve", "constrained"]
        [grid]
        knobs.rel_cut_ir = [-0.9, 0.7]      # 0.7 is above rel_cut_rr: no model
        "choice.stop" = [0.3, 0.75]         # with change = 0.3, continue (the rest) < 0
        reward = ["R1", "R2"]
        [constrained]
        constraint = 'P<=0.36 [F "stopped"]'
        """)
    study = read_study(study_file)
    run_study(study, tmp_path / "out", workers=1, fmt="csv", progress_enabled=False)
    rows = _rows(tmp_path / "out")
    assert len(rows) == 8 * 2
    base = load_model()
    for r in rows:
        if r["knobs.rel_cut_ir"] == "0.7":
            assert "rel_cut_ir" in r["error"] and r["value"] == ""
            continue
        if r["choice.stop"] == "0.75":
            assert "negative" in r["error"]
            continue
        model = with_knobs(base, {"rel_cut_ir": -0.9})
        model = __import__("dataclasses").replace(
            model, choice=np.tile([0.3, 0.4, 0.3], (18, 1)))
        exact = solve_exact(model, r["reward"])
        if r["analysis"] == "solve":
            assert r["error"] == ""
            assert float(r["value"]) == pytest.approx(exact.value, abs=1e-9)
            assert float(r["p_stop_max"]) == pytest.approx(exact.bounds.p_max, abs=1e-12)
            for name, action in exact.first_round().items():
                assert r[f"first.{name}"] == action
        else:
            feasible = exact.bounds.p_min <= 0.36
            assert (r["feasible"] == "true") == feasible
            assert ("infeasible" in r["error"]) == (not feasible)


STUDY = """
[study]
name = "resume"
seeds = 2
analyses = ["solve", "check", "compare-ql"]
[grid]
knobs.rel_easy = [0.2, 0.4, 0.6, 0.8]
"rewards.emotion.Pos" = [1.0, 2.0, 3.0]
[check]
properties = ['Pmin=? [F<=10 "stopped"]']
[compare-ql]
epochs = 30
episodes = 10
last_n = 50
top_runs = 20
greedy_runs = 5
"""


def test_executors_agree_and_a_resumed_study_is_the_same(tmp_path):
    study = read_study(_write(tmp_path, STUDY))
    assert study.n_chunks > 2
    here = run_study(study, tmp_path / "here", workers=1, fmt="csv", progress_enabled=False)
    assert here.computed == study.n_chunks and here.failed_rows == 0
    local = run_study(study, tmp_path / "local", workers=2, fmt="csv", progress_enabled=False)
    expected = (tmp_path / "here" / "results.csv").read_bytes()
    assert (tmp_path / "local" / "results.csv").read_bytes() == expected
    # lose two parts, as an interrupted run would; the rerun computes just those
    for c in (0, study.n_chunks - 1):
        (tmp_path / "local" / "parts" / f"chunk-{c:06d}.csv").unlink()
    again = run_study(study, tmp_path / "local", workers=2, fmt="csv", progress_enabled=False)
    assert (again.computed, again.resumed) == (2, study.n_chunks - 2)
    assert (tmp_path / "local" / "results.csv").read_bytes() == expected
    # a part cut short (its last row lost) and one with another header are computed again
    part = tmp_path / "local" / "parts" / "chunk-000001.csv"
    part.write_text("".join(part.read_text().splitlines(keepends=True)[:-1]))
    other = tmp_path / "local" / "parts" / "chunk-000002.csv"
    other.write_text(other.read_text().replace("point,", "points,", 1))
    again = run_study(study, tmp_path / "local", workers=1, fmt="csv", progress_enabled=False)
    assert again.computed == 2
    assert (tmp_path / "local" / "results.csv").read_bytes() == expected
    assert local.rows == len(_rows(tmp_path / "here")) == 12 * (1 + 1 + 2)
    # Parquet holds the same table
    import pyarrow.parquet as pq
    run_study(study, tmp_path / "local", workers=1, fmt="parquet", progress_enabled=False)
    table = pq.read_table(tmp_path / "local" / "results.parquet").to_pylist()
    # a table of the other format that an earlier run wrote is left as it was
    assert (tmp_path / "local" / "results.csv").read_bytes() == expected
    for a, b in zip(table, _rows(tmp_path / "here")):
        assert a["value"] == (float(b["value"]) if b["value"] else None)
        assert a["analysis"] == b["analysis"] and a["seed"] == (int(b["seed"]) if b["seed"]
                                                                 else None)


def test_a_changed_study_is_refused(tmp_path):
    path = _write(tmp_path, GOOD)
    run_study(read_study(path), tmp_path / "out", workers=1, fmt="csv", progress_enabled=False)
    path.write_text(GOOD.replace("0.8]", "0.9]"))
    proc = subprocess.run([sys.executable, "-m", "rtplan", "sweep", str(path), "--out",
                           str(tmp_path / "out"), "--format", "csv"],
                          capture_output=True, text=True)
    assert proc.returncode == 2 and "different study" in proc.stderr
    assert proc.stderr.count("\n") == 1 and proc.stdout == ""   # refused before any output


def test_summary_has_the_figures(tmp_path):
    run_study(read_study(_write(tmp_path, GOOD)), tmp_path / "out", workers=1, fmt="csv",
              progress_enabled=False)
    text = (tmp_path / "out" / "summary.md").read_text()
    for name in ("metrics_rewards_emotion_Pos.png", "strategy_knobs_rel_easy.png"):
        assert f"]({name})" in text
        assert (tmp_path / "out" / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "| solve | value |" in text


LONG = """
[study]
design = "sobol"
samples = 3000
[ranges]
knobs.rel_easy = [0.0, 1.0]
"rewards.emotion.Pos" = [0.0, 4.0]
"""


def _long_study(tmp_path: Path) -> Path:
    return _write(tmp_path, LONG, "long.toml")


@pytest.fixture(scope="module")
def long_table(tmp_path_factory) -> bytes:
    """The long study's table, computed in this process: what every executor must give."""
    where = tmp_path_factory.mktemp("long")
    run_study(read_study(_long_study(where)), where / "out", workers=1, fmt="csv",
              progress_enabled=False)
    return (where / "out" / "results.csv").read_bytes()


def _wait_for(predicate, timeout: float = 60.0) -> None:
    end = time.monotonic() + timeout
    while not predicate():
        if time.monotonic() > end:
            raise AssertionError("timed out")
        time.sleep(0.02)


def _parts(folder: Path) -> list[Path]:
    return sorted((folder / "parts").glob("chunk-*.csv"))


def test_interrupt_leaves_whole_parts_and_the_rerun_completes(tmp_path, long_table):
    study_file = _long_study(tmp_path)
    study = read_study(study_file)
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "rtplan", "sweep", str(study_file), "--out", str(out),
           "--workers", "2", "--format", "csv", "--quiet"]
    # Ctrl-C in a terminal reaches the whole process group: the workers too
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)
    _wait_for(lambda: len(_parts(out)) >= 3 if out.exists() else False)
    os.killpg(proc.pid, signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert "Traceback" not in err and "run the same command to resume" in err
    parts = _parts(out)
    assert 0 < len(parts) < study.n_chunks
    for p in parts:                        # every part is whole
        c = int(p.stem.split("-")[1])
        with open(p, newline="") as f:
            assert len(list(csv.DictReader(f))) == len(study.chunk(c))
    assert not list((out / "parts").glob(".*.tmp"))
    assert not (out / "results.csv").exists()
    rerun = subprocess.run(cmd + ["--json"], capture_output=True, text=True)
    assert rerun.returncode == 0, rerun.stderr
    import json
    report = json.loads(rerun.stdout)
    assert report["resumed"] >= len(parts) and report["computed"] + report["resumed"] == \
        study.n_chunks
    assert (out / "results.csv").read_bytes() == long_table


def test_local_pool_reruns_the_task_of_a_killed_worker(tmp_path, long_table):
    study_file = _long_study(tmp_path)
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "rtplan", "sweep", str(study_file), "--out", str(out),
           "--workers", "2", "--format", "csv", "--quiet", "--json"]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)

    def started():
        return list((out / "parts").glob(".started-*")) if (out / "parts").exists() else []

    _wait_for(lambda: len(_parts(out)) >= 2 and started() if out.exists() else False)
    pid = None
    for mark in started():
        try:
            pid = int(mark.read_text())
            break
        except (FileNotFoundError, ValueError):
            continue
    assert pid is not None
    os.kill(pid, signal.SIGKILL)
    stdout, err = proc.communicate(timeout=120)
    assert proc.returncode == 0, err
    assert (out / "results.csv").read_bytes() == long_table
    assert all(r["error"] == "" for r in _rows(out))


@pytest.mark.oracle("distributed")
def test_dask_cluster_with_a_killed_worker_gives_the_local_table(tmp_path, long_table):
    """A real `dask scheduler` and two `dask worker` processes on localhost; one worker is
    killed mid-study; the table equals the in-process one, no row lost or doubled."""
    from distributed import Client
    dask = Path(sys.executable).parent / "dask"
    scheduler_file = tmp_path / "scheduler.json"
    env = {**os.environ, "DASK_DISTRIBUTED__WORKER__DAEMON": "False"}
    procs = [subprocess.Popen([str(dask), "scheduler", "--scheduler-file", str(scheduler_file),
                               "--host", "127.0.0.1", "--port", "0",
                               "--dashboard-address", ":0"],
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env)]
    try:
        _wait_for(scheduler_file.exists, 60)
        for _ in range(2):
            procs.append(subprocess.Popen(
                [str(dask), "worker", "--scheduler-file", str(scheduler_file), "--nthreads", "1",
                 "--host", "127.0.0.1", "--dashboard-address", ":0"],
                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env))
        import json
        address = json.loads(scheduler_file.read_text())["address"]
        with Client(address, timeout="30s") as client:
            client.wait_for_workers(2, timeout=60)
            pids = list(client.run(os.getpid).values())
        study_file = _long_study(tmp_path)
        study = read_study(study_file)
        out = tmp_path / "out"
        run = subprocess.Popen([sys.executable, "-m", "rtplan", "sweep", str(study_file),
                                "--out", str(out), "--scheduler", address, "--format", "csv",
                                "--quiet"], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                               text=True)
        _wait_for(lambda: len(_parts(out)) >= 2 if out.exists() else False, 120)
        os.kill(pids[0], signal.SIGKILL)
        _, err = run.communicate(timeout=180)
        assert run.returncode == 0, err
        assert len(_parts(out)) == study.n_chunks
        assert (out / "results.csv").read_bytes() == long_table
    finally:
        for p in reversed(procs):
            p.terminate()
        for p in procs:
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                p.kill()


def test_compare_ql_rows_are_compare_qls_numbers(tmp_path):
    """A sweep's compare-ql rows, seed by seed, are what `rtplan compare-ql` reports for a
    single seed: the learned strategy's exact value, P(stop), rounds, gap and states that
    differ."""
    from rtplan.ql.compare import compare
    from rtplan.ql.protocol import ProtocolSettings
    study = read_study(_write(tmp_path, """
        [study]
        seeds = [3, 11]
        analyses = ["compare-ql"]
        [compare-ql]
        epochs = 40
        episodes = 10
        last_n = 50
        top_runs = 20
        greedy_runs = 5
        """))
    run_study(study, tmp_path / "out", workers=1, fmt="csv", progress_enabled=False)
    rows = _rows(tmp_path / "out")
    settings = ProtocolSettings(epochs=40, episodes=10, last_n=50, top_runs=20, greedy_runs=5)
    for r in rows:
        table = compare(load_model(), variants=("revised",), seeds=[int(r["seed"])],
                        settings=settings, threads=1)
        (learned,) = [row for row in table.rows if row.name == "revised"]
        assert float(r["value"]) == pytest.approx(learned.metrics["value"], rel=1e-12)
        assert float(r["p_stop"]) == pytest.approx(learned.metrics["p_stop"], rel=1e-12)
        assert float(r["rounds"]) == pytest.approx(learned.metrics["expected_rounds"],
                                                   rel=1e-12)
        assert float(r["gap_pct"]) == pytest.approx(learned.gap_pct, rel=1e-9, abs=1e-12)
        assert int(r["differs"]) == learned.differs
        assert {k[6:]: v for k, v in r.items() if k.startswith("first.")} == learned.policy
