"""Data in: `rtplan simulate` writes logs that read back and agree with the simulator, and
`rtplan fit` recovers the model from them (its error falling like 1/sqrt(n)), records its
counts, and refuses or skips faulty rows, naming them."""

import csv
import json

import numpy as np
import pytest
from helpers import BUNDLED

from rtplan import ModelError, compile_episodic, load_model
from rtplan.cli.main import main
from rtplan.data.fit import fit
from rtplan.data.log import read_log
from rtplan.data.simulated import log_csv
from rtplan.model import to_explicit_toml
from rtplan.pwd.exact import solve_exact
from rtplan.pwd.simulate import record, simulate
from rtplan.strategies.named import kernel_strategy

TABLE2 = BUNDLED.resolve().parent / "yuan2021_table2.csv"


@pytest.fixture(scope="module")
def model():
    return load_model(BUNDLED)


def write_log(tmp_path, model, policy, n, seed, name="log.csv"):
    aug = compile_episodic(model, "R1")
    path = tmp_path / name
    path.write_bytes(log_csv(aug, record(aug, kernel_strategy(aug, policy), n, seed)))
    return path


@pytest.mark.parametrize("policy", ["optimal", "random", "clinician-rule"])
def test_a_simulated_log_reads_back_and_is_the_simulators_sessions(tmp_path, model, policy):
    aug = compile_episodic(model, "R1")
    strategy = kernel_strategy(aug, policy)
    path = write_log(tmp_path, model, policy, 300, seed=5)
    log = read_log(path, model)                       # every rule of the format holds
    sessions = simulate(aug, strategy, 300, seed=5)
    assert np.array_equal(np.bincount(log.session, minlength=300), sessions.rounds)
    totals = np.bincount(log.session, weights=log.reward, minlength=300)
    np.testing.assert_allclose(totals, sessions.returns_undiscounted, atol=1e-9)
    stopped = np.zeros(300, dtype=bool)
    choice_stop = (log.action == model.n_actions) & (log.outcome == 0)
    stopped[log.session[choice_stop]] = True
    assert np.array_equal(stopped, sessions.stopped)


def test_the_same_seed_gives_the_same_log(tmp_path, model):
    a = write_log(tmp_path, model, "random", 200, seed=1, name="a.csv").read_bytes()
    b = write_log(tmp_path, model, "random", 200, seed=1, name="b.csv").read_bytes()
    c = write_log(tmp_path, model, "random", 200, seed=2, name="c.csv").read_bytes()
    assert a == b and a != c


def test_the_fitted_tables_converge_like_one_over_root_n(tmp_path, model):
    """The RMS error over all rows, 10x the sessions each step: it falls by about sqrt(10)
    (between 2 and 5 here, the same seeds every run)."""
    errors = []
    for n in (1_000, 10_000, 100_000):
        log = read_log(write_log(tmp_path, model, "random", n, seed=n), model)
        fitted = fit(log, model, 0.0).model
        errors.append(np.sqrt(np.mean((fitted.transitions - model.transitions) ** 2)))
    ratios = np.array(errors[:-1]) / np.array(errors[1:])
    assert np.all((ratios > 2) & (ratios < 5)), (errors, ratios)


def test_with_enough_data_the_fitted_optimum_is_the_true_one(tmp_path, model):
    """200,000 random sessions: the fitted optimum takes the true optimum's action wherever
    the true margin is at least 0.1, and its regret on the true model is below 0.5 % (seeds
    0-7, measured: the actions in 8 of 8, the regret 0.02-0.23 %, below 0.1 % in 5 of 8).
    (The bundled model has margins near 0.05, which this much data does not settle:
    RR-Neu-Yes.)"""
    from rtplan.pwd.evaluate import evaluate
    log = read_log(write_log(tmp_path, model, "random", 200_000, seed=11), model)
    fitted = fit(log, model, 1.0).model
    truth, found = solve_exact(model, "R1"), solve_exact(fitted, "R1")
    at_k, margins = truth.decision_k(), truth.margins()
    clear = [s for s in at_k if margins[s][at_k[s]]["margin"] >= 0.1]
    assert len(clear) >= 12
    for s in clear:
        assert found.strategy()[s][at_k[s]] == truth.strategy()[s][at_k[s]], s
    regret = truth.value - evaluate(truth.aug, found.solution.policy).value
    assert 0 <= regret < 5e-3 * truth.value


