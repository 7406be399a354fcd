"""DRN, Storm's explicit format: rtplan's exports read by Storm give rtplan's numbers, files
Storm writes read back and write out unchanged, and malformed files are one-line errors that
name the line."""

import json

import numpy as np
import pytest
from helpers import BUNDLED, random_pwd_model, storm_drn_values
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from rtplan import ModelError, compile_episodic, load_model
from rtplan.cli.main import main
from rtplan.mdp import backward_induction
from rtplan.mdp.io.drn import load_drn, read_drn, write_drn
from rtplan.mdp.props.check import check
from rtplan.mdp.props.parse import parse_property
from rtplan.model import to_explicit_toml
from rtplan.pwd.evaluate import stop_bounds
from rtplan.pwd.exported import explicit_model

STORM = dict(rel=1e-6, abs=1e-9)


def storm_values(path, queries):
    return storm_drn_values(path, queries)


def check_against_storm(model, tmp_path):
    aug = compile_episodic(model)
    explicit = explicit_model(model)
    path = tmp_path / "m.drn"
    path.write_text(write_drn(explicit))
    gamma = model.episode.gamma
    pmax, pmin, value, rounds = storm_values(path, [
        'Pmax=? [F "stopped"]', 'Pmin=? [F "stopped"]',
        f'R{{"{aug.reward_set}"}}max=? [Cdiscount={gamma!r}]', 'R{"rounds"}max=? [C]'])
    bounds = stop_bounds(aug)
    assert pmax == pytest.approx(bounds.p_max, **STORM)
    assert pmin == pytest.approx(bounds.p_min, **STORM)
    bi = backward_induction(aug.mdp, aug.horizon)
    assert value == pytest.approx(bi.values[0, aug.mdp.initial], **STORM)
    # the unrolled MDP is acyclic in time: its total reward is a backward induction too
    unrolled = explicit.mdp
    most = backward_induction(unrolled, aug.horizon + 1,
                              reward=explicit.rewards["rounds"].per_row(unrolled), gamma=1.0)
    assert rounds == pytest.approx(most.values[0, unrolled.initial], **STORM)


@pytest.mark.oracle("stormpy")
def test_storm_reads_the_bundled_export_and_gets_rtplans_numbers(tmp_path):
    check_against_storm(load_model(BUNDLED), tmp_path)


@pytest.mark.oracle("stormpy")
@settings(max_examples=6)
@given(st.integers(0, 10**6), st.sampled_from([(3, 1, 1), (6, 2, 2), (8, 3, 2)]))
def test_storm_reads_random_exports_and_gets_rtplans_numbers(tmp_path_factory, seed, episode):
    rounds, triggers, choice_after = episode
    model = random_pwd_model(seed, rounds, triggers, choice_after)
    check_against_storm(model, tmp_path_factory.mktemp("drn"))


@pytest.mark.oracle("stormpy")
@pytest.mark.parametrize("policy", ["optimal", "random", "clinician-rule", "file"])
@pytest.mark.parametrize("form", ["episodic", "stationary"])
def test_the_chain_of_a_strategy_is_a_dtmc_storm_checks_as_rtplan_does(
        tmp_path_factory, capsys, policy, form):
    """``export --policy``: the DTMC a strategy induces; Storm's P(stop) and expected rounds on
    it are rtplan's under ``check --policy`` (a randomised strategy's rows mixed)."""
    import json
    folder = tmp_path_factory.mktemp("chain")
    model = folder / "m.toml"
    seed = len(policy) + len(form)            # another random model for each case
    model.write_text(to_explicit_toml(random_pwd_model(seed, 5, 2, 2)))
    if policy == "file":
        assert main(["solve", "--model", str(model), "--form", form, "--policy-out",
                     str(folder / "s.json"), "--quiet"]) == 0
        policy = str(folder / "s.json")
    base = ["--model", str(model), "--form", form, "--policy", policy]
    assert main(["export", *base, "-o", str(folder / "chain.drn"), "--quiet"]) == 0
    assert read_drn((folder / "chain.drn").read_text()).kind == "dtmc"
    properties = ['P=? [F "stopped"]', 'R{"rounds"}=? [F "stopped" | "ended"]']
    if form == "stationary":            # no round limit: a session ends by a stop only
        properties[1] = 'R{"bad"}=? [F "stopped"]'
    capsys.readouterr()
    assert main(["check", *base, *properties, "--json"]) == 0
    ours = [r["value"] for r in json.loads(capsys.readouterr().out)["results"]]
    theirs = storm_values(folder / "chain.drn", properties)
    assert theirs == pytest.approx(ours, **STORM)


