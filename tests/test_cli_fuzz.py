"""Every subcommand driven with random option values and randomly damaged small models: the
answer is exit 0 or exit 2, never a traceback, and exit 2 says one line on stderr."""

import functools
import os
import random
import re

from helpers import random_pwd_model
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from rtplan.cli.main import main
from rtplan.model import to_explicit_toml

# values a user might type, good and bad
INTS = ["0", "1", "2", "-1", "3", "1e9", "x", "", "999999999999", "2.5"]
FLOATS = ["0", "1e-10", "0.5", "-1", "inf", "nan", "1e-300", "1e300", "abc", "2.5", "1"]
NUMBERS = ["0", "-3", "1e308", "nan", "inf", '"x"', "true", "[1]", "0.5", "-0.0", "1e-320"]


@functools.cache
def model_text() -> str:
    return to_explicit_toml(random_pwd_model(3, max_rounds=4, max_triggers=2))


def damaged(text: str, seed: int) -> str:
    """The model text with one random fault: a number replaced, a line dropped or doubled,
    a key renamed, a section cut."""
    rng = random.Random(seed)
    lines = text.splitlines()
    kind = rng.randrange(5)
    i = rng.randrange(len(lines))
    if kind == 0:
        numbers = [m for m in re.finditer(r"-?\d+\.?\d*(e-?\d+)?", text)]
        m = rng.choice(numbers)
        return text[:m.start()] + rng.choice(NUMBERS) + text[m.end():]
    if kind == 1:
        del lines[i]
    elif kind == 2:
        lines.insert(i, lines[i])
    elif kind == 3:
        lines[i] = lines[i].replace("=", "_x =", 1)
    else:
        lines = lines[:i]
    return "\n".join(lines) + "\n"


def check(capsys, argv):
    try:
        code = main(argv)
    except SystemExit as exc:          # argparse's own usage errors
        code = exc.code
    out, err = capsys.readouterr()
    assert code in (0, 2), (argv, err)
    assert "Traceback" not in err
    if code == 2:
        assert err.count("\n") == 1 and err.startswith("rtplan"), (argv, err)


def options(pairs):
    """A strategy of argument lists: each option present or not, with a random value."""
    return st.lists(st.sampled_from(pairs), max_size=4, unique_by=lambda p: p[0]).flatmap(
        lambda chosen: st.tuples(*[st.sampled_from(values) for _, values in chosen]).map(
            lambda vals, chosen=chosen: [x for (flag, _), v in zip(chosen, vals, strict=True)
                                         for x in ((flag, v) if v is not None else (flag,))]))


# FUZZ_EXAMPLES=300 for a longer search by hand
FUZZ = settings(max_examples=int(os.environ.get("FUZZ_EXAMPLES", "30")), deadline=None,
                suppress_health_check=list(HealthCheck))


@FUZZ
@given(st.integers(0, 10**6), options([("--reward", ["R1", "R2", "R9", ""]),
                                      ("--form", ["episodic", "stationary", "weekly"]),
                                      ("--method", ["lp", "value-iteration", "policy-iteration",
                                                    "backward-induction", "magic"]),
                                      ("--precision", FLOATS), ("--json", [None])]),
       st.booleans())
def test_solve(capsys, tmp_path_factory, seed, argv, damage):
    path = tmp_path_factory.mktemp("m") / "m.toml"
    path.write_text(damaged(model_text(), seed) if damage else model_text())
    check(capsys, ["solve", "--exact", "--model", str(path), "--quiet", *argv])


@FUZZ
@given(st.integers(0, 10**6), options([("--seed", INTS), ("--seeds", ["1", "2", "0", "-2"]),
                                      ("--epochs", ["1", "3", "0", "-5", "1e9", "99999999"]),
                                      ("--episodes", ["1", "2", "0", "10000000000"]),
                                      ("--threads", ["1", "2", "0"]),
                                      ("--variant", ["revised", "all", "sarsa"]),
                                      ("--reward", ["R2", "R9"])]),
       st.booleans())
def test_compare_ql(capsys, tmp_path_factory, seed, argv, damage):
    path = tmp_path_factory.mktemp("m") / "m.toml"
    path.write_text(damaged(model_text(), seed) if damage else model_text())
    # a short protocol unless the options say otherwise
    base = ["compare-ql", "--model", str(path), "--quiet", "--epochs", "3", "--episodes", "2"]
    check(capsys, base + argv)


@FUZZ
@given(st.integers(0, 10**6), options([("--samples", ["0", "3", "-1", "1e12", "10"]),
                                      ("--concentration", FLOATS),
                                      ("--radius", FLOATS), ("--seed", INTS),
                                      ("--reward", ["R1", "R9"])]),
       st.booleans())
