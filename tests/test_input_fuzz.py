"""Every kind of input file a user hands rtplan, damaged at random and driven through the
command line: session logs (`fit`), DRN files (`check --drn`, `export --from-drn`), strategy
files (`check --policy`, `simulate --policy`), study files (`sweep`) and property files
(`check --file`). The answer is exit 0 or exit 2; exit 2 is one line that names the file, the
line or entry, and the fault; nothing is written. Harmless variations of a file (CRLF line
ends, a byte-order mark, quoted fields) give exactly what the clean file gives. (Model files
and options: tests/test_cli_fuzz.py.)"""

import functools
import json
import os
import random
import re
from pathlib import Path

import pytest
from helpers import random_pwd_model
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from rtplan.cli.main import main
from rtplan.mdp.props.parse import split_properties
from rtplan.model import to_explicit_toml

# FUZZ_EXAMPLES=300 for a longer search by hand
FUZZ = settings(max_examples=int(os.environ.get("FUZZ_EXAMPLES", "40")), deadline=None,
                suppress_health_check=list(HealthCheck))
BAD_NUMBERS = ["nan", "inf", "-inf", "1e999", "-1", "1e300", "", "x", "0x10", "1/0", "2.5",
               "99999999999999999999"]


@pytest.fixture(scope="module")
def inputs(tmp_path_factory):
    """A small model and one clean file of every kind, written by rtplan itself."""
    folder = tmp_path_factory.mktemp("inputs")
    model = folder / "m.toml"
    model.write_text(to_explicit_toml(random_pwd_model(5, max_rounds=5, max_triggers=2)))
    m = str(model)
    for argv in (["simulate", "--model", m, "--sessions", "30", "--policy", "random", "-o",
                  str(folder / "log.csv")],
                 ["export", "--model", m, "-o", str(folder / "m.drn")],
                 ["solve", "--model", m, "--policy-out", str(folder / "time.json")],
                 ["solve", "--model", m, "--form", "stationary", "--policy-out",
                  str(folder / "stationary.json")]):
        assert main(argv + ["--quiet"]) == 0
    (folder / "study.toml").write_text(
        f'[study]\nname = "fuzz"\nseeds = 2\nanalyses = ["solve", "check"]\n'
        f'design = "grid"\n[grid]\nmodel = ["{model.name}"]\n'
        '"rewards.emotion.Pos" = [1.0, 2.5]\n"episode.gamma" = [0.9, 0.95]\n'
        "[check]\nproperties = ['Pmax=? [F \"stopped\"]']\n")
    (folder / "props.txt").write_text('// the stop\nPmax=? [F "stopped"]; Pmin=? [F "stopped"]\n'
                                      'R{"R1"}max=? [C<=5]\n  Pmax=? [F<=3 "bad"]  // bounded\n')
    return folder


@functools.cache
def _text(path) -> str:
    with open(path, newline="") as f:
        return f.read()


def damaged(text: str, rng: random.Random) -> str:
    """The text with one fault of a kind a file meets: cut short, a line lost, doubled,
    swapped or garbled, a number or a word replaced, a character lost, or nothing left."""
    lines = text.splitlines(keepends=True)
    i = rng.randrange(len(lines))
    kind = rng.randrange(9)
    if kind == 0:
        return text[:rng.randrange(len(text))]
    if kind == 1:
        del lines[i]
    elif kind == 2:
        lines.insert(i, lines[i])
    elif kind == 3:
        j = rng.randrange(len(lines))
        lines[i], lines[j] = lines[j], lines[i]
    elif kind == 4:
        lines.insert(i, rng.choice(["garbage\n", ",,,\n", "[x]\n", "state\n", "{\n", "\t\t3\n"]))
    elif kind in (5, 6):
        pattern = r"-?\d+\.?\d*(?:e-?\d+)?" if kind == 5 else r"[A-Za-z_][\w-]*"
        found = list(re.finditer(pattern, text))
        if found:
            m = rng.choice(found)
            return text[:m.start()] + rng.choice(BAD_NUMBERS if kind == 5
                                                 else ["zzz", "", "NR-Neu", "0"]) \
                + text[m.end():]
    elif kind == 7:
        at = rng.randrange(len(text))
        return text[:at] + text[at + 1:]
    else:
        return ""
    return "".join(lines)


def refused_or_answered(capsys, argv, source, outputs=()) -> int:
    """Run; exit 0, or exit 2 with one line naming ``source``, an entry and the fault, and
    none of ``outputs`` written."""
    try:
        code = main(argv)
    except SystemExit as exc:
        code = exc.code
    _, err = capsys.readouterr()
    assert code in (0, 2), (argv, err)
    assert "Traceback" not in err
    if code == 2:
        assert err.count("\n") == 1, err
        assert re.match(rf"rtplan: error: {re.escape(str(source))}: \S[^:]*: \S", err), err
        for path in outputs:
            assert not os.path.exists(path), (path, err)
    return code


