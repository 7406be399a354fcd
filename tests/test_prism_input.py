"""PRISM programs in (`rtplan check --prism`, `export --from-prism`): built as Storm builds them
(the same states, choices, transitions and labels, and the same answers) on every DTMC and
MDP example stormpy ships and on random programs; bad programs refused in one line."""

import json
from pathlib import Path

import numpy as np
import pytest
import stormpy  # noqa: E402  (the outside reference: a test dependency)

from rtplan import ModelError
from rtplan.cli.main import main
from rtplan.mdp.prism.build import build_prism, load_prism
from rtplan.mdp.prism.parser import parse_program
from rtplan.mdp.prism.resolve import resolve

FILES = Path(stormpy.__file__).parent / "examples" / "files"

# every DTMC and MDP example of stormpy 2.0, with the constants it leaves open
EXAMPLES = {
    "dtmc/brp-16-2.pm": {}, "dtmc/brp.pm": {"N": 16, "MAX": 2},
    "dtmc/crowds-5-5.pm": {}, "dtmc/crowds5_5.pm": {}, "dtmc/die.pm": {},
    "dtmc/infinite.pm": {}, "dtmc/leader-3-5.pm": {}, "dtmc/leader3_5.pm": {},
    "dtmc/nand-5-2.pm": {}, "dtmc/negativevals.pm": {}, "dtmc/test_conditional.pm": {},
    "mdp/SmallPrismTest.nm": {}, "mdp/SmallPrismTest2.nm": {}, "mdp/coin2-2.nm": {},
    "mdp/coin2.nm": {"K": 2}, "mdp/csma2-2.nm": {}, "mdp/csma2_2.nm": {},
    "mdp/die_c1.nm": {}, "mdp/die_selection.nm": {}, "mdp/firewire.nm": {"delay": 3, "fast": 0.5},
    "mdp/firewire3-0.5.nm": {}, "mdp/leader3.nm": {}, "mdp/leader4.nm": {},
    "mdp/maze_2.nm": {}, "mdp/maze_2_multigoal.nm": {}, "mdp/multiobjective1.nm": {},
    "mdp/multiobjective2.nm": {}, "mdp/scheduler_generation.nm": {}, "mdp/slipgrid.nm": {},
    "mdp/slipgrid_sketch.nm": {"V": 2}, "mdp/tiny_rewards.nm": {}, "mdp/two_dice.nm": {},
    "mdp/wlan0-2-2.nm": {},
}
# the examples rtplan refuses, and why (each is one line naming the place)
REFUSED = {"mdp/coin2-2-illegalSynchronizingWrite.nm": "assigns the global variable",
           "mdp/system_composition.nm": "'system' is not in the PRISM subset",
           "mdp/system_composition2.nm": "'system' is not in the PRISM subset",
           "mdp/wlan0_collide.nm": "is not defined"}


def storm_model(path: Path, constants: dict, properties: list[str] | None = None):
    program = stormpy.parse_prism_program(str(path))
    if constants:
        manager = program.expression_manager
        given = {}
        for c in program.constants:
            if c.name in constants:
                v = constants[c.name]
                given[c.expression_variable] = (manager.integer(int(v)) if str(c.type) == "int"
                                                else manager.rational(stormpy.Rational(v)))
        program = program.define_undefined_constants(given)
    if properties:     # expressions over variables become labels only when built with them
        return program, stormpy.build_model(program, [
            p for q in properties for p in stormpy.parse_properties(q, program)])
    return program, stormpy.build_model(program)


def queries(built) -> list[str]:
    """A property per label (reachability, both directions on an MDP) and per reward
    structure (cumulative within 10 steps, and to a deadlock or a label where finite)."""
    mdp, kind = built.model.mdp, built.model.kind
    out = []
    for label in sorted(mdp.labels):
        if kind == "dtmc":
            out.append(f'P=? [F "{label}"]')
        else:
            out += [f'Pmax=? [F "{label}"]', f'Pmin=? [F "{label}"]']
    for name in built.model.rewards:
        r = f'R{{"{name}"}}' if name else "R"       # the unnamed structure: R=? [...]
        out += [f"{r}=? [C<=10]"] if kind == "dtmc" else \
            [f"{r}max=? [C<=10]", f"{r}min=? [C<=10]"]
    return out


def ours(model, query: str) -> float:
    from rtplan.mdp.props.check import check
    from rtplan.mdp.props.parse import parse_property
    return check(model, parse_property(query)).value


