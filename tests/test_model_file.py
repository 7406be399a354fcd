"""Model files: what loads, what is refused (exit code 2, one line naming file and entry)."""

import re
import subprocess
import sys

import numpy as np
import pytest
from helpers import BUNDLED

from rtplan import ModelError, load_model
from rtplan.cli.main import main
from rtplan.model import index_form, to_explicit_toml


@pytest.fixture(scope="module")
def bundled():
    return load_model(BUNDLED)


@pytest.fixture
def explicit_text(bundled):
    return to_explicit_toml(bundled)


def run_cli(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def refused(capsys, path, *needles, extra=()):
    """`rtplan model show --model path` fails with exit 2 and one line naming file and entry."""
    code, out, err = run_cli(capsys, "model", "show", "--model", str(path), *extra)
    assert code == 2, err
    assert out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert str(path) in lines[0] and "Traceback" not in err
    for needle in needles:
        assert needle in lines[0], lines[0]
    return lines[0]


def write(tmp_path, text, name="model.toml"):
    path = tmp_path / name
    path.write_text(text)
    return path


def first_row_of(text, action):
    """The first transition row of `action` in an explicit-form text (a regex match)."""
    section = text.index(f"[transitions.table.{action}]")
    return re.compile(r'^("NR-Neg-No") = \[(.*)\]$', re.M).search(text, section)


def replace_row(text, action, new_values):
    match = first_row_of(text, action)
    return text[:match.start(2)] + ", ".join(new_values) + text[match.end(2):]


# -- what loads ---------------------------------------------------------------------------------

def test_explicit_form_loads_back_to_identical_tables(tmp_path, bundled, capsys):
    out = tmp_path / "frozen.toml"
    code, stdout, _ = run_cli(capsys, "model", "explicit", "--model", str(BUNDLED), "-o", str(out))
    assert code == 0 and out.exists()
    frozen = load_model(out)
    assert frozen.family is None and bundled.family == "yuan2021"
    assert np.array_equal(frozen.transitions, bundled.transitions)
    assert np.array_equal(frozen.choice, bundled.choice)
    for rs in bundled.reward_sets:
        assert np.array_equal(frozen.reward_table(rs), bundled.reward_table(rs))
    assert frozen.episode == bundled.episode and frozen.states == bundled.states


def test_csv_form_loads_the_same_tables(tmp_path, bundled, explicit_text):
    rows = ["action,state,next_state,prob"]
    for a, action in enumerate(bundled.actions):
        for s, st in enumerate(bundled.states):
            for t, nx in enumerate(bundled.states):
                # index form for the next state, to show both spellings are read
                rows.append(f"{action},{st.name},\"{index_form(nx)}\","
                            f"{float(bundled.transitions[a, s, t])!r}")
    (tmp_path / "p.csv").write_text("\n".join(rows) + "\n")
    head, rest = explicit_text.split("[transitions.table.easy]", 1)
    tail = rest[rest.index("[choice.per_state]"):]
    path = write(tmp_path, head + '[transitions]\ncsv = "p.csv"\n\n' + tail)
    assert np.array_equal(load_model(path).transitions, bundled.transitions)


def test_states_in_index_form_and_any_order(tmp_path, bundled, explicit_text):
    order = list(reversed(bundled.states))
    text = re.sub(r"^states = \[.*\]$", "states = [" + ", ".join(
        index_form(s) for s in order) + "]", explicit_text, flags=re.M)
    # rows are given by name, so the table still means the same; columns follow the new order
    for a, action in enumerate(bundled.actions):
        for s, st in enumerate(bundled.states):
            values = ", ".join(repr(float(bundled.transitions[a, s, bundled.states.index(t)]))
                               for t in order)
            text = re.sub(rf'^(\[transitions\.table\.{action}\][\s\S]*?^"{st.name}") = \[.*\]$',
                          rf"\1 = [{values}]", text, count=1, flags=re.M)
    model = load_model(write(tmp_path, text))
    assert model.states == tuple(order)
    perm = [bundled.states.index(s) for s in order]
    assert np.array_equal(model.transitions, bundled.transitions[:, perm][:, :, perm])


def test_a_bundled_model_loads_by_name(bundled):
    assert load_model("yuan2021").transitions.tobytes() == bundled.transitions.tobytes()


def test_tables_are_read_only(bundled):
    with pytest.raises(ValueError):
        bundled.transitions[0, 0, 0] = 1.0


# -- what is refused ------------------------------------------------------------------------------

def test_row_that_does_not_sum_to_one(tmp_path, capsys, explicit_text):
    match = first_row_of(explicit_text, "moderate")
    values = match.group(2).split(", ")
    values[0] = repr(float(values[0]) + 1e-8)
    line = refused(capsys, write(tmp_path, replace_row(explicit_text, "moderate", values)),
                   "transitions.table.moderate.NR-Neg-No", "sum to", "not 1")
    assert "renormalise" in line


def test_row_within_the_tolerance_is_accepted(tmp_path, explicit_text):
    values = first_row_of(explicit_text, "easy").group(2).split(", ")
    values[0] = repr(float(values[0]) + 5e-10)
    load_model(write(tmp_path, replace_row(explicit_text, "easy", values)))


@pytest.mark.parametrize("bad, needle", [("-0.1", "negative"), ("nan", "finite"),
                                         ("inf", "finite"), ('"0.5"', "must be a number"),
                                         ("true", "must be a number")])
def test_bad_probabilities(tmp_path, capsys, explicit_text, bad, needle):
    values = first_row_of(explicit_text, "comfort").group(2).split(", ")
    values[1] = bad
    refused(capsys, write(tmp_path, replace_row(explicit_text, "comfort", values)),
            "transitions.table.comfort.NR-Neg-No", needle)


def test_row_of_the_wrong_length(tmp_path, capsys, explicit_text):
    values = first_row_of(explicit_text, "easy").group(2).split(", ")[:-1]
    refused(capsys, write(tmp_path, replace_row(explicit_text, "easy", values)),
            "transitions.table.easy.NR-Neg-No", "17 entries, expected 18")


@pytest.mark.parametrize("old, new, entry, needle", [
    ('"RR-Pos-Yes" = [', '"RR-Pos-Maybe" = [', "transitions.table.easy.RR-Pos-Maybe",
     "unknown key"),
    ("[transitions.table.comfort]", "[transitions.table.hug]", "transitions.table.hug",
     "unknown key"),
    ("max_rounds = 50", 'max_rounds = "50"', "episode.max_rounds", "must be an integer"),
    ("max_rounds = 50", "max_rounds = 0", "episode.max_rounds", "at least 1"),
    ("gamma = 0.95", "gamma = 1.5", "episode.gamma", "(0, 1]"),
    ("gamma = 0.95", "", "episode.gamma", "missing key"),
    ("[episode]", "[episodes]", "episodes", "unknown key"),
    ('initial = "NR-Neu-No"', 'initial = "NR-Happy-No"', "space.initial",
     "not a state of the model"),
    ('default = "R1"', 'default = "R9"', "rewards.default", "names no reward set"),
    ("stop_reward = 0.0", "stop_reward = [0]", "rewards.stop_reward", "must be a number"),
    ("emotion = {Neg = -3.0", "emotion = {Bad = -3.0", "rewards.emotion.Bad",
     "has no level 'Bad'"),
])
def test_bad_entries(tmp_path, capsys, explicit_text, old, new, entry, needle):
    assert old in explicit_text
    refused(capsys, write(tmp_path, explicit_text.replace(old, new, 1)), entry, needle)


def test_missing_sections_and_rows(tmp_path, capsys, explicit_text):
    no_episode = explicit_text[:explicit_text.index("[episode]")]
    refused(capsys, write(tmp_path, no_episode), "episode", "missing section")
    no_choice = re.sub(r"\[choice\.per_state\][\s\S]*?\n\n", "", explicit_text)
    refused(capsys, write(tmp_path, no_choice), "choice", "missing section")
    no_row = re.sub(r'^"RR-Pos-Yes" = \[.*\]\n', "", explicit_text, count=1, flags=re.M)
    refused(capsys, write(tmp_path, no_row), "transitions.table.easy.RR-Pos-Yes", "missing row")
    no_action = explicit_text.replace("[transitions.table.explain]", "[other.table]")
    refused(capsys, write(tmp_path, no_action), "unknown key")


def test_choice_probabilities_must_sum_to_one(tmp_path, capsys, explicit_text):
    text = re.sub(r'^("NR-Neg-No" = \{stop = )[^,]*', r"\g<1>0.9", explicit_text, count=1,
                  flags=re.M)
    refused(capsys, write(tmp_path, text), "choice.per_state.NR-Neg-No", "sum to")


def test_space_must_list_each_state_once(tmp_path, capsys, explicit_text):
    twice = explicit_text.replace('states = ["NR-Neg-No", "NR-Neg-Yes"',
                                  'states = ["NR-Neg-No", "NR-Neg-No"')
    refused(capsys, write(tmp_path, twice), "space.states[1]", "listed twice")
    short = explicit_text.replace('states = ["NR-Neg-No", ', "states = [")
    refused(capsys, write(tmp_path, short), "space.states", "missing NR-Neg-No")


def test_reward_set_must_cover_every_action(tmp_path, capsys, explicit_text):
    text = re.sub(r"^comfort = \{NR.*\n", "", explicit_text, count=1, flags=re.M)
    refused(capsys, write(tmp_path, text), "rewards.relevance.R1.comfort", "missing")


def test_parametric_knobs(tmp_path, capsys):
    text = BUNDLED.read_text()
    unknown = text.replace("rel_easy = ", "rel_eassy = ", 1)
    refused(capsys, write(tmp_path, unknown), "transitions.knobs.rel_eassy", "unknown key")
    missing = re.sub(r"^conf_carry = .*\n", "", text, flags=re.M)
    refused(capsys, write(tmp_path, missing), "transitions.knobs.conf_carry", "missing knob")
    wrong = re.sub(r"^(rel_cut_rr = ).*$", r"\g<1>-5.0", text, flags=re.M)
    refused(capsys, write(tmp_path, wrong), "transitions.knobs", "must be below")
    family = text.replace('family = "yuan2021"', 'family = "yuan2022"')
    refused(capsys, write(tmp_path, family), "transitions.family", "unknown family")


def test_transitions_need_exactly_one_form(tmp_path, capsys):
    text = BUNDLED.read_text().replace('family = "yuan2021"', 'family = "yuan2021"\ncsv = "x.csv"')
    refused(capsys, write(tmp_path, text), "transitions", "exactly one of")


@pytest.mark.parametrize("lines, needle", [
    (["action,state,prob"], "header"),
    (["action,state,next_state,prob", "easy,NR-Neg-No,NR-Neg-No,1.0",
      "easy,NR-Neg-No,NR-Neg-No,0.0"], "repeats the entry"),
    (["action,state,next_state,prob", "shout,NR-Neg-No,NR-Neg-No,1.0"], "unknown action"),
    (["action,state,next_state,prob", "easy,NR-Neg-No,NR-Neg-Nope,1.0"],
     "not a state of the model"),
    (["action,state,next_state,prob", "easy,NR-Neg-No,NR-Neg-No,abc"], "not a number"),
    (["action,state,next_state,prob", "easy,NR-Neg-No,NR-Neg-No,0.5"], "sum to"),
    (["action,state,next_state,prob", "easy,NR-Neg-No,NR-Neg-No"], "3 fields"),
])
def test_bad_csv(tmp_path, capsys, explicit_text, lines, needle):
    (tmp_path / "p.csv").write_text("\n".join(lines) + "\n")
    head, rest = explicit_text.split("[transitions.table.easy]", 1)
    tail = rest[rest.index("[choice.per_state]"):]
    line = refused(capsys, write(tmp_path, head + '[transitions]\ncsv = "p.csv"\n\n' + tail),
                   "transitions.csv", needle)
    assert "p.csv" in line


def test_unreadable_files(tmp_path, capsys):
    refused(capsys, tmp_path / "absent.toml", "cannot read")
    (tmp_path / "garbage.toml").write_bytes(b"\xff\xfe\x00 not toml")
    refused(capsys, tmp_path / "garbage.toml", "cannot read")
    write(tmp_path, "[model\nname = 1", "broken.toml")
    refused(capsys, tmp_path / "broken.toml", "not valid TOML")
    folder = tmp_path / "folder.toml"
    folder.mkdir()
    refused(capsys, folder, "is a folder")


def test_unknown_model_name_and_reward_set(capsys):
    code, _, err = run_cli(capsys, "solve", "--exact", "--model", "nosuchmodel")
    assert code == 2 and err.count("\n") == 1 and "--model" in err and "yuan2021" in err
    code, _, err = run_cli(capsys, "solve", "--exact", "--reward", "R3")
    assert code == 2 and err.count("\n") == 1 and "--reward" in err and "R1" in err


def test_explicit_output_is_never_half_written(tmp_path, capsys):
    code, _, err = run_cli(capsys, "model", "explicit", "-o", str(tmp_path / "no" / "x.toml"))
    assert code == 2 and "no' does not exist" in err
    broken = write(tmp_path, "[model]\n")
    target = tmp_path / "out.toml"
    code, _, err = run_cli(capsys, "model", "explicit", "--model", str(broken), "-o", str(target))
    assert code == 2 and not target.exists()
    assert list(tmp_path.glob(".out.toml.*")) == []


def test_the_console_script_exits_2_without_a_traceback(tmp_path):
    path = write(tmp_path, "[model]\nname = 3\n")
    proc = subprocess.run([sys.executable, "-m", "rtplan.cli.main", "solve", "--exact",
                           "--model", str(path)], capture_output=True, text=True)
    assert proc.returncode == 2
    assert proc.stdout == ""
    assert proc.stderr.count("\n") == 1 and "Traceback" not in proc.stderr
    assert f"{path}: model.name: must be a string" in proc.stderr


def test_library_raises_model_error_with_parts(tmp_path):
    path = write(tmp_path, "[model]\nname = 3\n")
    with pytest.raises(ModelError) as info:
        load_model(path)
    assert info.value.source == str(path) and info.value.entry == "model.name"