def test_sensitivity(capsys, tmp_path_factory, seed, argv, damage):
    folder = tmp_path_factory.mktemp("s")
    path = folder / "m.toml"
    path.write_text(damaged(model_text(), seed) if damage else model_text())
    check(capsys, ["sensitivity", "--model", str(path), "--quiet", "--samples", "5",
                   "--no-switching", "--out", str(folder / "out"), *argv])


@FUZZ
@given(st.integers(0, 10**6), st.sampled_from(["show", "explicit"]), st.booleans())
def test_model(capsys, tmp_path_factory, seed, which, damage):
    folder = tmp_path_factory.mktemp("e")
    path = folder / "m.toml"
    path.write_text(damaged(model_text(), seed) if damage else model_text())
    extra = ["-o", str(folder / "x.toml")] if which == "explicit" else []
    check(capsys, ["model", which, "--model", str(path), *extra])


PIECES = ['P', 'Pmax', 'Pmin', 'R', 'R{"R1"}', 'Rmax', 'R{"rounds"}min', '=?', '<=0.3', '>2',
          '[', ']', 'F', 'G', 'X', 'U', '<=3', '<', '"stopped"', '"bad"', '"nope"', '!', '&',
          '|', '(', ')', 'true', 'C<=4', 'Cdiscount=0.9', 'Cdiscount=2', ';', '"']


@FUZZ
@given(st.integers(0, 10**6), st.lists(st.sampled_from(PIECES), min_size=1, max_size=9),
       st.sampled_from([[], ["--policy", "random"], ["--policy", "x"], ["--form", "stationary"],
                        ["--reward", "R2"]]), st.booleans())
def test_check(capsys, tmp_path_factory, seed, pieces, extra, damage):
    path = tmp_path_factory.mktemp("m") / "m.toml"
    path.write_text(damaged(model_text(), seed) if damage else model_text())
    check(capsys, ["check", "--model", str(path), *extra, " ".join(pieces)])


@FUZZ
@given(st.integers(0, 10**6), st.sampled_from(["drn", "json"]),
       st.sampled_from(["episodic", "stationary"]), st.booleans(), st.booleans())
def test_export(capsys, tmp_path_factory, seed, fmt, form, damage, round_trip):
    folder = tmp_path_factory.mktemp("x")
    path = folder / "m.toml"
    path.write_text(damaged(model_text(), seed) if damage else model_text())
    check(capsys, ["export", "--model", str(path), "--format", fmt, "--form", form,
                   "-o", str(folder / "out")])
    if round_trip and (folder / "out").exists() and fmt == "drn":
        text = (folder / "out").read_text()
        (folder / "back.drn").write_text(damaged(text, seed) if damage else text)
        check(capsys, ["export", "--from-drn", str(folder / "back.drn"), "-o",
                       str(folder / "again")])


@functools.cache
def factor_model_text(seed: int) -> str:
    """A random shape; every third one with trigger kinds (in turn, drawn or robot-chosen)."""
    from helpers import random_factor_model_text, random_kinds_model_text
    if seed % 3:
        return random_factor_model_text(seed, max_rounds=4)
    return random_kinds_model_text(seed, 1 + seed % 3 + seed % 2,
                                   ("cycle", "drawn", "robot")[seed % 9 // 3], max_rounds=4)


RULE_DAMAGE = ["f0 = ", "f0 in {", "f0 in {L0, L9}", "f9 = L0", "not", "(f0 = L0", "bad and",
               "f0 = L0 or", "{L0-L0}", "f0 != L0 and f1 = L1", "true", "listed or bad", "a0",
               "in", "L0", "f0 = L0)", "f0 == L0", "f0 = L0 & f1 = L0"]


@FUZZ
@given(st.integers(0, 10**6), st.integers(0, 40), st.booleans(), st.sampled_from(RULE_DAMAGE),
       st.sampled_from(["show", "solve", "check", "explicit"]))
def test_models_of_any_shape_damaged(capsys, tmp_path_factory, seed, shape, damage_rule, rule,
                                     command):
    """A random-shape model with one fault in it, or a damaged rule: exit 0 or one line."""
    folder = tmp_path_factory.mktemp("f")
    text = factor_model_text(shape)
    if damage_rule:
        text = re.sub(r'^(bad|good) = ".*"$', lambda m: f'{m[1]} = "{rule}"', text, count=1,
                      flags=re.M)
    else:
        text = damaged(text, seed)
    path = folder / "m.toml"
    path.write_text(text)
    argv = {"show": ["model", "show"], "solve": ["solve", "--quiet"],
            "check": ["check", 'Pmax=? [F "bad"]', 'R{"A"}max=? [C<=3]', "--quiet"],
            "explicit": ["model", "explicit", "-o", str(folder / "x.toml")]}[command]
    check(capsys, [*argv, "--model", str(path)])