# -- session logs ------------------------------------------------------------------------------

LOG_FAULTS = {
    "header only": lambda t: t.splitlines(keepends=True)[0],
    "empty": lambda t: "",
    "a NaN reward": lambda t: _cell(t, 2, 7, "nan"),
    "an infinite reward": lambda t: _cell(t, 2, 7, "inf"),
    "a reward beyond any float": lambda t: _cell(t, 2, 7, "1e999"),
    "a negative step": lambda t: _cell(t, 3, 1, "-1"),
    "a repeated step": lambda t: _line(t, 3) + t,
    "an unknown state": lambda t: _cell(t, 2, 3, "XX-Neu-No"),
    "an unknown action": lambda t: _cell(t, 2, 4, "sing"),
    "a session that comes back": lambda t: t + "".join(_rows_of(t, "0")),
    "a session that goes on after it stopped": lambda t: _after_stop(t),
}


def _line(text: str, i: int) -> str:
    lines = text.splitlines(keepends=True)
    return lines[i] if i < len(lines) else ""


def _cell(text: str, i: int, column: int, value: str) -> str:
    lines = text.splitlines(keepends=True)
    cells = lines[i].rstrip("\r\n").split(",")
    cells[column] = value
    lines[i] = ",".join(cells) + "\n"
    return "".join(lines)


def _rows_of(text: str, session: str) -> list[str]:
    return [line for line in text.splitlines(keepends=True)[1:] if line.startswith(session + ",")]


def _after_stop(text: str) -> str:
    lines = text.splitlines(keepends=True)
    for i, line in enumerate(lines):
        if ",choice,stop," in line:
            cells = line.rstrip("\n").split(",")
            step = int(cells[1]) + 1
            more = f"{cells[0]},{step},{cells[2]},{cells[3]},easy,,,\n"
            return "".join(lines[:i + 1] + [more] + lines[i + 1:])
    raise AssertionError("the log has no stop")


@pytest.mark.parametrize("fault", list(LOG_FAULTS))
def test_each_named_log_fault_is_refused(capsys, inputs, tmp_path, fault):
    path = tmp_path / "log.csv"
    path.write_text(LOG_FAULTS[fault](_text(inputs / "log.csv")))
    out = tmp_path / "fitted.toml"
    assert refused_or_answered(capsys, ["fit", str(path), "--model", str(inputs / "m.toml"),
                                        "-o", str(out)], path, [out]) == 2


def test_a_huge_finite_reward_is_a_reward(capsys, inputs, tmp_path):
    path = tmp_path / "log.csv"
    path.write_text(_cell(_text(inputs / "log.csv"), 2, 7, "1e300"))
    assert main(["fit", str(path), "--model", str(inputs / "m.toml"), "-o",
                 str(tmp_path / "f.toml"), "--quiet"]) == 0


@FUZZ
@given(st.integers(0, 10**9))
def test_damaged_logs(capsys, inputs, tmp_path_factory, seed):
    folder = tmp_path_factory.mktemp("log")
    path = folder / "log.csv"
    path.write_text(damaged(_text(inputs / "log.csv"), random.Random(seed)))
    out = folder / "fitted.toml"
    refused_or_answered(capsys, ["fit", str(path), "--model", str(inputs / "m.toml"), "-o",
                                 str(out), "--quiet"], path, [out])


def _quoted(text: str) -> str:
    return "".join(",".join(f'"{c}"' for c in line.rstrip("\n").split(",")) + "\n"
                   for line in text.splitlines(keepends=True))


HARMLESS = {
    "CRLF line ends": lambda t: t.replace("\n", "\r\n"),
    "a byte-order mark": lambda t: "\ufeff" + t,
    "old Mac line ends": lambda t: t.replace("\n", "\r"),
}


def same_answer(capsys, folder, name: str, clean: str, varied: str, answer) -> None:
    """``answer(path)`` (what a command made of the file at ``path``) is the same for the
    clean text and the varied one."""
    got = []
    for which, content in (("clean", clean), ("varied", varied)):
        path = folder / f"{which}-{name}"
        path.write_text(content, newline="")
        try:
            got.append(answer(path))
        finally:
            capsys.readouterr()
            path.unlink()
    assert got[0] == got[1]


def _ran(argv) -> None:
    assert main([*argv, "--quiet"]) == 0, argv