def test_an_rtplan_export_reads_back_to_the_same_arrays():
    explicit = explicit_model(random_pwd_model(11, 6, 2, 2))
    back = read_drn(write_drn(explicit))
    a, b = explicit.mdp, back.mdp
    for name in ("row_start", "indptr", "indices", "data"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    assert [explicit.choice_label(r) for r in range(a.n_rows)] == \
        [back.choice_label(r) for r in range(b.n_rows)]
    assert a.initial == b.initial
    # "init" is the initial state, which the reader keeps as such
    assert {n: np.flatnonzero(m).tolist() for n, m in a.labels.items()
            if m.any() and n != "init"} == \
        {n: np.flatnonzero(m).tolist() for n, m in b.labels.items()}
    assert list(explicit.rewards) == list(back.rewards)
    for name, structure in explicit.rewards.items():
        np.testing.assert_array_equal(structure.per_row(a), back.rewards[name].per_row(b))


PRISM = """mdp
module m
  s : [0..3] init 0;
  [go]   s=0 -> 1/3:(s'=1) + 2/3:(s'=2);
  [stay] s=0 -> 1/7:(s'=0) + 6/7:(s'=3);
  [go]   s=1 -> 0.5:(s'=2) + 0.5:(s'=3);
  []     s>=2 -> true;
endmodule
rewards "steps" s<2 : 1; [go] true : 5; endrewards
rewards "cost" [stay] true : 0.25; s=1 : 2; endrewards
label "done" = s=2;
label "lost" = s=3;
"""


@pytest.mark.oracle("stormpy")
def test_a_file_storm_writes_round_trips_through_rtplan(tmp_path, capsys):
    import stormpy
    source = tmp_path / "m.prism"
    source.write_text(PRISM)
    options = stormpy.BuilderOptions(build_full=True)
    options.set_build_choice_labels()
    built = stormpy.build_model(stormpy.parse_prism_program(str(source)), options=options)
    storm_file = tmp_path / "storm.drn"
    stormpy.io.export_to_drn(built, str(storm_file))
    ours = tmp_path / "ours.drn"
    assert main(["export", "--from-drn", str(storm_file), "-o", str(ours)]) == 0
    capsys.readouterr()

    def body(path):
        return [line for line in path.read_text().splitlines() if not line.startswith("//")]
    assert body(ours) == body(storm_file)            # every number as Storm wrote it
    queries = ['Pmax=? [F "done"]', 'Pmin=? [F "lost"]', 'R{"steps"}max=? [F "done" | "lost"]',
               'R{"cost"}min=? [C<=3]']
    assert storm_values(ours, queries) == pytest.approx(storm_values(storm_file, queries),
                                                        rel=1e-12)
    model = load_drn(storm_file)
    assert model.kind == "mdp" and model.mdp.n_states == built.nr_states
    assert model.mdp.n_rows == built.nr_choices
    steps = model.rewards["steps"]
    assert steps.state is not None and steps.choice is not None     # both kinds kept apart


@pytest.mark.oracle("stormpy")
def test_a_file_without_nr_choices_reads_as_storm_reads_it(tmp_path):
    """@nr_choices is optional in Storm's reader (files of older Storms lack it, among them
    its own test models): rtplan reads such a file to Storm's numbers, and still counts the
    choices of a file that declares them."""
    path = tmp_path / "no_choices.drn"
    path.write_text(GOOD.replace("@nr_choices\n3\n", ""))
    model = load_drn(path)
    assert (model.mdp.n_states, model.mdp.n_rows) == (2, 3)
    queries = ['Pmax=? [F "init"]', 'R{"r"}max=? [C<=4]', 'R{"r"}min=? [C<=4]']
    ours = [check(model, parse_property(q)).value for q in queries]
    assert ours == pytest.approx(storm_values(path, queries), rel=1e-12)
    assert ours[1] != ours[2]                       # the choices are told apart


def test_the_models_kind_is_refused_before_what_its_header_lacks(tmp_path):
    """A CTMC's header need not have what an MDP's needs: the refusal names the kind."""
    path = tmp_path / "ctmc.drn"
    path.write_text(GOOD.replace("@type: MDP", "@type: CTMC").replace("@nr_choices\n3\n", ""))
    with pytest.raises(ModelError, match="line 1: @type CTMC is not read by rtplan"):
        load_drn(path)


@pytest.mark.parametrize("suffix, start", [(".gz", b"\x1f\x8b"), (".xz", b"\xfd7zXZ\x00"),
                                           (".bz2", b"BZh")])
def test_compressed_files_are_written_by_their_name_and_read_by_their_content(
        tmp_path, capsys, suffix, start):
    """``export -o m.drn.gz`` compresses, as Storm's exporter does; reading goes by the
    stream's first bytes (as Storm's reader does), so a renamed file reads the same; the
    same model gives the same bytes (gzip's header carries no time)."""
    plain = tmp_path / "m.drn"
    plain.write_text(GOOD)
    packed = tmp_path / f"m.drn{suffix}"
    written = []
    for _ in range(2):
        assert main(["export", "--from-drn", str(plain), "-o", str(packed)]) == 0
        written.append(packed.read_bytes())
    first, second = written
    assert first.startswith(start) and second == first
    renamed = tmp_path / "renamed.drn"
    renamed.write_bytes(first)
    for path in (packed, renamed):
        model = load_drn(path)
        assert model.mdp.n_rows == 3 and model.rewards.keys() == {"r"}
    capsys.readouterr()
    assert main(["check", "--drn", str(packed), 'R{"r"}max=? [C<=4]', "--json"]) == 0
    theirs = capsys.readouterr().out
    assert main(["check", "--drn", str(plain), 'R{"r"}max=? [C<=4]', "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["results"] == json.loads(theirs)["results"]


@pytest.mark.parametrize("damage", ["cut short", "a byte changed"])
def test_a_damaged_compressed_file_is_one_line_naming_it(tmp_path, capsys, damage):
    import gzip
    data = gzip.compress(GOOD.encode(), mtime=0)
    data = data[:len(data) // 2] if damage == "cut short" else \
        data[:12] + bytes([data[12] ^ 0xFF]) + data[13:]
    path = tmp_path / "m.drn.gz"
    path.write_bytes(data)
    code = main(["export", "--from-drn", str(path), "-o", str(tmp_path / "out.drn")])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and str(path) in err, err
    assert "cannot decompress the file" in err or "cannot read" in err, err
    assert not (tmp_path / "out.drn").exists()


def test_a_compressed_file_that_expands_beyond_the_limit_is_refused(tmp_path, monkeypatch):
    import gzip

    from rtplan.mdp.io import text
    monkeypatch.setattr(text, "MAX_FILE_BYTES", len(GOOD) - 1)
    path = tmp_path / "m.drn.gz"
    path.write_bytes(gzip.compress(GOOD.encode()))
    with pytest.raises(ModelError, match=f"decompresses to more than {len(GOOD) - 1} bytes"):
        load_drn(path)
    monkeypatch.setattr(text, "MAX_FILE_BYTES", len(GOOD))
    assert load_drn(path).mdp.n_rows == 3


def test_rationals_and_a_dtmc():
    text = ("@type: DTMC\n@parameters\n\n@reward_models\n\n@nr_states\n2\n@nr_choices\n2\n"
            "@model\nstate 0 init\n\taction 0\n\t\t1 : 1/3\n\t\t0 : 2/3\n"
            "state 1 done\n\taction 0\n\t\t1 : 1\n")
    model = read_drn(text)
    assert model.kind == "dtmc" and model.rewards == {}
    np.testing.assert_allclose(model.mdp.data[:2], [2 / 3, 1 / 3], rtol=0, atol=0)
    assert model.mdp.labels["done"].tolist() == [False, True]


GOOD = ("@type: MDP\n@parameters\n\n@reward_models\nr \n@nr_states\n2\n@nr_choices\n3\n"
        "@model\nstate 0 [0] init\n\taction a [1]\n\t\t0 : 0.5\n\t\t1 : 0.5\n"
        "\taction b [2]\n\t\t1 : 1\nstate 1 [0]\n\taction a [0]\n\t\t1 : 1\n")


@pytest.mark.parametrize("old, new, needle", [
    ("@type: MDP", "@type: CTMC", "line 1: @type CTMC is not read"),
    ("@parameters\n\n", "@parameters\np q\n", "line 2: @parameters p q: a parametric"),
    ("@nr_states\n2\n", "", "the header has no @nr_states"),
    ("state 1 [0]", "state 2 [0]", "line 17: state 2 out of order"),
    ("\t\t1 : 1\nstate 1", "\t\t5 : 1\nstate 1", "line 16: target 5 is beyond"),
    ("0 : 0.5\n", "0 : 1.5\n", "line 13: probability 1.5 is not in [0, 1]"),
    ("1 : 0.5\n", "1 : 0.4\n", "line 12: the choice's probabilities sum to 0.9"),
    ("@model", "@modle", "line 10: unknown section @modle"),
    ("\t\t1 : 1\nstate 1", "\t\t1 = 1\nstate 1", "line 16: cannot read"),
    ("action a [1]", "action a [1, 2]", "line 12: has 2 rewards"),
    ("[0] init", "[0]", "exactly one state must carry the label init"),
    ("@nr_choices\n3", "@nr_choices\n4", "line 8: @nr_choices says 4"),
    ("0 : 0.5\n", "0 : x\n", "line 13: 'x' is not a probability"),
    ("action a [1]", "action a [nan]", "line 12: reward 'nan' is not a number"),
    ("0 : 0.5\n", "0 : 1e999\n", "line 13: probability inf is not in [0, 1]"),
    ("action a [1]", "action a [1e999]", "line 12: reward '1e999' is not finite"),
    ("action a [1]", "action a [1_0]", "line 12: reward '1_0' is not a number"),
    ("0 : 0.5\n", "0 : 1/0\n", "line 13: '1/0' is not a probability"),
])
def test_malformed_files_name_the_line(tmp_path, capsys, old, new, needle):
    assert old in GOOD
    path = tmp_path / "bad.drn"
    path.write_text(GOOD.replace(old, new, 1))
    with pytest.raises(ModelError) as info:
        load_drn(path)
    assert needle in str(info.value) and str(path) in str(info.value)
    code = main(["export", "--from-drn", str(path), "-o", str(tmp_path / "out.drn")])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and needle in err
    assert not (tmp_path / "out.drn").exists()


@settings(max_examples=200)
@given(st.decimals(allow_nan=False, allow_infinity=False, places=None).map(str)
       | st.builds(lambda a, b: f"{a}/{b}", st.integers(-10**30, 10**30), st.integers(1, 10**30)))
def test_numbers_read_as_their_nearest_float(text):
    """A reward written as a decimal or a fraction reads as the float nearest its exact
    value (as Fraction rounds it), whatever its digits."""
    from fractions import Fraction
    exact = Fraction(text)
    assume(abs(exact) <= 1e300)                     # beyond that, it is refused (not finite)
    drn = ("@type: DTMC\n@parameters\n\n@reward_models\nr\n@nr_states\n1\n@nr_choices\n1\n"
           f"@model\nstate 0 init\n\taction 0 [{text}]\n\t\t0 : 1\n")
    model = read_drn(drn)
    assert model.rewards["r"].per_row(model.mdp)[0] == float(exact)


NO_BRACKETS = ("@type: DTMC\n@parameters\n\n@reward_models\nr\n@nr_states\n2\n@nr_choices\n2\n"
               "@model\nstate 0 init\n\taction 0 [2.5]\n\t\t1 : 1\nstate 1 [1]\n\taction 0\n"
               "\t\t1 : 1\n")


@pytest.mark.oracle("stormpy")
def test_lines_without_reward_brackets_earn_nothing_as_in_storm(tmp_path):
    """Other tools leave out the brackets of a line with no reward; Storm reads them as 0."""
    path = tmp_path / "m.drn"
    path.write_text(NO_BRACKETS)
    model = load_drn(path)
    np.testing.assert_array_equal(model.rewards["r"].per_row(model.mdp), [2.5, 1.0])
    for query in ('R{"r"}=? [C<=3]', 'R{"r"}=? [C<=1]', 'R{"r"}=? [Cdiscount=0.5]'):
        ours = check(model, parse_property(query)).value
        assert ours == pytest.approx(storm_drn_values(path, [query])[0], rel=1e-6), query


def test_an_empty_file_is_named_as_such():
    with pytest.raises(ModelError, match="line 1: the file is empty"):
        read_drn("", "empty.drn")


def test_a_drn_file_given_as_a_model_file_points_at_drn(tmp_path, capsys):
    path = tmp_path / "m.drn"
    path.write_text(GOOD)
    assert main(["check", "--model", str(path), 'P=? [F "x"]']) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "not valid TOML" in err and "check --drn" in err


def test_the_good_file_reads():
    model = read_drn(GOOD)
    assert model.mdp.n_states == 2 and model.mdp.n_rows == 3
    assert [model.choice_label(r) for r in range(3)] == ["a", "b", "a"]
    np.testing.assert_array_equal(model.rewards["r"].per_row(model.mdp), [1, 2, 0])
