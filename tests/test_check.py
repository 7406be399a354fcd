"""Property checking: the grammar (what parses, and where a fault is), and every property form
against Storm on the same models: the bundled episodic model, random PwD models, random cyclic
MDPs and DTMCs."""

import numpy as np
import pytest
from helpers import BUNDLED, random_mdp, random_pwd_model, storm_drn_values
from hypothesis import given, settings
from hypothesis import strategies as st

from rtplan import ModelError, compile_episodic, load_model
from rtplan.cli.main import main
from rtplan.mdp import MDP
from rtplan.mdp.explicit import ExplicitModel, RewardStructure
from rtplan.mdp.io.drn import write_drn
from rtplan.mdp.props.ast import Label, Not, Until
from rtplan.mdp.props.check import check
from rtplan.mdp.props.parse import parse_multi, parse_property, split_properties
from rtplan.pwd.evaluate import evaluate
from rtplan.pwd.exact import solve_exact
from rtplan.pwd.exported import explicit_model
from rtplan.strategies.rows import strategy_rows, uniform_random

STORM = dict(rel=1e-6, abs=1e-8)      # Storm's default engine iterates to 1e-6 (relative)


def storm_values(model: ExplicitModel, queries, tmp_path):
    path = tmp_path / "m.drn"
    path.write_text(write_drn(model))
    return storm_drn_values(path, queries)


def agree(model, queries, tmp_path):
    theirs = storm_values(model, queries, tmp_path)
    for q, value in zip(queries, theirs):
        ours = check(model, parse_property(q)).value
        assert ours == pytest.approx(value, **STORM), q


# -- the grammar -----------------------------------------------------------------------------

def test_the_forms_parse():
    q = parse_property('Pmin=? ["relevant" U<=5 !"stopped"]')
    assert (q.kind, q.direction, q.comparison) == ("P", "min", None)
    assert q.path == Until(Label("relevant", 9), Not(Label("stopped", 26)), 5)
    assert parse_property('P=? [F<3 "x"]').path.bound == 2           # < k is <= k-1
    r = parse_property('R{"R1"}max>=4.5 [C<=50]')
    assert (r.kind, r.reward, r.direction, r.comparison, r.threshold) == \
        ("R", "R1", "max", ">=", 4.5)
    assert parse_property("Rmin=? [Cdiscount=0.9]").path.gamma == 0.9
    assert split_properties('P=? [F "a"]; Pmax=? [G "b"]\r\n// note\n  R=? [C<=2] // x') == [
        ('P=? [F "a"]', 1, 1), ('Pmax=? [G "b"]', 1, 14), ("R=? [C<=2]", 3, 3)]


def test_the_tokens_are_read_as_prism_reads_them():
    """Longest keywords, precedence, escapes, numbers with exponents, a multi's pieces."""
    from rtplan.mdp.props.ast import And, Const, Or
    q = parse_property('Pmax=?[F!"a"&"b"|true&false]')        # no spaces needed
    assert q.direction == "max"
    assert q.path.right == Or(And(Not(Label("a", 10)), Label("b", 14)),
                              And(Const(True), Const(False)))
    assert parse_property('R{"say \\"hi\\""}=? [F "x"]').reward == 'say "hi"'
    assert parse_property('P>=.5e-1 [G "a"]').threshold == 0.05
    assert parse_property('P<1E0 [X ("a")]').threshold == 1.0
    multi = parse_multi(' multi( Pmax=? [F "a"] ,R{"r"}max=? [C<=3] ) ')
    assert [o.text for o in multi.objectives] == ['Pmax=? [F "a"]', 'R{"r"}max=? [C<=3]']
    assert [o.column for o in multi.objectives] == [9, 25]


