"""Models unlike the bundled one: other counters, other actions. Every command must work."""

import dataclasses
import json
from types import MappingProxyType

import numpy as np
import pytest
from helpers import BUNDLED, paper_rewards, random_pwd_model

from rtplan import load_model
from rtplan.cli.main import main
from rtplan.model import EpisodeSettings, to_explicit_toml


def write_model(tmp_path, model, name="m.toml"):
    path = tmp_path / name
    path.write_text(to_explicit_toml(model))
    return path


def two_action_model():
    """Actions 'ask' and 'wait' only: nothing of the paper's six."""
    base = load_model(BUNDLED)
    rng = np.random.default_rng(3)
    P = rng.dirichlet(np.ones(18), size=(2, 18))
    relevance = {"R1": np.array([[-2.0, 0.5, 1.5], [-1.0, 0.2, 0.4], [-2.0, 0.3, 0.75]])}
    return dataclasses.replace(base, name="two-actions", actions=("ask", "wait"),
                               transitions=P,
                               reward_terms=paper_rewards(
                                   base.reward_terms.per_level["emotion"],
                                   base.reward_terms.per_level["confusion"], relevance),
                               default_reward="R1", family=None, knobs=MappingProxyType({}),
                               episode=EpisodeSettings(12, 3, 2, 0.9))


def json_of(capsys, argv):
    code = main(argv)
    out, err = capsys.readouterr()
    assert code == 0, err
    return json.loads(out)


@pytest.mark.parametrize("choice_after", [1, 3])
def test_other_counters(tmp_path, capsys, choice_after):
    model = random_pwd_model(5, 10, 3, choice_after)
    path = write_model(tmp_path, model)
    solved = json_of(capsys, ["solve", "--exact", "--model", str(path), "--json"])
    assert all(set(by_k) == {str(k) for k in range(choice_after)}
               for by_k in solved["policy"].values())
    compared = json_of(capsys, ["compare-ql", "--model", str(path), "--epochs", "20",
                                "--quiet", "--json", "--out", str(tmp_path / "out")])
    assert compared["rows"][0]["name"] == "optimum"
    for row in compared["rows"]:
        assert row["value"] <= solved["value"] + 1e-9
    stationary = json_of(capsys, ["solve", "--exact", "--model", str(path), "--form",
                                  "stationary", "--json"])
    assert stationary["converged"]


def test_a_model_with_other_actions(tmp_path, capsys):
    path = write_model(tmp_path, two_action_model())
    solved = json_of(capsys, ["solve", "--exact", "--model", str(path), "--json"])
    assert {a for by_k in solved["policy"].values() for a in by_k.values()} <= {"ask", "wait"}
    compared = json_of(capsys, ["compare-ql", "--model", str(path), "--epochs", "20",
                                "--quiet", "--json"])
    names = [r["name"] for r in compared["rows"]]
    assert "always-ask" in names and "clinician-rule" not in names
    assert main(["model", "show", "--model", str(path)]) == 0
    out = capsys.readouterr().out
    assert "Section-2" not in out and "ask, wait" in out


def test_an_undiscounted_model(tmp_path, capsys):
    base = load_model(BUNDLED)
    model = dataclasses.replace(base, episode=dataclasses.replace(base.episode, gamma=1.0,
                                                                  max_rounds=15))
    path = write_model(tmp_path, model)
    solved = json_of(capsys, ["solve", "--exact", "--model", str(path), "--json"])
    assert solved["value"] == pytest.approx(solved["value_undiscounted"])
    compared = json_of(capsys, ["compare-ql", "--model", str(path), "--epochs", "10",
                                "--quiet", "--json"])
    assert "stationary-optimum" not in [r["name"] for r in compared["rows"]]
    report = json_of(capsys, ["sensitivity", "--model", str(path), "--samples", "20",
                              "--no-switching", "--quiet", "--json", "--out",
                              str(tmp_path / "s")])
    assert report["nominal"]["value"] == pytest.approx(solved["value"])
    assert main(["solve", "--exact", "--model", str(path), "--form", "stationary"]) == 2
    assert "gamma < 1" in capsys.readouterr().err
