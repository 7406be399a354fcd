"""The README holds what a newcomer needs in at most 200 lines, and its tour of ten commands
runs as pasted, in order, in an empty folder, writing what the comments say."""

import re
import shlex
from pathlib import Path

from helpers import ROOT

from rtplan.cli.main import COMMANDS, build_parser, main

README = (ROOT / "README.md").read_text()


def _tour() -> list[list[str]]:
    block = README.split("## A tour in ten commands\n", 1)[1].split("```sh\n", 1)[1]
    lines = block.split("```", 1)[0].splitlines()
    return [shlex.split(line, comments=True)[1:] for line in lines if line.strip()]


def test_the_readme_is_short_and_starts_with_the_two_commands():
    lines = README.splitlines()
    assert len(lines) <= 200
    first = README.split("```sh\n", 1)[1].split("```", 1)[0].splitlines()
    assert first[0].startswith("pip install . && rtplan solve --exact")
    assert first[1].startswith('pip install ".[test]" && pytest')


def test_every_command_the_readme_names_is_one():
    named = set(re.findall(r"`rtplan ([a-z][a-z-]*)", README))
    assert named and named <= set(COMMANDS)
    for argv in _tour():
        build_parser(argv).parse_args(argv)


def test_the_ten_commands_run_as_pasted(tmp_path, monkeypatch, capsys):
    tour = _tour()
    assert len(tour) == 10 and len({argv[0] for argv in tour}) >= 8
    monkeypatch.chdir(tmp_path)
    for argv in tour:
        assert main(argv + ["--quiet"]) == 0, argv
    out = capsys.readouterr().out
    for written in ("front", "rule/rule.toml", "ql", "report/report.md", "logs.csv",
                    "fitted.toml", "model.drn"):
        assert Path(written).exists(), written
    assert "P(stop), optimal strategy" in out and 'Pmax=? [F "stopped"]' in out
