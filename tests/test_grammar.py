"""One command-line grammar (rtplan/cli/common.py states it): every subcommand that
`rtplan --help` lists is held to its rules, and every `--json` answer carries the numbers of
the table the command prints without it."""

import json
import math
import re
from pathlib import Path

import pytest
from helpers import BUNDLED

from rtplan import load_model
from rtplan.cli.main import build_parser, main
from rtplan.model import to_explicit_toml


def _listed(capsys) -> list[str]:
    """The subcommands `rtplan --help` lists (and `rtplan model --help`'s), as argv heads."""
    def listed(*argv) -> list[str]:
        with pytest.raises(SystemExit):
            main([*argv, "--help"])
        text = capsys.readouterr().out
        names = re.findall(r"^    ([a-z][a-z-]*)(?:  |$)", text, re.M)
        assert names, text
        return names
    out = []
    for name in listed():
        out += [f"model {sub}" for sub in listed("model")] if name == "model" else [name]
    return out


def _parser(command: str):
    import argparse
    words = command.split()
    parser = build_parser(words)
    for word in words:
        sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
        parser = sub.choices[word]
    return parser


def _options(parser) -> dict[str, object]:
    return {s: a for a in parser._actions for s in a.option_strings}


def test_every_subcommand_follows_the_grammar(capsys):
    commands = _listed(capsys)
    assert {"solve", "check", "export", "simulate", "fit", "sweep", "model show",
            "model explicit"} <= set(commands)
    draws = {"compare-ql", "sensitivity", "simulate", "study", "pareto"}
    for command in commands:
        parser = _parser(command)
        options = _options(parser)
        assert parser.allow_abbrev is False, command
        # --json and --quiet everywhere
        assert {"--json", "--quiet"} <= set(options), command
        # a model wherever one is read (a study names its models in its file)
        if command != "sweep":
            assert options["--model"].metavar == "FILE|NAME", command
        # one file: -o/--output FILE; a set of files: --out DIR; a strategy beside: --policy-out
        for name in options:
            if "out" in name or name == "-o":
                assert name in ("-o", "--output", "--out", "--policy-out"), (command, name)
        if "-o" in options:
            assert options["-o"].option_strings == ["-o", "--output"]
            assert options["-o"].metavar == "FILE", command
        if "--out" in options:
            assert options["--out"].metavar == "DIR", command
        if "--policy-out" in options:
            assert options["--policy-out"].metavar == "FILE", command
        # the same values for a strategy everywhere
        if "--policy" in options:
            action = options["--policy"]
            assert action.metavar == "STRATEGY" and action.choices is None, command
            assert "optimal, random, clinician-rule, or a strategy file" in action.help
        if command in draws:
            assert options["--seed"].metavar == "S", command
        for name, metavar in (("--reward", "SET"), ("--precision", "EPS")):
            if name in options:
                assert options[name].metavar == metavar, (command, name)
        # one name for one thing
        assert not {"--tol", "--prior", "--output-dir"} & set(options), command


def test_a_mistyped_option_is_refused_with_the_subcommands_help(capsys):
    commands = _listed(capsys)
    for command in commands:
        words = command.split()
        code = _exit(words + ["--no-such-option"])
        err = capsys.readouterr().err
        assert code == 2 and err.count("\n") == 1, (command, err)
        assert err.endswith(f"(see rtplan {command} --help)\n"), err
    # a prefix is not an option: --out is not --output, --mod not --model
    for argv in (["export", "--out", "x.drn"], ["solve", "--mod", "yuan2021"],
                 ["check", "--prec", "1e-3", 'Pmax=? [F "stopped"]']):
        assert _exit(argv) == 2
        err = capsys.readouterr().err
        assert "unrecognized arguments" in err or "required" in err, err


