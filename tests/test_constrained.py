"""Constrained planning: the Lagrangian search against the occupancy LP on random models and
against Storm's multi-objective query on the bundled model; infeasible bounds; the CLI."""

import json

import numpy as np
import pytest
from helpers import BUNDLED, random_pwd_model
from hypothesis import example, given, settings
from hypothesis import strategies as st

from rtplan import compile_episodic, load_model
from rtplan.cli.main import main
from rtplan.mdp.constrained import lagrangian, occupancy_lp
from rtplan.mdp.horizon import FiniteHorizon
from rtplan.mdp.io.drn import write_drn
from rtplan.pwd.evaluate import stop_bounds
from rtplan.pwd.exported import explicit_model


@settings(max_examples=8)
@given(st.integers(0, 10**6), st.floats(0.05, 0.95), st.sampled_from([0.9, 1.0]))
def test_lagrangian_equals_the_occupancy_lp(seed, share, gamma):
    model = random_pwd_model(seed, max_rounds=5, max_triggers=2, choice_after=2)
    aug = compile_episodic(model, "R1")
    mdp, T = aug.mdp, aug.horizon
    cost = aug.stop_step
    free = lagrangian(FiniteHorizon(mdp, T), mdp.reward, cost, np.inf, gamma=gamma)
    low = stop_bounds(aug).p_min
    budget = low + share * (free.cost - low)          # between the cheapest and the free optimum
    ours = lagrangian(FiniteHorizon(mdp, T), mdp.reward, cost, budget, gamma=gamma)
    lp = occupancy_lp(FiniteHorizon(mdp, T), mdp.reward, cost, budget, gamma=gamma)
    assert ours.feasible and lp is not None
    assert ours.value == pytest.approx(lp[0], abs=1e-6)
    assert ours.min_cost == pytest.approx(low, abs=1e-12)
    # the answer, re-evaluated exactly, meets the budget and has the value it claims
    h = FiniteHorizon(mdp, T)
    again = [(h.evaluate(s.rows, mdp.reward, gamma)[0, mdp.initial],
              h.evaluate(s.rows, cost, 1.0)[0, mdp.initial]) for s in ours.strategies]
    assert sum(w * c for w, (_, c) in zip(ours.weights, again)) <= budget + 1e-12
    assert sum(w * r for w, (r, _) in zip(ours.weights, again)) == \
        pytest.approx(ours.value, abs=1e-12)
    assert ours.value <= free.value + 1e-12


def test_an_infeasible_bound_says_so_with_the_least_attainable():
    aug = compile_episodic(load_model(BUNDLED), "R1")
    low = stop_bounds(aug).p_min
    result = lagrangian(aug.finite, aug.mdp.reward, aug.stop_step, low - 1e-3)
    assert not result.feasible and result.min_cost == pytest.approx(low, abs=1e-12)


@pytest.mark.oracle("stormpy")
def test_against_storms_multi_objective_query(tmp_path):
    import stormpy
    model = load_model(BUNDLED)
    aug = compile_episodic(model, "R1")
    path = tmp_path / "m.drn"
    path.write_text(write_drn(explicit_model(model, reward_set="R1")))
    built = stormpy.build_model_from_drn(str(path))
    for budget in (0.345, 0.36):
        q = f'multi(R{{"R1"}}max=? [C<={aug.horizon}], P<={budget} [F "stopped"])'
        result = stormpy.model_checking(built, stormpy.parse_properties(q)[0])
        theirs = result.get_value(built.initial_states[0])
        ours = lagrangian(aug.finite, aug.mdp.reward, aug.stop_step, budget,
                          gamma=1.0)
        assert ours.value == pytest.approx(theirs, rel=1e-6)