@pytest.mark.parametrize("text, column, fault", [
    ('P=? [F<=1.5 "a"]', 10, "unexpected '.5'"),            # a time bound is an integer
    ('P=? [F\xa0"a"]', 7, "unexpected '\\xa0'"),             # ASCII white space only
    ('P=? [F "a"] "b"', 13, """unexpected '"b"'"""),
    ('Pmaxi=? [F "a"]', 5, "unexpected 'i'"),
    ('multi(Pmax=? [F "a"])', 1, "unexpected 'multi'"),      # not a single property
    ('', 1, "unexpected end of the property"),
    ('P=? [F stopped]', 8, "unexpected 's'"),
    ('Pmax=? [F "x"', 14, "unexpected end of the property"),
    ('Q=? [F "x"]', 1, "unexpected 'Q'"),
    ('P<=1.5 [F "x"]', 1, "a probability bound must lie in [0, 1]"),
    ('P=? [F "a" "b"]', 12, """unexpected '"b"'"""),
    ('Rmax=? [Cdiscount=1.5]', 1, "the discount must lie in (0, 1)"),
    ('P=? [F ("a" | "b"]', 18, "unexpected ']'"),
    ('Pmax=? [F<=x "a"]', 12, "unexpected 'x'"),
])
def test_malformed_properties_name_the_column(text, column, fault):
    with pytest.raises(ModelError) as info:
        parse_property(text)
    assert str(info.value) == f"property: column {column}: {text!r}: {fault}"

LOWER = "a lower step bound (F>=k, F>k, F[a,b]) is not read by rtplan: a step bound is <=k or <k"
LTL = ("makes an LTL formula (G F, X X, F a | F b), which rtplan does not read: a path formula "
       "has one temporal operator, over state formulas")


@pytest.mark.parametrize("text, column, fault", [
    ('Pmax=? [F[2,5] "a"]', 10, LOWER),                  # Storm answers these: say so
    ('Pmax=? [F>=3 "a"]', 10, LOWER),
    ('P=? ["a" U>2 "b"]', 11, LOWER),
    ('Pmin=? [G[1,4] "a"]', 10, LOWER),
    ('Pmax=? [G F "a"]', 11, "'F' here " + LTL),
    ('Pmax=? [X X "a"]', 11, "'X' here " + LTL),
    ('Pmax=? [F "a" | F "b"]', 17, "'F' here " + LTL),
    ('Pmax=? [(F "a") & (G "b")]', 10, "'F' here " + LTL),
    ('Pmax=? [F !G "a"]', 12, "'G' here " + LTL),
])
def test_what_storm_reads_beyond_the_grammar_is_named(text, column, fault):
    """The forms Storm answers and rtplan does not (a lower or interval step bound; LTL)
    are refused by what they are, not by the token where the grammar stopped."""
    with pytest.raises(ModelError) as info:
        parse_property(text)
    assert str(info.value) == f"property: column {column}: {text!r}: {fault}"


# -- against Storm -------------------------------------------------------------------------------

PWD_QUERIES = ['Pmax=? [F "stopped"]', 'Pmin=? [F "stopped"]', 'Pmax=? [F<=10 "bad"]',
               'Pmin=? [G !"confused"]', 'Pmax=? ["relevant" U<=5 "stopped"]',
               'Pmin=? ["relevant" U "stopped"]', 'Pmax=? [X "bad"]', 'Pmax=? [F "ended"]',
               'R{"rounds"}max=? [F "stopped" | "ended"]',
               'R{"rounds"}min=? [F "stopped" | "ended"]', 'R{"bad"}max=? [C<=7]']


@pytest.mark.oracle("stormpy")
def test_the_bundled_model_against_storm(tmp_path):
    model = load_model(BUNDLED)
    explicit = explicit_model(model)
    gamma = model.episode.gamma
    agree(explicit, PWD_QUERIES + ['R{"R1"}max=? [C<=50]', 'R{"R2"}min=? [C<=50]',
                                   f'R{{"R1"}}max=? [Cdiscount={gamma}]'], tmp_path)
    # and what `solve --exact` says, from the same checker
    exact = solve_exact(model, "R1")
    assert check(explicit, parse_property('Pmax=? [F "stopped"]')).value == \
        pytest.approx(exact.bounds.p_max, abs=1e-12)


