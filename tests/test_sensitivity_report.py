"""`rtplan sensitivity`: the report's files and fields, and the HTML in a real browser."""

import base64
import json
import re
import shutil
import subprocess
import tempfile
from pathlib import Path

import numpy as np
import pytest

from rtplan import compile_model, load_model
from rtplan.cli.main import main
from rtplan.mdp import backward_induction
from rtplan.sensitivity.gradient import gradients


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    out = tmp_path_factory.mktemp("sens") / "report"
    import contextlib
    import io
    buffer = io.StringIO()
    with contextlib.redirect_stdout(buffer):
        assert main(["sensitivity", "--samples", "300", "--concentration", "40", "--radius",
                     "0", "0.1", "--no-switching", "--out", str(out), "--json",
                     "--quiet"]) == 0
    return json.loads(buffer.getvalue()), out


def test_files_and_json(report):
    data, out = report
    names = {p.name for p in out.iterdir()}
    assert {"report.md", "report.html", "report.json", "tornado.png", "samples.png"} <= names
    # the answer --json prints is report.json, and what the command read and wrote
    assert json.loads((out / "report.json").read_text()) == {
        k: v for k, v in data.items() if k not in ("read", "wrote")}
    assert data["wrote"] and all(out.samefile(Path(p).parent) for p in data["wrote"])
    model = load_model("yuan2021")
    for key in ("value", "p_stop"):
        assert set(data["gradient"][key]) == set(model.actions)
        assert np.array(data["gradient"][key]["easy"]).shape == (18, 18)
    aug = compile_model(model, "R1")
    g = gradients(aug, backward_induction(aug.mdp, aug.horizon))
    np.testing.assert_allclose(data["gradient"]["value"]["comfort"],
                               g.value[model.actions.index("comfort")])
    assert set(data["margins"]) == set(model.state_names)
    s = data["samples"]
    assert s["n"] == 300 and s["concentration"] == 40
    assert set(s["stability"]) == set(model.state_names)
    assert all(0 <= v <= 1 for v in s["stability"].values())
    assert s["value"] == sorted(s["value"])
    robust = {r["radius"]: r for r in data["robust"]}
    assert robust[0.0]["robust_optimum"] == pytest.approx(data["nominal"]["value"], abs=1e-9)
    assert robust[0.1]["nominal_worst_case"] <= robust[0.1]["robust_optimum"] + 1e-9
    assert robust[0.1]["robust_optimum"] < data["nominal"]["value"]
    assert robust[0.0]["robust_strategy"] == data["nominal"]["strategy"]
    assert set(robust[0.1]["robust_strategy"]) == set(model.state_names)
    assert data["summary"] and "first to estimate" in data["summary"]


def test_markdown_links_every_figure(report):
    _, out = report
    md = (out / "report.md").read_text()
    for png in re.findall(r"\]\(([^)]+\.png)\)", md):
        assert (out / png).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "## Decision margins" in md and "## Robustness" in md


def test_html_is_self_contained(report):
    _, out = report
    page = (out / "report.html").read_text()
    images = re.findall(r'src="data:image/png;base64,([^"]+)"', page)
    assert len(images) >= 2
    for encoded in images:
        assert base64.b64decode(encoded)[:8] == b"\x89PNG\r\n\x1a\n"
    assert "src=\"http" not in page and "}}" not in page


def chromium():
    for name in ("chromium", "chromium-browser", "google-chrome"):
        if shutil.which(name):
            return shutil.which(name)
    return None


@pytest.mark.skipif(chromium() is None, reason="needs Chromium (CI installs it)")
def test_html_loads_in_headless_chromium(report):
    _, out = report
    profile = tempfile.mkdtemp()
    proc = subprocess.run(
        [chromium(), "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic",
         "--no-first-run", "--disable-background-networking", "--disable-component-update",
         "--disable-sync", f"--user-data-dir={profile}", "--enable-logging=stderr", "--v=0",
         "--dump-dom", (out / "report.html").as_uri()],
        capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr[-2000:]
    dom = proc.stdout
    assert "<h1>Sensitivity of model yuan2021" in dom
    assert dom.count("<table>") >= 5 and dom.count("<img") >= 2
    page_errors = [line for line in proc.stderr.splitlines()
                   if "CONSOLE" in line or "Failed to load resource" in line
                   or "Uncaught" in line]
    assert page_errors == []


@pytest.mark.parametrize("argv, needle", [(["--samples", "-1"], "--samples"),
                                          (["--concentration", "0"], "--concentration"),
                                          (["--radius", "-0.1"], "--radius")])
def test_bad_options(capsys, argv, needle, tmp_path):
    assert main(["sensitivity", "--quiet", "--out", str(tmp_path / "r"), *argv]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and needle in err