@pytest.mark.parametrize("name", sorted(EXAMPLES))
def test_every_example_builds_and_answers_as_storm(name):
    path = FILES / name
    built = load_prism(path, EXAMPLES[name])
    program, theirs = storm_model(path, EXAMPLES[name])
    mdp = built.model.mdp
    assert (mdp.n_states, mdp.n_rows, mdp.indices.size) == \
        (theirs.nr_states, theirs.nr_choices, theirs.nr_transitions)
    storm_labels = theirs.labeling.get_labels()
    assert set(mdp.labels) == storm_labels
    for label in storm_labels:
        assert int(mdp.labels[label].sum()) == \
            theirs.labeling.get_states(label).get_number_of_set_bits(), label
    assert set(built.model.rewards) == set(theirs.reward_models)
    init = theirs.initial_states[0]
    for q in queries(built):
        expected = stormpy.model_checking(
            theirs, stormpy.parse_properties(q, program)[0]).get_value(init)
        assert ours(built.model, q) == pytest.approx(expected, rel=1e-6, abs=1e-9), q


@pytest.mark.parametrize("name", sorted(REFUSED))
def test_the_examples_outside_the_subset_are_one_line(name, capsys):
    code = main(["check", "--prism", str(FILES / name), 'P=? [F "x"]'])
    out, err = capsys.readouterr()
    assert code == 2 and out == "" and len(err.strip().splitlines()) == 1
    assert REFUSED[name] in err and "line " in err and str(FILES / name) in err


def random_program(seed: int) -> tuple[str, str]:
    """A program of 2-3 modules with counters synchronised on shared actions, constants,
    a formula, labels and rewards (state and transition), as a DTMC or an MDP."""
    rng = np.random.default_rng(seed)
    kind = "dtmc" if seed % 2 else "mdp"
    n_modules = int(rng.integers(2, 4))
    K = int(rng.integers(2, 4))
    lines = [kind, f"const int K = {K};", "const double p = 0.3;",
             "formula both = x0 > 0 & x1 > 0;"]
    shared = ["a", "b"]
    for m in range(n_modules):
        x = f"x{m}"
        lines += [f"module M{m}", f"  {x} : [0..K] init {int(rng.integers(0, K + 1))};",
                  f"  f{m} : bool init false;"]
        for a in shared:
            if rng.random() < 0.7:
                q = round(float(rng.uniform(0.1, 0.9)), 2)
                lines.append(f"  [{a}] {x} < K -> {q} : ({x}'={x}+1) + {1 - q!r} : ({x}'=0);")
                lines.append(f"  [{a}] {x} = K -> ({x}'=0) & (f{m}'=!f{m});")
        lines.append(f"  [] {x} < K & !f{m} -> p : ({x}'=min({x}+2, K)) + 1-p : true;")
        if rng.random() < 0.5:
            lines.append(f"  [] {x} = K -> 0.5 : (f{m}'=true) + 0.5 : ({x}'=floor({x}/2));")
        lines.append("endmodule")
    lines += ['label "goal" = both & x0 = K;', 'label "flag" = f0;',
              'rewards "r"', "  both : 1;", "  [a] true : 2.5;", "  [] x0 = K : 1;",
              "endrewards", 'rewards "s"', "  x1 > 0 : x1;", "endrewards"]
    return kind, "\n".join(lines) + "\n"


@pytest.mark.parametrize("seed", range(8))
def test_random_programs_build_and_answer_as_storm(tmp_path, seed):
    _, text = random_program(seed)
    path = tmp_path / f"random-{seed}.prism"
    path.write_text(text)
    built = load_prism(path)
    program, theirs = storm_model(path, {})
    mdp = built.model.mdp
    assert (mdp.n_states, mdp.n_rows, mdp.indices.size) == \
        (theirs.nr_states, theirs.nr_choices, theirs.nr_transitions)
    init = theirs.initial_states[0]
    for q in queries(built):
        expected = stormpy.model_checking(
            theirs, stormpy.parse_properties(q, program)[0]).get_value(init)
        assert ours(built.model, q) == pytest.approx(expected, rel=1e-6, abs=1e-9), q


