"""The PRISM program of a PwD model: Storm builds it and gets rtplan's numbers."""

import shutil

import pytest
from helpers import BUNDLED, random_pwd_model, storm_environment
from hypothesis import given, settings
from hypothesis import strategies as st

from rtplan import load_model
from rtplan.checking.prism import to_prism
from rtplan.cli.main import main
from rtplan.mdp.props.check import check
from rtplan.mdp.props.parse import parse_property
from rtplan.pwd.exported import explicit_model

QUERIES = ['Pmax=? [F "stopped"]', 'Pmin=? [F "stopped"]', 'Pmax=? [F<=4 "bad"]',
           'Pmin=? [G !"confused"]', 'Pmax=? [F "ended"]', 'R{"bad"}min=? [C<=50]',
           'R{"rounds"}max=? [F "stopped" | "ended"]', 'R{"rr"}max=? [C<=3]']


def agree(model, tmp_path):
    import stormpy
    path = tmp_path / "m.prism"
    path.write_text(to_prism(model))
    program = stormpy.parse_prism_program(str(path))
    options = stormpy.BuilderOptions(build_full=True)
    built = stormpy.build_model(program, options=options)
    explicit = explicit_model(model)
    gamma = model.episode.gamma
    queries = QUERIES + [f'R{{"{n}"}}max=? [Cdiscount={gamma!r}]' for n in model.reward_sets]
    for q in queries:
        result = stormpy.model_checking(built, stormpy.parse_properties(q, program)[0],
                                        environment=storm_environment())
        theirs = result.get_value(built.initial_states[0])
        assert check(explicit, parse_property(q)).value == pytest.approx(theirs, rel=1e-6,
                                                                        abs=1e-9), q


@pytest.mark.oracle("stormpy")
def test_storm_builds_the_bundled_program_and_gets_rtplans_numbers(tmp_path):
    agree(load_model(BUNDLED), tmp_path)


@pytest.mark.oracle("stormpy")
@settings(max_examples=5)
@given(st.integers(0, 10**6), st.sampled_from([(3, 1, 1), (5, 2, 2), (6, 3, 3)]))
def test_random_models(tmp_path_factory, seed, episode):
    agree(random_pwd_model(seed, *episode), tmp_path_factory.mktemp("p"))


def test_the_export_command(tmp_path, capsys):
    out = tmp_path / "m.prism"
    assert main(["export", "--format", "prism", "-o", str(out)]) == 0
    text = out.read_text()
    # a command per PwD state for each action; the choice twice (the last trigger apart)
    assert text.count("[easy] e=0 & t<ROUNDS") == 18
    assert text.count("[choice] e=0 & t<ROUNDS") == 36
    assert main(["export", "--format", "prism", "--form", "stationary", "-o", str(out)]) == 2
    assert "--format: prism" in capsys.readouterr().err


def test_the_dot_picture(tmp_path, capsys):
    import re
    out = tmp_path / "chain.dot"
    assert main(["export", "--format", "dot", "--form", "stationary", "--prune", "0.04",
                 "-o", str(out)]) == 0
    text = out.read_text()
    probabilities = [float(p) for p in re.findall(r'label="\w+ ([0-9.]+)"', text)]
    assert probabilities and min(probabilities) >= 0.04
    assert 'label="NR-Neu-No\\nk=0"' in text                       # the start is drawn
    assert re.search(r'label="[A-Z][A-Z]-Neg-\w+\\nk=\d", shape=box, style=filled, '
                     r'fillcolor="#f4b6b6"', text)                  # bad moments shaded
    assert 'label="stopped"' in text


@pytest.mark.skipif(shutil.which("dot") is None, reason="needs Graphviz's dot (CI installs it)")
def test_the_picture_renders(tmp_path, capsys):
    picture = tmp_path / "chain.svg"
    assert main(["export", "--format", "dot", "-o", str(picture)]) == 0     # Graphviz's dot
    assert picture.read_bytes().lstrip().startswith((b"<?xml", b"<svg"))
    capsys.readouterr()