def test_an_option_out_of_its_domain_points_to_the_subcommands_help(capsys):
    assert main(["compare-ql", "--epochs", "0"]) == 2
    assert capsys.readouterr().err == ("rtplan: error: --epochs: 0: must be at least 1 "
                                       "(see rtplan compare-ql --help)\n")
    assert main(["model", "show", "--model", "nosuch"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("rtplan: error: --model: nosuch: is neither a model file")
    assert err.endswith("(see rtplan model show --help)\n")


def test_the_library_names_what_it_was_given():
    from rtplan import ModelError
    from rtplan.ql.protocol import ProtocolSettings
    with pytest.raises(ModelError) as info:
        load_model("nosuch")
    assert str(info.value).startswith("nosuch: is neither a model file")
    with pytest.raises(ModelError) as info:
        ProtocolSettings(epochs=0).validate()
    assert str(info.value) == "epochs: 0: must be at least 1"


def _exit(argv) -> int:
    try:
        return main(argv)
    except SystemExit as exc:
        return int(exc.code)


# -- every --json answer against its table ------------------------------------------------------

_NUMBER = re.compile(r"(?<![\w.])[-+]?(?:\d+\.\d*|\.\d+|\d+)(?:e[-+]?\d+)?(?![\w.])")


def _numbers_in(value, out: list[float]) -> list[float]:
    """Every number in a JSON value: numbers, the lengths of lists, and numbers written in
    its strings and keys (a state's k, a file name, a description)."""
    if isinstance(value, bool) or value is None:
        return out
    if isinstance(value, int | float):
        out.append(float(value))
    elif isinstance(value, str):
        out += [float(m) for m in _NUMBER.findall(value)]
    elif isinstance(value, dict):
        for k, v in value.items():
            _numbers_in(k, out)
            _numbers_in(v, out)
    elif isinstance(value, list):            # and its length: a table may count it
        out.append(float(len(value)))
        for v in value:
            _numbers_in(v, out)
    return out


def _shown(token: str) -> tuple[float, float]:
    """A number as printed, and half a unit of its last digit (what rounding may hide)."""
    mantissa, _, exponent = token.lower().partition("e")
    decimals = len(mantissa.split(".")[1]) if "." in mantissa else 0
    scale = 10.0 ** (int(exponent) if exponent else 0)
    return float(token), 0.5 * 10.0 ** -decimals * scale


def assert_table_numbers_in_json(text: str, answer: dict) -> None:
    """Every number the table shows is one the JSON holds, to the digits shown (or a
    percentage of one)."""
    held = _numbers_in(answer, [])
    for token in _NUMBER.findall(text):
        value, half = _shown(token)
        if not any(abs(v - value) <= half * (1 + 1e-9) + 1e-300
                   or abs(100 * v - value) <= half * (1 + 1e-9) for v in held):
            raise AssertionError(f"{token} is in the table but not in the JSON")


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    """A small model, a log simulated from it and a study file."""
    folder = tmp_path_factory.mktemp("grammar")
    text = to_explicit_toml(load_model(BUNDLED))
    small = folder / "small.toml"
    small.write_text(text.replace("max_rounds = 50", "max_rounds = 6")
                     .replace("max_triggers = 15", "max_triggers = 2"))
    assert main(["simulate", "--model", str(small), "--sessions", "40", "--policy", "random",
                 "-o", str(folder / "log.csv")]) == 0
    study = folder / "study.toml"
    study.write_text(f'[study]\nname = "g"\nanalyses = ["solve", "check"]\n[grid]\n'
                     f'model = ["{small}"]\n"rewards.emotion.Pos" = [1.0, 3.0]\n'
                     "[check]\nproperties = ['Pmax=? [F \"stopped\"]']\n")
    return folder


def _commands(folder) -> dict[str, list[str]]:
    small, log, out = str(folder / "small.toml"), str(folder / "log.csv"), str(folder / "out")
    return {
        "solve": ["solve", "--model", small],
        "solve stationary lp": ["solve", "--model", small, "--form", "stationary", "--method",
                                "lp"],
        "solve constrained": ["solve", "--model", small, "--constraint",
                              'P<=0.5 [F "stopped"]'],
        "check": ["check", "--model", small, 'Pmax=? [F "stopped"]', 'R{"R1"}max=? [C<=6]',
                  'multi(R{"R1"}max=? [C<=6], Pmin=? [F "stopped"])'],
        "check stationary": ["check", "--model", small, "--form", "stationary",
                             'Pmin=? [F "stopped"]'],
        "model show": ["model", "show", "--model", small],
        "model explicit": ["model", "explicit", "--model", small, "-o", out + ".toml"],
        "export": ["export", "--model", small, "-o", out + ".drn"],
        "simulate": ["simulate", "--model", small, "--sessions", "3", "-o", out + ".csv"],
        "fit": ["fit", log, "--model", small, "--prior-strength", "1", "-o", out + "f.toml"],
        "pareto": ["pareto", "--model", small, "--out", out + "-pareto"],
        "explain": ["explain", "--model", small, "--max-depth", "1", "--all-depths",
                    "--out", out + "-explain"],
        "explain state": ["explain", "--model", small, "--state", "NR-Neg-Yes"],
        "compare-ql": ["compare-ql", "--model", small, "--epochs", "4", "--episodes", "3",
                       "--variant", "revised"],
        "sensitivity": ["sensitivity", "--model", small, "--samples", "4", "--no-switching",
                        "--out", out + "-sens"],
        "study": ["study", "--model", small, "--sessions", "10", "20", "--replicates", "3"],
        "sweep": ["sweep", str(folder / "study.toml"), "--out", out + "-sweep", "--workers",
                  "1"],
    }


@pytest.mark.parametrize("name", list(_commands(Path())))
def test_every_json_answer_carries_the_numbers_of_its_table(capsys, files, name):
    argv = _commands(files)[name] + ["--quiet"]
    assert main(argv) == 0
    text = capsys.readouterr().out
    if name == "sweep":
        # the same work again (not a resumed run), and its time is no number to compare
        argv[argv.index("--out") + 1] += "-json"
        text = "\n".join(line for line in text.splitlines() if "seconds" not in line)
    assert main(argv + ["--json"]) == 0
    answer = json.loads(capsys.readouterr().out,
                        parse_constant=lambda c: math.nan if c == "NaN" else math.inf)
    assert_table_numbers_in_json(text, answer)
    # the files read and written, by the paths given
    assert answer["read"] and all(isinstance(p, str) for p in answer["read"])
    for path in answer["wrote"]:
        shown = path.replace("-sweep-json", "-sweep") if name == "sweep" else path
        assert f"wrote {shown}" in text
    if name in ("solve", "fit", "model show", "export"):
        assert str(files / "small.toml") in text      # the file read, not the model's name


def test_the_table_check_can_fail():
    """The comparison is not vacuous: a number the JSON lacks, or holds only to fewer
    digits, is caught."""
    assert_table_numbers_in_json("value 0.25 and 12", {"a": 0.2501, "b": 12})
    for text in ("value 0.2502", "value 13"):
        with pytest.raises(AssertionError):
            assert_table_numbers_in_json(text, {"a": 0.2501, "b": 12})