def test_properties_over_variables_constants_and_formulas(capsys):
    """As PRISM's property files write them, beside Storm on the same program."""
    path = FILES / "mdp" / "coin2-2.nm"
    props = ['Pmin=? [F pc1=3 & pc2=3 & coin1=coin2]', 'Pmax=? [F counter/range < 0.2]',
             'Pmin=? [!(pc1=3) U pc2=3]', '"named": Pmax=? [F "finished" & counter>=left]']
    code = main(["check", "--prism", str(path), *props, "--json"])
    out, _ = capsys.readouterr()
    assert code == 0
    results = json.loads(out)["results"]
    texts = [t.split(": ", 1)[1] if t.startswith('"') else t for t in props]
    program, theirs = storm_model(path, {}, texts)
    for r, text in zip(results, texts, strict=True):
        expected = stormpy.model_checking(
            theirs, stormpy.parse_properties(text, program)[0]).get_value(theirs.initial_states[0])
        assert r["value"] == pytest.approx(expected, rel=1e-6, abs=1e-9), text
    assert results[-1]["name"] == "named"


def storm_answer(model, prop):
    """Storm's answer in the (first) initial state: a value, or whether a bound holds."""
    found = stormpy.model_checking(model, prop)
    state = model.initial_states[0]
    if hasattr(found, "get_truth_values_vector"):
        return bool(found.get_truth_values_vector()[state])
    return found.get_value(state)


def test_bounds_over_the_programs_constants_as_storm_reads_them(capsys):
    """A step bound, a probability bound and a reward bound written with the program's
    constants (K open, given with --const; N, counter_init defined)."""
    path = FILES / "mdp" / "coin2.nm"
    props = ['Pmax=? [F<=K+6 "finished"]', 'Pmin=? [F<N*5 "finished"]',
             'R{"steps"}max=? [C<=counter_init]', 'P>=1/(K+2) [F<=4*K "finished"]',
             'Pmax=? [F<=K*N "all_coins_equal_1"]']
    code = main(["check", "--prism", str(path), "--const", "K=2", *props, "--json"])
    out, _ = capsys.readouterr()
    assert code == 0
    results = json.loads(out)["results"]
    program, theirs = storm_model(path, {"K": 2})
    for text, r in zip(props, results, strict=True):
        expected = storm_answer(theirs, stormpy.parse_properties(text, program)[0])
        got = r["value"] if r.get("holds") is None else r["holds"]
        assert got == pytest.approx(expected, rel=1e-9, abs=1e-12), text


def test_a_property_file_declares_constants_and_labels(tmp_path, capsys):
    """PRISM's property files: const (defined there, or open and given with --const) and
    label lines, then named and unnamed properties that use them; against Storm on the same
    properties with the values written in."""
    path = FILES / "mdp" / "two_dice.nm"
    props = tmp_path / "dice.props"
    props.write_text('// dice\nconst int k = 5;\nconst double least;\n'
                     'label "both6" = d1=6 & d2=6;\n"seven": Pmax=? [ F<=k s1=7 & s2=7 ]\n'
                     'Pmin=? [ F<=2*k "done" ]\nP>=least [ F "both6" ];\n'
                     'Pmax=? [ F<=k+1 "both6" ]\n')
    code = main(["check", "--prism", str(path), "--file", str(props), "--const", "least=0.1",
                 "--json"])
    out, _ = capsys.readouterr()
    assert code == 0
    results = json.loads(out)["results"]
    written = ['Pmax=? [ F<=5 s1=7 & s2=7 ]', 'Pmin=? [ F<=10 "done" ]',
               'P>=0.1 [ F d1=6 & d2=6 ]', 'Pmax=? [ F<=6 d1=6 & d2=6 ]']
    program, theirs = storm_model(path, {}, written)
    for text, r in zip(written, results, strict=True):
        expected = storm_answer(theirs, stormpy.parse_properties(text, program)[0])
        got = r["value"] if r.get("holds") is None else r["holds"]
        assert got == pytest.approx(expected), text
    assert results[0]["name"] == "seven"


@pytest.mark.parametrize("lines, options, where, fault", [
    ("const int d1 = 3;\nPmax=? [F \"done\"]\n", [], "line 1, column 11",
     "'d1' is already a name of the program"),
    ("const int k = d1;\nPmax=? [F<=k \"done\"]\n", [], "line 1, column 11",
     "defined by a variable"),
    ("const int k;\nPmax=? [F<=k \"done\"]\n", [], "line 1, column 11",
     "constant 'k' is not defined"),
    ("const int k = 3;\nPmax=? [F<=k \"done\"]\n", ["--const", "k=4"], "line 1, column 11",
     "--const cannot change it"),
    ("label \"done\" = d1=1;\nPmax=? [F \"done\"]\n", [], "line 1, column 7",
     "label 'done' is already defined"),
    ("Pmax=? [F<=d1 \"done\"]\n", [], "line 1, column 12", "'d1' names a variable"),
    ("Pmax=? [F<=1/2 \"done\"]\n", [], "line 1, column 12", "whole number"),
    ("Pmax=? [F<=1/0 \"done\"]\n", [], "line 1, column 12", "whole number"),
    ("  const int = 3;\nPmax=? [F \"done\"]\n", [], "line 1, column 13",
     "expected the constant's name"),
])
def test_bad_declarations_and_bounds_are_one_line_naming_the_file(tmp_path, capsys, lines,
                                                                  options, where, fault):
    props = tmp_path / "bad.props"
    props.write_text(lines)
    code = main(["check", "--prism", str(FILES / "mdp" / "two_dice.nm"), "--file", str(props),
                 *options])
    out, err = capsys.readouterr()
    assert code == 2 and out == "" and len(err.strip().splitlines()) == 1, err
    assert f"{props}: {where}" in err and fault in err, err


