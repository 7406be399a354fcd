"""Every example on every documentation page runs, and prints what the page shows
(tests/docpages.py says how a page is run); the own-model tutorial runs in an empty folder
against the installed rtplan, as a reader runs it."""

import os
import subprocess
import sys
from pathlib import Path

import pytest
from docpages import DOCS, blocks, pages, run_page
from helpers import ROOT

PAGES = pages()


def test_there_are_pages_and_every_block_is_run_or_marked():
    assert len(PAGES) >= 10
    for page in PAGES:
        blocks(page.read_text(), str(page))          # raises on a block neither run nor marked


@pytest.mark.parametrize("page", PAGES, ids=[str(p.relative_to(DOCS)) for p in PAGES])
def test_the_page_prints_what_it_shows(page, tmp_path):
    faults = [f for outcome in run_page(page, tmp_path) for f in outcome.faults]
    assert not faults, "\n\n".join(faults)


def test_the_own_model_tutorial_runs_against_the_installed_rtplan(tmp_path):
    """Its files and commands, from the page alone, by the installed ``rtplan`` command in a
    folder holding nothing else; in CI the package imported there is the installed wheel's,
    not this source tree."""
    page = DOCS / "tutorials" / "own-model.md"
    from docpages import _commands, _matches
    found = blocks(page.read_text(), str(page))
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    where = subprocess.run([sys.executable, "-c", "import rtplan; print(rtplan.__file__)"],
                           cwd=tmp_path, env=env, capture_output=True, text=True, check=True)
    if os.environ.get("CI"):
        assert not Path(where.stdout.strip()).is_relative_to(ROOT / "rtplan"), where.stdout
    rtplan = Path(sys.executable).parent / "rtplan"
    ran = 0
    for b in found:
        if b.kind == "file":
            (tmp_path / b.path).write_text(b.body)
        elif b.kind == "console":
            for cmd, want in _commands(b.body):
                assert cmd.startswith("rtplan ")
                done = subprocess.run(f"{rtplan} {cmd[len('rtplan '):]}", shell=True,
                                      cwd=tmp_path, env=env, capture_output=True, text=True)
                assert done.returncode == 0, done.stderr
                assert _matches(want, (done.stdout + done.stderr).rstrip("\n")), cmd
                ran += 1
    assert ran >= 6