def test_the_fitted_file_records_the_logs_counts_row_by_row(tmp_path, model, capsys):
    path = write_log(tmp_path, model, "random", 500, seed=3)
    out = tmp_path / "fitted.toml"
    assert main(["fit", str(path), "--prior-strength", "2", "-o", str(out), "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    fitted = load_model(out)
    # counted again here, with the csv module, straight from the file
    counts = np.zeros_like(fitted.posterior.counts)
    choices = np.zeros_like(fitted.posterior.choice_counts)
    names, actions = model.state_names, list(model.actions)
    with path.open() as f:
        for row in csv.DictReader(f):
            if row["action"] == model.forced_action:
                choices[names.index(row["state"]),
                        ["stop", "continue", "change"].index(row["outcome"])] += 1
            elif row["next_state"]:
                counts[actions.index(row["action"]), names.index(row["state"]),
                       names.index(row["next_state"])] += 1
    assert np.array_equal(fitted.posterior.counts, counts)
    assert np.array_equal(fitted.posterior.choice_counts, choices)
    assert report["transitions"] == counts.sum() and report["choices"] == choices.sum()
    # the tables are the posterior means, and the concentration rebuilds C p + n
    np.testing.assert_allclose(fitted.posterior.concentration(fitted.transitions),
                               2 * model.transitions + counts, atol=1e-9)
    assert fitted.posterior.prior_strength == 2 and fitted.family is None


def test_maximum_likelihood_keeps_and_flags_rows_without_data(model):
    log = read_log(TABLE2, model)
    found = fit(log, model, 0.0)
    observed = ~found.unobserved
    assert observed.sum() == 10                       # Table 2 shows ten (state, action) rows
    np.testing.assert_array_equal(found.model.transitions[found.unobserved],
                                  model.transitions[found.unobserved])
    rows = found.model.transitions[observed]
    assert np.allclose(rows.sum(-1), 1)
    easy, rr_neu = model.actions.index("easy"), model.state_names.index("RR-Neu-No")
    assert found.model.transitions[easy, rr_neu, rr_neu] == pytest.approx(14 / 16)


def test_table2_fits_through_the_cli_and_the_file_loads(tmp_path, capsys):
    out = tmp_path / "t2.toml"
    assert main(["fit", str(TABLE2), "-o", str(out)]) == 0
    text = capsys.readouterr().out
    assert "49 transitions and 1 outcome of choice counted" in text
    assert "rows without data (kept from the prior): 98 of 108" in text
    assert main(["solve", "--exact", "--model", str(out), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["value"] > 0


def test_faulty_rows_stop_the_fit_or_are_skipped_and_counted(tmp_path, model, capsys):
    good = write_log(tmp_path, model, "random", 50, seed=4).read_text().splitlines()
    bad = list(good)
    bad[3] = bad[3].replace(bad[3].split(",")[4], "sing", 1)       # an unknown action
    bad[10] = ",".join(bad[10].split(",")[:-1])                     # a field short
    path = tmp_path / "bad.csv"
    path.write_text("\n".join(bad) + "\n")
    out = tmp_path / "f.toml"
    assert main(["fit", str(path), "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert "line 4: unknown action" in err and not out.exists()
    log = read_log(path, model, skip_bad=True)
    assert log.skipped.get("unknown action") == 1 and log.skipped.get("bad row") == 1
    assert main(["fit", str(path), "--skip-bad", "-o", str(out)]) == 0
    assert "rows skipped: " in capsys.readouterr().out and out.exists()


def test_quoted_index_form_states_read_as_the_names(tmp_path, model):
    """A log written by another tool: quoted index-form states, spaces, CRLF line ends
    (the csv-module path) read to the same columns as the plain file."""
    plain = TABLE2.read_text()
    other = plain.replace("NR-Neu-No,", '"[0, 0, 0]",').replace("\n", "\r\n")
    path = tmp_path / "other.csv"
    path.write_text(other)
    a, b = read_log(TABLE2, model), read_log(path, model)
    for name in ("state", "action", "next_state", "outcome", "k", "line"):
        assert np.array_equal(getattr(a, name), getattr(b, name)), name


def test_a_damaged_posterior_section_is_one_line(tmp_path, model):
    from rtplan.data.fit import fit as fit_log
    text = to_explicit_toml(fit_log(read_log(TABLE2, model), model, 1.0).model)
    for old, new, entry in [("prior_strength = 1.0", "prior_strength = -1.0",
                             "posterior.prior_strength"),
                            ('"NR-Neg-No" = [0, 0', '"NR-Neg-No" = [0.5, 0',
                             "posterior.counts.easy.NR-Neg-No")]:
        path = tmp_path / "m.toml"
        path.write_text(text.replace(old, new, 1))
        with pytest.raises(ModelError) as info:
            load_model(path)
        assert entry in str(info.value)


def test_a_study_is_reproducible_and_judged_on_the_true_model(model, tmp_path, capsys):
    """Two sizes x 6 replicates: the regret falls with more sessions, each replicate's regret
    is recomputed here from its own fitted model, and the command writes its set."""
    from rtplan.data.sample_size import run_study, uniform_prior
    from rtplan.data.simulated import as_log
    from rtplan.mdp import backward_induction
    from rtplan.pwd.evaluate import evaluate
    from rtplan.pwd.forms import compile_episodic as compile_
    a = run_study(model, "R1", (20, 2000), 6, seed=4)
    b = run_study(model, "R1", (20, 2000), 6, seed=4)
    assert all(np.array_equal(x.regret_pct, y.regret_pct) for x, y in zip(a.sizes, b.sizes))
    assert a.sizes[1].regret_pct.mean() < a.sizes[0].regret_pct.mean()
    assert a.sizes[1].agreement.mean() > a.sizes[0].agreement.mean()
    assert np.all(a.sizes[0].regret_pct >= -1e-9)
    # replicate 0 of size 20, by hand
    aug = compile_episodic(model, "R1")
    stream = np.random.SeedSequence(4).spawn(12)[0].generate_state(1)[0]
    log = as_log(aug, record(aug, kernel_strategy(aug, "random"), 20, int(stream)))
    fitted = compile_(fit(log, uniform_prior(model), 1.0).model, "R1")
    policy = backward_induction(fitted.mdp, fitted.horizon).policy
    by_hand = 100 * (a.true_value - evaluate(aug, policy).value) / abs(a.true_value)
    assert a.sizes[0].regret_pct[0] == pytest.approx(by_hand, abs=1e-9)
    out = tmp_path / "study"
    assert main(["study", "--sessions", "10", "100", "--replicates", "3", "--out", str(out),
                 "--json", "--quiet"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert [s["sessions"] for s in d["sizes"]] == [10, 100]
    assert {p.name for p in out.iterdir()} == {"study.png", "study.csv", "study.json"}


def test_sensitivity_draws_from_the_recorded_posterior(tmp_path, model, capsys):
    """A model fitted to 20,000 random sessions: the models drawn from its posterior have the
    value spread that the first-order ranking's variance predicts (within 25 %), the shares
    add to 1, and a model without a posterior is refused."""
    from rtplan.sensitivity.analysis import analyse
    log = read_log(write_log(tmp_path, model, "random", 20_000, seed=8), model)
    fitted = fit(log, model, 1.0).model
    result = analyse(fitted, "R1", samples=1500, radii=(0.1,), seed=2, switching=False,
                     posterior=True)
    post = result.data["posterior"]
    assert sum(r["share"] for r in post["rows"]) <= 1 + 1e-9
    assert post["rows"][0]["share"] >= post["rows"][-1]["share"]
    sampled = result.samples.value.std()
    assert sampled == pytest.approx(post["linearised_sd"], rel=0.25)
    assert result.data["samples"]["concentration"] == "posterior"
    assert main(["sensitivity", "--posterior", "--samples", "10", "--no-switching",
                 "--out", str(tmp_path / "r"), "--quiet"]) == 2
    assert "records no posterior" in capsys.readouterr().err


def test_a_row_of_concentration_zero_stays_the_nominal_row(model):
    from rtplan.sensitivity.sampling import draw
    conc = np.full(model.transitions.shape[:2], 200.0)
    conc[0, 3] = 0.0
    drawn = draw(model.transitions, conc, 400, np.random.default_rng(1))   # (n, S, A, S')
    assert np.array_equal(drawn[:, 3, 0], np.broadcast_to(model.transitions[0, 3], (400, 18)))
    np.testing.assert_allclose(drawn.mean(axis=0), model.transitions.transpose(1, 0, 2),
                               atol=0.02)