def test_a_declaration_without_a_program_is_one_line(tmp_path, capsys):
    props = tmp_path / "p.props"
    props.write_text('const int k = 3;\nPmax=? [F "goal"]\n')
    drn = tmp_path / "m.drn"
    assert main(["export", "--from-prism", str(FILES / "mdp" / "two_dice.nm"), "-o",
                 str(drn)]) == 0
    capsys.readouterr()
    code = main(["check", "--drn", str(drn), "--file", str(props)])
    out, err = capsys.readouterr()
    assert code == 2 and out == "" and f"{props}: line 1, column 1" in err and \
        "read with --prism" in err


BAD = [
    ("dtmc\nmodule m\n  x : [0..2] init 0;\n  [] x<2 -> (x'=x+1)\nendmodule\n", [],
     "line 5, column 1", "expected ';'"),
    ("dtmc\nconst int N;\nmodule m\n  x : [0..N] init 0;\n  [] true -> (x'=x);\nendmodule\n",
     [], "line 4, column", "constant 'N' is not defined"),
    ("dtmc\nmodule m\n  x : [0..2] init 0;\n  [] true -> (x'=x+1);\nendmodule\n", [],
     "line 4, column 3", "outside its range 0..2"),
    ("dtmc\nmodule m\n  x : [0..2] init 0;\n  [] x<2 -> 0.5 : (x'=x+1) + 0.4 : true;\n"
     "endmodule\n", [], "line 4, column 3", "sum to"),
    ("dtmc\nmodule m\n  x : [0..2] init 0;\n  [] x<2 -> (x'=x+1);\nendmodule\n",
     ['P=? [F "gone"]'], "column 8", "unknown label 'gone'"),
    ("dtmc\nmodule m\n  x : [0..2] init 0;\n  [] x<2 -> (x'=x+1);\nendmodule\n",
     ['P=? [F y=1]'], "column", "unknown name 'y'"),
    ("ctmc\nmodule m\n  x : [0..2] init 0;\nendmodule\n", [], "line 1, column 1",
     "ctmc model is not read"),
]


@pytest.mark.parametrize("text, props, where, fault", BAD)
def test_bad_programs_are_one_line_naming_line_and_column(tmp_path, capsys, text, props,
                                                          where, fault):
    path = tmp_path / "bad.prism"
    path.write_text(text)
    code = main(["check", "--prism", str(path), *(props or ['P=? [F true]'])])
    out, err = capsys.readouterr()
    assert code == 2 and out == "" and len(err.strip().splitlines()) == 1, err
    assert where in err and fault in err and "Traceback" not in err


def test_a_state_space_too_large_stops_with_the_count_and_the_estimate(tmp_path):
    path = tmp_path / "big.prism"
    path.write_text("mdp\nmodule m\n  x : [0..1000] init 0;\n  y : [0..1000] init 0;\n"
                    "  [] true -> 0.5 : (x'=mod(x+1, 1001)) + 0.5 : (y'=mod(y+7, 1001));\n"
                    "endmodule\n")
    program = resolve(parse_program(path.read_text(), path))
    with pytest.raises(ModelError, match=r"1000 states built when the limit of 1000 .* up to "
                                         r"1002001"):
        build_prism(program, max_states=1000)


def test_deadlocks_get_a_self_loop_and_a_note(tmp_path, capsys):
    path = tmp_path / "dead.prism"
    path.write_text("dtmc\nmodule m\n  x : [0..3] init 0;\n  [] x<2 -> (x'=x+1);\nendmodule\n")
    code = main(["check", "--prism", str(path), 'P=? [F "deadlock"]'])
    out, _ = capsys.readouterr()
    assert code == 0 and "1 deadlock state(s) given a self-loop" in out