def test_the_cli(capsys):
    from rtplan.pwd.exact import solve_exact
    free = solve_exact(load_model(BUNDLED), "R1")
    assert main(["solve", "--exact", "--constraint", 'P<=0.36 [F "stopped"]', "--json"]) == 0
    r = json.loads(capsys.readouterr().out)
    assert r["feasible"] and r["constrained"] == pytest.approx(0.36, abs=1e-12)
    assert sum(s["weight"] for s in r["strategies"]) == pytest.approx(1.0)
    assert len(r["strategies"]) == 2 and r["value"] < free.value    # the bound binds
    assert main(["solve", "--exact", "--constraint", 'P<=0.2 [F "stopped"]', "--json"]) == 0
    r = json.loads(capsys.readouterr().out)
    assert not r["feasible"] and r["min_constrained"] == pytest.approx(free.bounds.p_min,
                                                                       abs=1e-12)
    for bad, needle in [('P<=0.3 [F "bad"]', "absorbing states"),
                        ('P>=0.3 [F "stopped"]', "bound from above"),
                        ('R{"bad"}<=3 [C<=10]', "k >= 50"), ('P<=0.3 [F "x', "column")]:
        assert main(["solve", "--exact", "--constraint", bad]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and needle in err, err


def test_a_bound_that_does_not_bind_gives_the_optimum_state_by_state(capsys):
    """The printed strategy is what the strategy does in each state the first time a session
    can be there: with a bound above the optimum's P(stop), the unconstrained optimum's table
    (solve --exact), in every state, not only at the start."""
    from rtplan.pwd.exact import solve_exact
    free = solve_exact(load_model(BUNDLED), "R1")
    assert main(["solve", "--exact", "--constraint", 'P<=0.99 [F "stopped"]', "--json"]) == 0
    r = json.loads(capsys.readouterr().out)
    (only,) = r["strategies"]
    at_k, table = free.decision_k(), free.strategy()
    assert only["policy"] == {s: table[s][at_k[s]] for s in table}


@settings(max_examples=6)
@given(st.integers(0, 10**6))
def test_the_front_is_concave_and_equals_the_lp_between_its_vertices(seed):
    from rtplan.mdp.constrained import pareto_front
    model = random_pwd_model(seed, max_rounds=5, max_triggers=2, choice_after=2)
    aug = compile_episodic(model, "R1")
    mdp, T = aug.mdp, aug.horizon
    vertices = pareto_front(FiniteHorizon(mdp, T), mdp.reward, aug.stop_step)
    x = np.array([v.cost for v in vertices])
    y = np.array([v.reward for v in vertices])
    assert np.all(np.diff(x) > 0) and np.all(np.diff(y) >= -1e-12)
    slopes = np.diff(y) / np.diff(x)
    assert np.all(np.diff(slopes) <= 1e-9 * np.maximum(1, np.abs(slopes[1:])))   # concave
    rng = np.random.default_rng(seed)
    for budget in rng.uniform(x[0], x[-1], size=3):
        lp = occupancy_lp(FiniteHorizon(mdp, T), mdp.reward, aug.stop_step, budget)
        assert np.interp(budget, x, y) == pytest.approx(lp[0], abs=1e-6)


def test_the_pareto_command(tmp_path, capsys):
    out = tmp_path / "front"
    assert main(["pareto", "--out", str(out), "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert sorted(p.name for p in out.iterdir()) == ["pareto.csv", "pareto.json", "pareto.png"]
    x = [v["x"] for v in d["vertices"]]
    y = [v["y"] for v in d["vertices"]]
    from rtplan.pwd.exact import solve_exact
    free = solve_exact(load_model(BUNDLED), "R1")
    # from the cheapest strategy (P_min) to the unconstrained optimum
    assert x == sorted(x) and x[0] == pytest.approx(free.bounds.p_min, abs=1e-12)
    assert (x[-1], y[-1]) == pytest.approx((free.evaluation.p_stop, free.value), abs=1e-9)
    # every marked strategy lies on or below the front
    for name, m in d["markers"].items():
        if x[0] <= m["x"] <= x[-1]:
            assert m["y"] <= np.interp(m["x"], x, y) + 1e-9, name
    assert len((out / "pareto.csv").read_text().splitlines()) == len(x) + 1


@pytest.mark.oracle("stormpy")
@settings(max_examples=4)
@given(st.integers(0, 10**6))
@example(415095)            # Storm's Pareto ends miss its own single-objective optimum here
def test_storms_pareto_bounds_sandwich_the_exact_front(tmp_path_factory, seed):
    """Storm's Pareto query brackets the front: its under-approximation (achievable points)
    may not beat the exact front, and the exact vertices must lie inside its
    over-approximation. The front's ends are single-objective optima, checked against
    Storm's single-objective queries (its Pareto ends are only within its precision)."""
    import stormpy

    from rtplan.mdp.constrained import pareto_front
    model = random_pwd_model(seed, max_rounds=4, max_triggers=2, choice_after=2)
    aug = compile_episodic(model, "R1")
    path = tmp_path_factory.mktemp("p") / "m.drn"
    path.write_text(write_drn(explicit_model(model, reward_set="R1")))
    built = stormpy.build_model_from_drn(str(path))
    initial = built.initial_states[0]

    def storm(query):
        return stormpy.model_checking(built, stormpy.parse_properties(query)[0])

    reward, stop = f'R{{"R1"}}max=? [C<={aug.horizon}]', 'Pmin=? [F "stopped"]'
    result = storm(f"multi({reward}, {stop})")
    front = pareto_front(aug.finite, aug.mdp.reward, aug.stop_step, gamma=1.0)
    x = np.array([v.cost for v in front])
    y = np.array([v.reward for v in front])
    assert y[-1] == pytest.approx(storm(reward).get_value(initial), rel=1e-9, abs=1e-12)
    assert x[0] == pytest.approx(storm(stop).get_value(initial), rel=1e-9, abs=1e-12)

    under = np.array(result.get_under_approximation().vertices)        # (reward, P(stop))
    inside = (under[:, 1] >= x[0] - 1e-9) & (under[:, 1] <= x[-1] + 1e-9)
    assert inside.any()
    assert np.all(under[inside, 0] <= np.interp(under[inside, 1], x, y) + 1e-9)
    ours = np.column_stack([y, x])
    for halfspace in result.get_over_approximation().halfspaces:
        assert np.all(ours @ np.array(halfspace.normal_vector) <= halfspace.offset + 1e-9)


@pytest.mark.parametrize("seed", range(5))
def test_structured_scalarised_pass_equals_the_generic_one(seed):
    """rtplan.pwd.batch's pass over the laid-out kernel chooses what the generic CSR pass chooses
    (ties included) and gives the same values, for every cost the constraints use."""
    from rtplan.mdp.constrained import pareto_front
    from rtplan.pwd.batch import scalarised_solver
    rng = np.random.default_rng(seed)
    model = random_pwd_model(seed, max_rounds=int(rng.integers(3, 12)),
                             max_triggers=int(rng.integers(1, 4)),
                             choice_after=int(rng.integers(1, 4)), sparsity=0.4)
    aug = compile_episodic(model, "R1")
    mdp, T = aug.mdp, aug.horizon
    for cost in (aug.stop_step, aug.row_measures["bad"], (mdp.row_action >= 0) * 1.0):
        gamma = [0.9, 1.0][seed % 2]
        ours = scalarised_solver(aug, mdp.reward, cost, gamma)
        generic = FiniteHorizon(mdp, T).scalarised(mdp.reward, cost, gamma)
        for lam in (None, 0.0, 0.5, 7.0, 1e3):
            a, b = ours(lam), generic(lam)
            assert a.reward == pytest.approx(b.reward, rel=1e-12, abs=1e-10)
            assert a.cost == pytest.approx(b.cost, rel=1e-12, abs=1e-12)
            assert (a.rows[aug.layers[:T]] == b.rows[aug.layers[:T]]).all()
        fast = pareto_front(FiniteHorizon(mdp, T), mdp.reward, cost, gamma=gamma, best=ours)
        slow = pareto_front(FiniteHorizon(mdp, T), mdp.reward, cost, gamma=gamma, threads=1)
        assert [v.cost for v in fast] == pytest.approx([v.cost for v in slow], abs=1e-10)


@pytest.mark.parametrize("seed", range(4))
def test_a_strategys_multiplier_range_is_where_it_is_optimal(seed):
    """Each pass reports the multipliers for which its strategy stays optimal (which lets
    the front skip the backward induction that proves an edge): at multipliers inside that
    range, a fresh solve does no better; the two passes report the same range."""
    from rtplan.pwd.batch import scalarised_solver
    rng = np.random.default_rng(seed)
    model = random_pwd_model(seed, max_rounds=int(rng.integers(3, 10)), max_triggers=2,
                             choice_after=2, sparsity=0.4)
    aug = compile_episodic(model, "R1")
    mdp, T = aug.mdp, aug.horizon
    gamma = [0.9, 1.0][seed % 2]
    ours = scalarised_solver(aug, mdp.reward, aug.stop_step, gamma)
    generic = FiniteHorizon(mdp, T).scalarised(mdp.reward, aug.stop_step, gamma)
    inside = 0
    for lam in (None, *rng.uniform(0, 60, 8)):
        found = ours(lam)
        lo, hi = found.multipliers
        assert generic(lam).multipliers == pytest.approx((lo, hi), rel=1e-9, abs=1e-9)
        if not lo <= hi:
            continue
        for probe in np.linspace(max(lo, 0.0), min(hi, max(lo, 0.0) + 100.0), 4):
            opt = ours(float(probe))
            line = opt.reward - probe * opt.cost
            assert found.reward - probe * found.cost >= line - 1e-9 * max(1.0, abs(line))
            inside += 1
    assert inside > 0
