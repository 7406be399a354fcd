"""The README's command block runs as pasted: every `rtplan` line in its `sh` blocks parses
as the command line it shows, and the quick ones of the Commands block run, in order, in an
empty folder (the rest take tens of seconds each and are run by their own tests)."""

import os
import re
import shlex

import pytest
from helpers import ROOT

from rtplan.cli.main import build_parser, main

README = (ROOT / "README.md").read_text()
SLOW = ("compare-ql", "sensitivity", "study", "sweep", "explain", "explore", "perception")


def _commands(block: str) -> list[list[str]]:
    out = []
    for line in block.splitlines():
        for part in line.split(";"):
            words = shlex.split(part, comments=True)
            if words and words[0] == "rtplan":
                out.append(words[1:])
    return out


def _blocks() -> list[str]:
    return re.findall(r"```sh\n(.*?)```", README, re.S)


def test_every_rtplan_line_of_every_sh_block_parses():
    found = [argv for block in _blocks() for argv in _commands(block)]
    assert len(found) > 15
    for argv in found:
        if argv in (["--help"], ["--version"]) or "--help" in argv:
            continue
        build_parser(argv).parse_args(argv)           # a synopsis bracket would exit 2


def test_the_quick_commands_run_as_pasted(tmp_path, monkeypatch, capsys):
    commands = _commands(README.split("## Commands\n", 1)[1].split("```sh\n", 1)[1]
                         .split("```", 1)[0])
    monkeypatch.chdir(tmp_path)
    ran = 0
    for argv in commands:
        if argv[0] in SLOW or argv[0].startswith("-") or "--help" in argv:
            continue
        if "chain.svg" in argv and not os.path.exists("/usr/bin/dot"):
            pytest.fail("Graphviz's dot is needed (CI installs it)")
        assert main(argv + ["--quiet"]) == 0, argv
        ran += 1
    capsys.readouterr()
    assert ran >= 12