@pytest.mark.oracle("stormpy")
@settings(max_examples=5)
@given(st.integers(0, 10**6), st.sampled_from([(4, 2, 1), (6, 2, 2), (5, 3, 3)]))
def test_random_pwd_models_against_storm(tmp_path_factory, seed, episode):
    model = random_pwd_model(seed, *episode)
    agree(explicit_model(model), PWD_QUERIES, tmp_path_factory.mktemp("c"))


def random_explicit(seed: int, n: int, m: int, dtmc: bool = False) -> ExplicitModel:
    """A random cyclic MDP (or DTMC) with labels goal/safe and two reward structures."""
    mdp, *_ = random_mdp(seed, n, m, 0.9)
    rng = np.random.default_rng(seed)
    if dtmc:
        mdp = mdp.chain(mdp.row_start[:-1])
    labels = {"goal": rng.random(n) < 0.25, "safe": rng.random(n) < 0.7}
    labels["goal"][rng.integers(n)] = True     # a label no state holds cannot be written in
    labels["safe"][rng.integers(n)] = True     # DRN (Storm would not know it)
    mdp = MDP(row_start=mdp.row_start, row_action=mdp.row_action, indptr=mdp.indptr,
              indices=mdp.indices, data=mdp.data, entry_reward=mdp.entry_reward, gamma=1.0,
              initial=int(rng.integers(n)), labels=labels, action_names=("a", "b", "c", "d"))
    # above 0: Rmin until a target on a cyclic MDP needs it (and Storm's answer is then sure)
    rewards = {"r": RewardStructure(choice=np.round(rng.random(mdp.n_rows) * 3, 3) + 0.01),
               "s": RewardStructure(state=np.round(rng.random(n), 3) + 0.01)}
    return ExplicitModel(mdp=mdp, rewards=rewards, kind="dtmc" if dtmc else "mdp")


CYCLIC_QUERIES = ['Pmax=? [F "goal"]', 'Pmin=? [F "goal"]', 'Pmax=? ["safe" U "goal"]',
                  'Pmin=? ["safe" U<=4 "goal"]', 'Pmax=? [G "safe"]', 'Pmin=? [X "goal"]',
                  'R{"r"}max=? [C<=6]', 'R{"s"}min=? [C<=6]', 'R{"r"}max=? [Cdiscount=0.9]',
                  'R{"s"}min=? [Cdiscount=0.8]', 'R{"r"}max=? [F "goal"]', 'R{"r"}min=? [F "goal"]',
                  'R{"s"}min=? [F "goal" | !"safe"]', 'R{"s"}max=? [F "goal" | !"safe"]']


@pytest.mark.oracle("stormpy")
@settings(max_examples=12)
@given(st.integers(0, 10**6), st.integers(2, 12), st.integers(1, 4))
def test_random_cyclic_mdps_against_storm(tmp_path_factory, seed, n, m):
    agree(random_explicit(seed, n, m), CYCLIC_QUERIES, tmp_path_factory.mktemp("c"))


@pytest.mark.oracle("stormpy")
@settings(max_examples=8)
@given(st.integers(0, 10**6), st.integers(2, 12))
def test_random_dtmcs_against_storm(tmp_path_factory, seed, n):
    queries = [q.replace("max", "").replace("min", "") for q in CYCLIC_QUERIES]
    queries += ['R{"r"}=? [F "goal"]', 'R{"s"}=? [F "goal" | !"safe"]']
    agree(random_explicit(seed, n, 3, dtmc=True), queries, tmp_path_factory.mktemp("c"))