@pytest.mark.parametrize("variation", [*HARMLESS, "quoted fields", "comments and blank lines"])
def test_harmless_log_variations_fit_the_same_model(capsys, inputs, tmp_path, variation):
    clean = _text(inputs / "log.csv")
    text = (_quoted(clean) if variation == "quoted fields"
            else "# a comment\n\n" + clean.replace("\n", "\n\n", 3)
            if variation == "comments and blank lines" else HARMLESS[variation](clean))

    def fitted(path):
        _ran(["fit", str(path), "--model", str(inputs / "m.toml"), "-o", f"{path}.toml"])
        # less the header's comment lines, which name the log read
        lines = Path(f"{path}.toml").read_bytes().splitlines(keepends=True)
        return b"".join(line for line in lines if not line.startswith(b"#"))
    same_answer(capsys, tmp_path, "log.csv", clean, text, fitted)


# -- DRN files ----------------------------------------------------------------------------------

DRN_FAULTS = {
    "cut short": lambda t: t[:len(t) // 2],
    "one state more declared": lambda t: re.sub(r"@nr_states\n(\d+)",
                                                lambda m: f"@nr_states\n{int(m[1]) + 1}", t),
    "one choice fewer declared": lambda t: re.sub(r"@nr_choices\n(\d+)",
                                                  lambda m: f"@nr_choices\n{int(m[1]) - 1}", t),
    "a row that does not sum to 1": lambda t: re.sub(r"(\t\t\d+ : )([0-9.e-]+)",
                                                     r"\g<1>0.0001", t, count=1),
    "a size far beyond memory": lambda t: re.sub(r"@nr_states\n(\d+)",
                                                 "@nr_states\n1000000000000", t),
    "a negative probability": lambda t: re.sub(r"(\t\t\d+ : )([0-9.e-]+)", r"\g<1>-0.5", t,
                                               count=1),
    "a target beyond the states": lambda t: re.sub(r"\t\t\d+ : ", "\t\t99999999 : ", t,
                                                   count=1),
}


@pytest.mark.parametrize("fault", list(DRN_FAULTS))
def test_each_named_drn_fault_is_refused(capsys, inputs, tmp_path, fault):
    path = tmp_path / "m.drn"
    text = DRN_FAULTS[fault](_text(inputs / "m.drn"))
    assert text != _text(inputs / "m.drn")
    path.write_text(text)
    out = tmp_path / "again.drn"
    assert refused_or_answered(capsys, ["export", "--from-drn", str(path), "-o", str(out)],
                               path, [out]) == 2


def test_a_drn_size_beyond_memory_is_refused_with_the_estimate(capsys, inputs, tmp_path):
    path = tmp_path / "m.drn"
    path.write_text(DRN_FAULTS["a size far beyond memory"](_text(inputs / "m.drn")))
    assert main(["check", "--drn", str(path), 'Pmax=? [F "stopped"]']) == 2
    err = capsys.readouterr().err
    assert re.search(r"need at least [\d.]+ GiB of memory to read; this machine has [\d.]+ "
                     r"GiB available", err), err


@FUZZ
@given(st.integers(0, 10**9))
def test_damaged_drn_files(capsys, inputs, tmp_path_factory, seed):
    folder = tmp_path_factory.mktemp("drn")
    path = folder / "m.drn"
    path.write_text(damaged(_text(inputs / "m.drn"), random.Random(seed)))
    out = folder / "again.drn"
    if refused_or_answered(capsys, ["export", "--from-drn", str(path), "-o", str(out)], path,
                           [out]) == 0:
        refused_or_answered(capsys, ["check", "--drn", str(path), 'Pmax=? [F "stopped"]',
                                     "--quiet"], path)


@FUZZ
@given(st.integers(0, 10**9), st.sampled_from([".gz", ".xz", ".bz2"]))
def test_damaged_compressed_drn_files(capsys, inputs, tmp_path_factory, seed, suffix):
    """A compressed DRN file with bytes changed, cut or added at random: read, or refused in
    one line (a stream that no longer decompresses, or text the damage got through to)."""
    from rtplan.mdp.io.text import encoded
    folder = tmp_path_factory.mktemp("packed")
    path = folder / f"m.drn{suffix}"
    data = bytearray(encoded(path, _text(inputs / "m.drn")))
    rng = random.Random(seed)
    for _ in range(rng.randint(1, 4)):
        at = rng.randrange(len(data))
        how = rng.choice(["flip", "cut", "insert"])
        if how == "flip":
            data[at] ^= 1 << rng.randrange(8)
        elif how == "cut":
            del data[at:at + rng.randint(1, 64)]
        else:
            data[at:at] = bytes(rng.randrange(256) for _ in range(rng.randint(1, 8)))
    path.write_bytes(bytes(data))
    out = folder / "again.drn"
    refused_or_answered(capsys, ["export", "--from-drn", str(path), "-o", str(out)], path, [out])


@pytest.mark.parametrize("variation", list(HARMLESS))
def test_harmless_drn_variations_read_the_same(capsys, inputs, tmp_path, variation):
    def exported(path):                 # after its first line, which names the file read
        _ran(["export", "--from-drn", str(path), "-o", f"{path}.out"])
        return Path(f"{path}.out").read_text().split("\n", 1)[1]
    clean = _text(inputs / "m.drn")
    same_answer(capsys, tmp_path, "m.drn", clean, HARMLESS[variation](clean), exported)


# -- strategy files ------------------------------------------------------------------------------

@FUZZ
@given(st.integers(0, 10**9), st.sampled_from(["time.json", "stationary.json"]))
def test_damaged_strategy_files(capsys, inputs, tmp_path_factory, seed, which):
    folder = tmp_path_factory.mktemp("strategy")
    path = folder / which
    path.write_text(damaged(_text(inputs / which), random.Random(seed)))
    m = str(inputs / "m.toml")
    refused_or_answered(capsys, ["check", "--model", m, "--policy", str(path),
                                 'P=? [F "stopped"]'], path)
    out = folder / "log.csv"
    refused_or_answered(capsys, ["simulate", "--model", m, "--policy", str(path), "--sessions",
                                 "3", "-o", str(out)], path, [out])


@pytest.mark.parametrize("variation", ["CRLF line ends", "a byte-order mark"])
def test_harmless_strategy_variations_check_the_same(capsys, inputs, tmp_path, variation):
    def checked(path):
        _ran(["check", "--model", str(inputs / "m.toml"), "--policy", str(path),
              'P=? [F "stopped"]', "--json"])
        return json.loads(capsys.readouterr().out)["results"]
    clean = _text(inputs / "time.json")
    same_answer(capsys, tmp_path, "time.json", clean, HARMLESS[variation](clean), checked)


# -- study files ----------------------------------------------------------------------------------

@FUZZ
@given(st.integers(0, 10**9))
def test_damaged_study_files(capsys, inputs, tmp_path_factory, seed):
    folder = tmp_path_factory.mktemp("study")
    path = inputs / f"study-{seed}.toml"        # beside its model, which it names
    path.write_text(damaged(_text(inputs / "study.toml"), random.Random(seed)))
    out = folder / "out"
    try:
        refused_or_answered(capsys, ["sweep", str(path), "--out", str(out), "--workers", "1",
                                     "--quiet"], path, [out])
    finally:
        path.unlink()


@pytest.mark.parametrize("variation", list(HARMLESS))
def test_harmless_study_variations_give_the_same_table(capsys, inputs, tmp_path, variation):
    def table(path):
        out = tmp_path / f"{path.name}-out"
        _ran(["sweep", str(path), "--out", str(out), "--workers", "1", "--json"])
        return (out / "results.csv").read_bytes()
    clean = _text(inputs / "study.toml")
    # beside the model it names
    same_answer(capsys, inputs, f"study-{variation[:4]}.toml", clean,
                HARMLESS[variation](clean), table)


# -- property files ------------------------------------------------------------------------------

@FUZZ
@given(st.integers(0, 10**9))
def test_damaged_property_files(capsys, inputs, tmp_path_factory, seed):
    folder = tmp_path_factory.mktemp("props")
    path = folder / "props.txt"
    path.write_text(damaged(_text(inputs / "props.txt"), random.Random(seed)))
    code = refused_or_answered(capsys, ["check", "--model", str(inputs / "m.toml"), "--file",
                                        str(path)], path)
    if not split_properties(path.read_text()):         # a file of no property is refused
        assert code == 2


def test_a_property_fault_names_the_line_and_column_of_its_file(capsys, inputs, tmp_path):
    path = tmp_path / "props.txt"
    path.write_text('// first\nPmax=? [F "stopped"];  Pmin=? [F "stoped"]\n')
    assert main(["check", "--model", str(inputs / "m.toml"), "--file", str(path)]) == 2
    err = capsys.readouterr().err
    # the label starts at column 34 of line 2: the property at 24, the label at its 11th
    assert err.startswith(f"rtplan: error: {path}: line 2, column 34: ")
    assert "no label 'stoped'" in err


@pytest.mark.parametrize("variation", list(HARMLESS))
def test_harmless_property_file_variations_check_the_same(capsys, inputs, tmp_path, variation):
    def checked(path):
        _ran(["check", "--model", str(inputs / "m.toml"), "--file", str(path), "--json"])
        results = json.loads(capsys.readouterr().out)["results"]
        assert len(results) == 4
        return results
    clean = _text(inputs / "props.txt")
    same_answer(capsys, tmp_path, "props.txt", clean, HARMLESS[variation](clean), checked)