# precedence and associativity, each label over 24 states of three booleans and a counter
# (``<=>``, which Storm does not parse, is PRISM's: looser than ``|``, tighter than ``=>``)
EXPRESSIONS = ["p => q => r", "p | q => r", "p => q | r", "p & q => r", "!p = q", "p = q = r",
               "p = q & r", "p ? q : r ? p : q", "p | q ? r : p", "p & q | r", "p | q & r",
               "!p & q", "-k < -1", "k - 1 - 1 = 0", "k / 2 / 2 > 0.2", "mod(k - 3, 2) = -1",
               "floor(-0.5) = -1", "pow(k, -1) > 0.6", "min(k, 1.5) = 1.5", "k = 1.0",
               "p => !q => r | k > 1 ? q : !r => p"]


def test_operators_bind_and_associate_as_storm_parses_them(tmp_path):
    path = tmp_path / "ops.prism"
    path.write_text("mdp\nmodule m\n  p : bool; q : bool; r : bool; k : [0..2];\n"
                    "  [] true -> 1/6 : (p'=!p) + 1/6 : (q'=!q) + 1/6 : (r'=!r) + 1/2 : "
                    "(k'=mod(k+1,3));\nendmodule\n"
                    + "".join(f'label "l{i}" = {e};\n' for i, e in enumerate(EXPRESSIONS)))
    mdp = load_prism(path).model.mdp
    _, theirs = storm_model(path, {})
    assert mdp.n_states == theirs.nr_states == 24
    for i, e in enumerate(EXPRESSIONS):
        assert int(mdp.labels[f"l{i}"].sum()) == \
            theirs.labeling.get_states(f"l{i}").get_number_of_set_bits(), e


@pytest.mark.parametrize("kind", ["dtmc", "mdp"])
def test_a_deadlock_state_earns_nothing_as_in_storms_build(tmp_path, kind):
    """Storm gives a deadlock state's self-loop no reward, its state reward included (PRISM
    would keep the state reward): the totals differ by 5 a step once x=1 is reached."""
    path = tmp_path / "dead.prism"
    path.write_text(f"{kind}\nmodule m\n  x : [0..2] init 0;\n"
                    "  [] x=0 -> 0.5 : (x'=1) + 0.5 : (x'=2);\n  [go] x=2 -> (x'=2);\n"
                    "endmodule\nrewards \"r\"\n  true : 1;\n  x=1 : 5;\n  [go] true : 3;\n"
                    "endrewards\n")
    built = load_prism(path)
    program, theirs = storm_model(path, {})
    assert int(built.model.mdp.labels["deadlock"].sum()) == 1
    init = theirs.initial_states[0]
    for q in queries(built):
        expected = stormpy.model_checking(
            theirs, stormpy.parse_properties(q, program)[0]).get_value(init)
        assert ours(built.model, q) == pytest.approx(expected, rel=1e-9), q


def test_export_from_prism_writes_the_drn_storm_builds(tmp_path, capsys):
    source = FILES / "mdp" / "two_dice.nm"
    out = tmp_path / "two_dice.drn"
    assert main(["export", "--from-prism", str(source), "--format", "drn", "-o", str(out)]) == 0
    capsys.readouterr()
    theirs = stormpy.build_model_from_drn(str(out))
    program, direct = storm_model(source, {})
    assert (theirs.nr_states, theirs.nr_choices, theirs.nr_transitions) == \
        (direct.nr_states, direct.nr_choices, direct.nr_transitions)


def test_several_initial_states_are_reported_as_storm_reports(tmp_path, capsys):
    path = tmp_path / "several.prism"
    path.write_text("dtmc\nmodule m\n  x : [0..3];\n  [] x<3 -> 0.5 : (x'=x+1) + 0.5 : (x'=0);\n"
                    "  [] x=3 -> true;\nendmodule\ninit x<=1 endinit\nlabel \"top\" = x=3;\n")
    code = main(["check", "--prism", str(path), 'P=? [F<=3 "top"]', 'P>=0.2 [F<=3 "top"]',
                 "--json"])
    out, _ = capsys.readouterr()
    assert code == 0
    d = json.loads(out)
    program, theirs = storm_model(path, {})
    prop = stormpy.parse_properties('P=? [F<=3 "top"]', program)[0]
    found = stormpy.model_checking(theirs, prop)
    values = [found.get_value(s) for s in theirs.initial_states]
    assert d["initial_states"] == len(values) == 2
    assert d["results"][0]["initial"] == pytest.approx({"min": min(values),
                                                        "max": max(values)})
    assert d["results"][1]["holds"] is (min(values) >= 0.2)