def random_acyclic(seed: int, n: int, m: int) -> ExplicitModel:
    """A random MDP whose only cycles are absorbing states (the last two), each with
    self-loops of their own rewards: a bound past the depth must still count them."""
    rng = np.random.default_rng(seed)
    P = np.zeros((n, m, n))
    for s in range(n - 2):
        P[s] = rng.random((m, n)) * (rng.random((m, n)) < 0.6) * (np.arange(n) > s)
        P[s, :, s + 1] += 0.1
        P[s] /= P[s].sum(axis=1, keepdims=True)
    P[n - 2:, :, :] = 0
    P[n - 2, :, n - 2] = P[n - 1, :, n - 1] = 1
    available = rng.random((n, m)) < 0.7
    available[:, 0] = True
    base = MDP.from_dense(P, np.zeros((n, m)), 1.0, available=available)
    labels = {"goal": np.arange(n) == n - 1, "safe": rng.random(n) < 0.8}
    labels["safe"][0] = True
    mdp = MDP(row_start=base.row_start, row_action=base.row_action, indptr=base.indptr,
              indices=base.indices, data=base.data, entry_reward=base.entry_reward, gamma=1.0,
              initial=0, labels=labels, action_names=tuple("abcd"[:m]))
    rewards = {"r": RewardStructure(choice=np.round(rng.random(mdp.n_rows) * 3, 3))}
    return ExplicitModel(mdp=mdp, rewards=rewards, kind="mdp")


@pytest.mark.oracle("stormpy")
@settings(max_examples=8)
@given(st.integers(0, 10**6), st.integers(3, 10), st.integers(1, 3))
def test_bounds_past_the_depth_against_storm(tmp_path_factory, seed, n, m):
    """A bound of at least n steps is cut to the model's depth (exactly: the self-loop
    rewards after it are added in closed form); Storm iterates every step."""
    model = random_acyclic(seed, n, m)
    k = n + 3
    queries = [f'Pmax=? [F<={k} "goal"]', f'Pmin=? ["safe" U<={k} "goal"]',
               f'R{{"r"}}max=? [C<={k}]', f'R{{"r"}}min=? [C<={k}]']
    agree(model, queries, tmp_path_factory.mktemp("d"))
    cut = check(model, parse_property(queries[2]))      # cut to the depth: fewer steps than k
    assert cut.algorithm == "backward-induction" and cut.iterations < k
    huge = check(model, parse_property('Pmax=? [F<=1000000000000 "goal"]')).value
    assert huge == check(model, parse_property(queries[0])).value


def test_a_bound_too_long_for_memory_is_refused(capsys):
    """On a cyclic model no shorter bound is equivalent; its step-by-step strategy would not
    fit, so the property is refused before any work, naming its column."""
    assert main(["check", "--form", "stationary", 'Pmax=? [F<=99999999999 "stopped"]']) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "column 1" in err and "GiB" in err


def test_a_bound_answers_true_or_false():
    explicit = explicit_model(load_model(BUNDLED))
    p_min = check(explicit, parse_property('Pmin=? [F "stopped"]')).value
    assert check(explicit, parse_property(f'Pmin<={p_min + 1e-9} [F "stopped"]')).holds is True
    assert check(explicit, parse_property(f'Pmin<{p_min - 1e-9} [F "stopped"]')).holds is False


def test_strategies_give_the_evaluations_numbers(capsys):
    model = load_model(BUNDLED)
    aug = compile_episodic(model, "R1")
    want = {"optimal": solve_exact(model, "R1").evaluation,
            "random": evaluate(aug, uniform_random(aug)),
            "clinician-rule": evaluate(aug, strategy_rows(aug, model.clinician))}
    for name, ev in want.items():
        assert main(["check", "--policy", name, "--json", 'P=? [F "stopped"]',
                     'R{"rounds"}=? [F "stopped" | "ended"]', 'R{"R1"}=? [Cdiscount=0.95]']) == 0
        import json
        values = [r["value"] for r in json.loads(capsys.readouterr().out)["results"]]
        assert values == pytest.approx([ev.p_stop, ev.expected_rounds, ev.value], abs=1e-9)


@pytest.mark.parametrize("argv, needle", [
    (['P=? [F "stopped"]'], "column 1: 'P=? [F \"stopped\"]': the model has choices"),
    (['Pmax=? [F "stoped"]'], "column 11: 'Pmax=? [F \"stoped\"]': no label 'stoped'"),
    (['R{"R9"}max=? [C<=5]'], "no reward structure 'R9'"),
    (['Pmax=? [F "stopped"]', 'Pmax=? [F &]'], "column 11"),
    ([], "--properties"),
    (["--policy", "greedy", 'P=? [F "stopped"]'], "--policy: greedy: is neither a strategy"),
])
def test_check_errors_are_one_line(capsys, argv, needle):
    assert main(["check", *argv]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and needle in err, err


def test_properties_from_a_file(tmp_path, capsys):
    props = tmp_path / "props.txt"
    props.write_text('// the bounds of stopping\nPmax=? [F "stopped"]\nPmin=? [F "stopped"]\n')
    assert main(["check", "--file", str(props)]) == 0
    out = capsys.readouterr().out
    bounds = solve_exact(load_model(BUNDLED), "R1").bounds
    assert f"{bounds.p_max:.10g}" in out and f"{bounds.p_min:.10g}" in out


def test_a_strategy_file_round_trips_through_solve_and_check(tmp_path, capsys):
    import json
    model = load_model(BUNDLED)
    for form in ("episodic", "stationary"):
        path = tmp_path / f"{form}.json"
        assert main(["solve", "--exact", "--form", form, "--policy-out", str(path),
                     "--quiet"]) == 0
        capsys.readouterr()
        assert main(["check", "--policy", str(path), "--json", 'P=? [F "stopped"]',
                     'R{"R1"}=? [Cdiscount=0.95]']) == 0
        values = [r["value"] for r in json.loads(capsys.readouterr().out)["results"]]
        aug = compile_episodic(model, "R1")
        if form == "episodic":
            ev = solve_exact(model, "R1").evaluation
        else:
            stationary = solve_exact(model, "R1", "stationary")
            table = np.array([[model.actions.index(stationary.action_at(s, k)) for k in (0, 1)]
                              for s in range(model.n_states)])
            ev = evaluate(aug, strategy_rows(aug, table))
        assert values == pytest.approx([ev.p_stop, ev.value], abs=1e-9)


@pytest.mark.parametrize("edit, needle", [
    (lambda d: d["policy"]["NR-Neu-No"].update({"0": "fly"}), "policy.NR-Neu-No.0: 'fly' is not"),
    (lambda d: d["policy"].pop("RR-Pos-Yes"), "policy.RR-Pos-Yes: missing"),
    (lambda d: d["policy"].update({"XX-Neu-No": {}}), "policy.XX-Neu-No: is not a PwD state"),
    (lambda d: d.update({"kind": "weekly"}), "kind: must be"),
    (lambda d: d.update({"format": "other"}), "format: is not an rtplan strategy file"),
])
def test_malformed_strategy_files(tmp_path, capsys, edit, needle):
    import json
    path = tmp_path / "s.json"
    assert main(["solve", "--exact", "--form", "stationary", "--policy-out", str(path),
                 "--quiet"]) == 0
    capsys.readouterr()
    data = json.loads(path.read_text())
    edit(data)
    path.write_text(json.dumps(data))
    assert main(["check", "--policy", str(path), 'P=? [F "stopped"]']) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and needle in err, err
    path.write_text("{not json")
    assert main(["check", "--policy", str(path), 'P=? [F "stopped"]']) == 2
    assert "line 1, column 2: not valid JSON" in capsys.readouterr().err


@pytest.mark.parametrize("form, prop", [
    ("episodic", 'Pmax=? [F<=10 "bad"]'), ("episodic", 'Pmin=? [F "stopped"]'),
    ("episodic", 'Pmax=? ["relevant" U<=6 "stopped"]'), ("episodic", 'R{"bad"}min=? [C<=50]'),
    ("episodic", 'R{"R2"}max=? [Cdiscount=0.95]'), ("stationary", 'Pmax=? [F "stopped"]'),
    ("stationary", 'R{"R1"}max=? [Cdiscount=0.9]'),
])
def test_the_strategy_check_writes_attains_the_value(tmp_path, capsys, form, prop):
    """Step-bounded properties included: their optimal strategy is time-dependent (Storm gives
    none for them, its issue #23)."""
    import json
    path = tmp_path / "s.json"
    assert main(["check", "--form", form, "--json", "--policy-out", str(path), prop]) == 0
    best = json.loads(capsys.readouterr().out)["results"][0]["value"]
    plain = prop.replace("max=?", "=?").replace("min=?", "=?")
    assert main(["check", "--form", form, "--json", "--policy", str(path), plain]) == 0
    again = json.loads(capsys.readouterr().out)["results"][0]["value"]
    assert again == pytest.approx(best, abs=1e-9)


KERNEL_QUERIES = PWD_QUERIES + ['Pmin=? [G<=2 "relevant"]', 'R{"R1"}max=? [Cdiscount=0.9]',
                                'R{"R2"}min=? [C<=3]', 'R{"rr"}max=? [F "stopped"]',
                                'R{"rr"}min=? [F "ended" | "bad"]', 'Pmin<=0.5 [F "stopped"]']


@settings(max_examples=10)
@given(st.integers(0, 10**6), st.sampled_from([(3, 1, 1), (6, 2, 2), (8, 3, 1), (5, 2, 3)]),
       st.sampled_from([None, "optimal", "random", "clinician-rule"]))
def test_the_kernel_checker_is_the_unrolled_one(seed, episode, strategy):
    """What `rtplan check` computes on the round kernel equals the check of the unrolled MDP
    (which Storm reads and agrees with), for every property form and under strategies."""
    from rtplan.checking.kernel import check_kernel, kernel_model
    from rtplan.strategies.named import kernel_strategy, strategy_on_explicit
    model = random_pwd_model(seed, *episode)
    explicit, kernel = explicit_model(model), kernel_model(model)
    on_explicit = on_kernel = None
    queries = KERNEL_QUERIES
    if strategy is not None:
        on_explicit = strategy_on_explicit(kernel.aug, explicit, strategy)
        on_kernel = kernel_strategy(kernel.aug, strategy)
        queries = [q.replace("max=?", "=?").replace("min=?", "=?") for q in queries
                   if "<=0.5" not in q]
    for q in queries:
        a = check(explicit, parse_property(q), on_explicit)
        b = check_kernel(kernel, parse_property(q), on_kernel)
        assert b.value == pytest.approx(a.value, rel=1e-12, abs=1e-12), q
        assert a.holds == b.holds


@pytest.mark.oracle("stormpy")
@pytest.mark.parametrize("seed", range(3))
def test_multi_objective_queries_against_storm(tmp_path, capsys, seed):
    """`rtplan check 'multi(...)'`: numerical queries (either direction, either side of the
    bound) equal Storm's within its multi-objective precision; achievability agrees away from
    the front; a Pareto query gives the exact front's vertices."""
    import json

    import stormpy

    from rtplan.mdp.constrained import occupancy_lp, pareto_front
    from rtplan.model.writer import to_explicit_toml
    model = random_pwd_model(seed, max_rounds=6, max_triggers=2, choice_after=2)
    aug = compile_episodic(model, "R1")
    file = tmp_path / "m.toml"
    file.write_text(to_explicit_toml(model))
    path = tmp_path / "m.drn"
    path.write_text(write_drn(explicit_model(model, reward_set="R1")))
    built = stormpy.build_model_from_drn(str(path))
    low, high = solve_exact(model, "R1").bounds.p_min, solve_exact(model, "R1").bounds.p_max
    mid = low + 0.5 * (high - low)
    T = aug.horizon
    rr, bad, stop = aug.row_measures["good"], aug.row_measures["bad"], aug.stop_step
    # each query, and the same problem as the occupancy LP: (reward, cost, budget, sign)
    queries = {f'multi(R{{"R1"}}max=? [C<={T}], P<={mid!r} [F "stopped"])':
               (aug.mdp.reward, stop, mid, 1.0),
               f'multi(Pmin=? [F "stopped"], R{{"rr"}}>=0.5 [C<={T}])': (-stop, -rr, -0.5, -1.0),
               f'multi(R{{"bad"}}max=? [C<={T}], P>={mid!r} [F "stopped"])':
               (bad, -stop, -mid, 1.0)}
    for q, (reward, cost, budget, sign) in queries.items():
        assert main(["check", "--model", str(file), q, "--json"]) == 0
        ours = json.loads(capsys.readouterr().out)["results"][0]
        exact = occupancy_lp(aug.finite, reward, cost, budget, gamma=1.0)
        if ours["value"] is None:          # infeasible: so says the LP
            assert exact is None and not ours["holds"]
            continue
        assert ours["value"] == pytest.approx(sign * exact[0], rel=1e-6, abs=1e-7), q
        # Storm's multi-objective answers are within its precision (1e-4) of the optimum
        theirs = stormpy.model_checking(built, stormpy.parse_properties(q)[0])
        assert ours["value"] == pytest.approx(theirs.get_value(built.initial_states[0]),
                                              rel=1e-3, abs=1e-4), q
    # achievability: a bound just below the numerical optimum holds, one above does not
    assert main(["check", "--model", str(file), next(iter(queries)), "--json"]) == 0
    best = json.loads(capsys.readouterr().out)["results"][0]["value"]
    for offset, expected in ((-1e-3, True), (1e-3, False)):
        q = f'multi(R{{"R1"}}>={best + offset!r} [C<={T}], P<={mid!r} [F "stopped"])'
        assert main(["check", "--model", str(file), q, "--json"]) == 0
        assert json.loads(capsys.readouterr().out)["results"][0]["holds"] is expected
    q = f'multi(R{{"R1"}}max=? [C<={T}], Pmin=? [F "stopped"])'
    assert main(["check", "--model", str(file), q, "--json"]) == 0
    points = json.loads(capsys.readouterr().out)["results"][0]["points"]
    front = pareto_front(aug.finite, aug.mdp.reward, aug.stop_step, gamma=1.0)
    assert np.array(points) == pytest.approx(np.array([[v.reward, v.cost] for v in front]),
                                             abs=1e-9)


@pytest.mark.parametrize("text, column, fault", [
    ('multi(Pmax=? [F "stopped"])', 27, "unexpected ')'"),
    ('multi(P<=0.3 [F "stopped"], R{"R1"}max=? [C<=50])', 29, "put the objective asked"),
    ('multi(R{"R1"}max=? [C<=5], P<=0.3 [F "stopped"])', 7, "whole session"),
    ('multi(P=? [F "stopped"], P<=0.3 [F "ended"])', 7, "write Pmax"),
    ('multi(Pmax=? [F "bad"], P<=0.3 [F "stopped"])', 7, "absorbing"),
])
def test_multi_objective_faults(capsys, text, column, fault):
    assert main(["check", text]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and f"column {column}" in err and fault in err, err


def test_a_step_bound_beyond_memory_is_refused_with_its_estimate():
    """A float and a 32-bit row per step and state: the estimate is the table's size, and
    the same bound within that memory is answered."""
    from rtplan.mdp.props.check import Numerics
    mdp = random_mdp(3, 30, 2, 0.9)[0]
    model = ExplicitModel(mdp=mdp, rewards={"r": RewardStructure(state=np.ones(mdp.n_states),
                                                                 choice=None)})
    steps = 999
    need = (8 + 4) * (steps + 1) * mdp.n_states
    query = parse_property(f'R{{"r"}}max=? [I={steps}]')
    with pytest.raises(ModelError, match=f"needs about {need / 2**30:.1f} GiB"):
        check(model, query, numerics=Numerics(memory=need - 1))
    # every row sums to 1 (up to rounding): the reward of 1 is still earned after 999 steps
    found = check(model, query, numerics=Numerics(memory=need))
    assert found.value == pytest.approx(1.0, abs=1e-12)
