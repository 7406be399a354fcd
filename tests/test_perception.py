"""Noisy perception: the [perception] section, the product chain of true and perceived states
(exact, against perfect perception and against a simulator written from the semantics), and
the bounds on the best strategy acting on perceptions (against brute force over beliefs)."""

import dataclasses
import json

import numpy as np
import pytest
from helpers import BUNDLED, random_factor_model_text, random_kinds_model_text, random_pwd_model

from rtplan import ModelError, load_model
from rtplan.cli.main import main
from rtplan.mdp.beliefs import belief_bounds
from rtplan.mdp.horizon import FiniteHorizon
from rtplan.mdp.pomdp import FinitePOMDP, evaluate_controller, improved_positions
from rtplan.model import to_explicit_toml
from rtplan.model.perception import Perception, accuracy_matrix, per_factor
from rtplan.perception.product import perceived_session
from rtplan.perception.report import observed_pomdp
from rtplan.pwd.evaluate import evaluate
from rtplan.strategies.rows import strategy_rows

NUMBERS = ("value", "value_undiscounted", "p_stop", "expected_rounds", "expected_good")


def base_space(model):
    return model.factor_space


def random_perception(model, rng, diagonal=3.0) -> Perception:
    """Per factor, rows drawn around the true level (some factors exact)."""
    matrices = {}
    for f in base_space(model).factors:
        if rng.random() < 0.25:
            continue
        L = len(f.levels)
        matrices[f.name] = rng.dirichlet(np.ones(L) + diagonal * np.eye(L)[0], size=L)
        matrices[f.name] = np.array([np.roll(r, i) for i, r in enumerate(matrices[f.name])])
    try:
        return per_factor(base_space(model), matrices)
    except ValueError:          # a listed subset the errors lead out of: a matrix over states
        S = base_space(model).n_states
        rows = rng.dirichlet(np.ones(S), size=S) + diagonal * np.eye(S)
        return Perception(matrix=rows / rows.sum(axis=1, keepdims=True), factors={})


def models(tmp_path):
    """The bundled model shortened, random models of the paper's shape and of random shapes,
    and a model with trigger kinds."""
    bundled = load_model(BUNDLED)
    yield dataclasses.replace(bundled, episode=dataclasses.replace(
        bundled.episode, max_rounds=6, max_triggers=2))
    yield random_pwd_model(3, max_rounds=5, max_triggers=2)
    for seed in (11, 12):
        path = tmp_path / f"shape-{seed}.toml"
        path.write_text(random_factor_model_text(seed, max_states=10, max_rounds=5))
        yield load_model(path)
    path = tmp_path / "kinds.toml"
    path.write_text(random_kinds_model_text(4, 2, "drawn", max_states=6, max_rounds=5))
    yield load_model(path)


# -- the model file ------------------------------------------------------------------------

SECTION = """
[perception]
emotion = 0.8
confusion = [[0.9, 0.1], [0.25, 0.75]]
relevance = {NR = [0.9, 0.1, 0.0], IR = [0.1, 0.8, 0.1], RR = [0.0, 0.1, 0.9]}
"""


def test_the_section_reads_accuracies_matrices_and_named_rows(tmp_path):
    path = tmp_path / "m.toml"
    path.write_text(BUNDLED.read_text() + SECTION)
    model = load_model(path)
    p = model.perception
    assert p.factors["emotion"] == pytest.approx(accuracy_matrix(3, 0.8))
    assert p.factors["emotion"][0] == pytest.approx([0.8, 0.1, 0.1])
    assert p.factors["confusion"] == pytest.approx(np.array([[0.9, 0.1], [0.25, 0.75]]))
    s, o = model.state_index("IR-Neg-Yes"), model.state_index("RR-Neu-No")
    assert p.matrix[s, o] == pytest.approx(0.1 * 0.1 * 0.25)
    assert p.matrix.sum(axis=1) == pytest.approx(np.ones(18))
    again = tmp_path / "again.toml"
    again.write_text(to_explicit_toml(model))
    assert np.array_equal(load_model(again).perception.matrix, p.matrix)


@pytest.mark.parametrize("section, entry, needle", [
    ("emotion = [[0.9, 0.2, 0.0], [0, 1, 0], [0, 0, 1]]", "perception.emotion[0]", "sum to"),
    ("mood = 0.8", "perception.mood", "unknown key"),
    ("emotion = {Neg = [1, 0, 0], Neu = [0, 1, 0], Happy = [0, 0, 1]}",
     "perception.emotion.Happy", "unknown key"),
    ("emotion = 1.2", "perception.emotion", "[0, 1]"),
    ("confusion = [[1, 0]]", "perception.confusion", "1 rows, expected 2"),
    ("emotion = \"high\"", "perception.emotion", "an accuracy"),
    ("emotion = 0.8\n[perception.states]\nNR-Neu-No = [1.0]", "perception.emotion", "not both"),
])
def test_bad_perception_is_one_line_naming_the_entry(tmp_path, capsys, section, entry, needle):
    path = tmp_path / "m.toml"
    path.write_text(BUNDLED.read_text() + "\n[perception]\n" + section + "\n")
    with pytest.raises(ModelError) as got:
        load_model(path)
    assert got.value.entry == entry and needle in str(got.value)
    code = main(["perception", "--model", str(path), "--no-bounds"])
    out, err = capsys.readouterr()
    assert code == 2 and out == "" and len(err.strip().splitlines()) == 1
    assert str(path) in err and entry in err


def test_a_kinds_model_refuses_an_error_on_the_trigger(tmp_path):
    path = tmp_path / "k.toml"
    path.write_text(random_kinds_model_text(4, 2, "drawn", max_states=6)
                    + "\n[perception]\ntrigger = 0.9\n")
    with pytest.raises(ModelError, match="known to the robot"):
        load_model(path)


@pytest.mark.parametrize("value, needle", [("mood=0.8", "a factor of the model"),
                                           ("emotion=1.5", "[0, 1]"),
                                           ("emotion", "FACTOR=A")])
def test_bad_accuracy_options_are_one_line(capsys, value, needle):
    code = main(["perception", "--accuracy", value, "--no-bounds"])
    out, err = capsys.readouterr()
    assert code == 2 and out == "" and len(err.strip().splitlines()) == 1 and needle in err


# -- the product chain ---------------------------------------------------------------------

def test_perfect_perception_gives_todays_numbers_bit_for_bit(tmp_path):
    for model in models(tmp_path):
        session = perceived_session(model)
        seen = session.seen
        rows = seen.finite.optimum().policy
        plain, product = evaluate(seen, rows), evaluate(session.product,
                                                        session.product_rows(rows))
        for name in NUMBERS:
            assert getattr(product, name) == getattr(plain, name), (model.name, name)
        assert session.product.finite.optimum().values[0, session.product.mdp.initial] == \
            seen.finite.optimum().values[0, seen.mdp.initial]


@pytest.mark.parametrize("off", [1e-9, 1e-12])
def test_near_identity_perception_moves_the_numbers_by_the_error_mass(tmp_path, off):
    """The product chain is built (no shortcut for the identity), and its numbers move from
    perfect perception's by at most what the misperceived mass can change: with ``off`` the
    probability of each wrong state, a session misperceives with probability at most T (S-1)
    off, and a return moves by at most 2 T max|R| then; at 1e-12 that is below 1e-8."""
    for model in models(tmp_path):
        S = base_space(model).n_states
        near = (1 - off * (S - 1)) * np.eye(S) + off * (1 - np.eye(S))
        session = perceived_session(model, Perception(matrix=near, factors={}))
        seen = session.seen
        assert session.product is not seen
        assert session.product.mdp.indices.size > seen.mdp.indices.size * S / 2
        rows = seen.finite.optimum().policy
        plain, product = evaluate(seen, rows), evaluate(session.product,
                                                        session.product_rows(rows))
        T = model.episode.max_rounds
        largest = max(np.abs(model.reward_table()).max(), abs(model.stop_reward))
        moved = T * (S - 1) * off
        for name, scale in (("value", 2 * T * largest), ("expected_rounds", T), ("p_stop", 1)):
            bound = moved * scale + 1e-12
            assert abs(getattr(product, name) - getattr(plain, name)) <= bound, name
            if off <= 1e-12:
                assert bound < 1e-8


def simulate_semantics(model, perception, rows_of_seen, seen, n, seed):
    """Sessions drawn from the model's tables and the perception matrix as
    docs/reference/perception.md states the semantics, independent of the product chain:
    returns and rounds per session."""
    rng = np.random.default_rng(seed)
    P, C, bad = model.transitions, perception.matrix, model.rules["bad"]
    R, A, K = model.reward_table(), model.n_actions, model.episode.choice_after
    M, T, gamma = model.episode.max_triggers, model.episode.max_rounds, model.episode.gamma
    to, to_p = model.change_distribution()
    returns, rounds = np.zeros(n), np.zeros(n)
    for i in range(n):
        s = o = model.initial
        k, m, disc = 0, 1, 1.0
        for t in range(T):
            rounds[i] += 1
            if k < K:
                a = int(seen.mdp.row_action[rows_of_seen[t, seen.state(o, k, m)]])
                s = int(rng.choice(len(P[a, s]), p=P[a, s]))
                o = int(rng.choice(len(C[s]), p=C[s]))
                returns[i] += disc * R[a, s]
                k = k + 1 if bad[o] else 0
            else:
                outcome = int(rng.choice(3, p=model.choice[s]))
                if outcome == 0:
                    returns[i] += disc * model.stop_reward
                    break
                if outcome == 1:
                    returns[i] += disc * R[A, s]
                    k = 1
                else:
                    c = int(rng.choice(to[s], p=to_p[s]))
                    returns[i] += disc * R[A, c]
                    if m == M:
                        break
                    s = o = c
                    k, m = 0, m + 1
            disc *= gamma
    return returns, rounds


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_the_product_chain_equals_simulation_of_the_semantics(tmp_path, seed):
    rng = np.random.default_rng(seed)
    model = [m for m in models(tmp_path) if m.kinds is None][seed + 1]
    perception = random_perception(model, rng)
    session = perceived_session(model, perception)
    seen = session.seen
    rows = strategy_rows(seen, model.clinician) if model.clinician is not None else \
        seen.finite.optimum().policy
    rows = np.broadcast_to(rows, (seen.horizon, seen.n_states))
    exact = evaluate(session.product, session.product_rows(rows))
    returns, rounds = simulate_semantics(model, perception, rows, seen, 3000, seed)
    for sample, value in ((returns, exact.value), (rounds, exact.expected_rounds)):
        se = sample.std(ddof=1) / np.sqrt(sample.size)
        assert abs(sample.mean() - value) <= 4 * se + 1e-12


# -- the bounds ----------------------------------------------------------------------------

def belief_tree_optimum(pomdp: FinitePOMDP) -> float:
    """The best observation-based value by enumerating every belief a history reaches."""
    fin, obs = pomdp.finite, pomdp.observation
    mdp = fin.kernel
    members, slot = pomdp.classes

    def value(t, y, b):
        if t == fin.horizon:
            return 0.0
        mem = members[y]
        on = np.flatnonzero(b > 0)
        best = -np.inf
        for j in range(int(mdp.row_start[mem[0] + 1] - mdp.row_start[mem[0]])):
            total, tau = 0.0, {}
            for c in on:
                r = mdp.row_start[mem[c]] + j
                total += b[c] * mdp.reward[r]
                for e in range(mdp.indptr[r], mdp.indptr[r + 1]):
                    x2 = mdp.indices[e]
                    tau.setdefault(obs[x2], np.zeros(members.shape[1]))[slot[x2]] += \
                        b[c] * mdp.data[e]
            for y2, v in tau.items():
                if v.sum() > 0:
                    total += mdp.gamma * v.sum() * value(t + 1, y2, v / v.sum())
            best = max(best, total)
        return best

    x0 = mdp.initial
    b0 = np.zeros(members.shape[1])
    b0[slot[x0]] = 1.0
    return value(0, obs[x0], b0)


def tiny_models(tmp_path):
    for seed in (21, 22, 23):
        path = tmp_path / f"tiny-{seed}.toml"
        path.write_text(random_factor_model_text(seed, max_states=4, max_rounds=3,
                                                 max_triggers=2))
        yield seed, load_model(path)


def test_bounds_are_ordered_and_meet_the_belief_tree_optimum(tmp_path):
    for seed, model in tiny_models(tmp_path):
        rng = np.random.default_rng(seed)
        session = perceived_session(model, random_perception(model, rng, diagonal=1.0))
        pomdp = observed_pomdp(session)
        seen = session.seen
        positions = seen.finite.optimum().policy - seen.mdp.row_start[:-1]
        naive = evaluate(session.product, session.product_rows(seen.finite.optimum().policy))
        exact = belief_tree_optimum(pomdp)
        quick = belief_bounds(pomdp, positions, gap=0.0, time_limit=0.05)
        full = belief_bounds(pomdp, positions, gap=0.0, time_limit=30.0)
        for b in (quick, full):
            assert naive.value - 1e-9 <= b.seed <= b.lower + 1e-12
            assert b.lower <= exact + 1e-9 and exact <= b.upper + 1e-9
            assert b.upper <= b.mdp_upper + 1e-12
            assert evaluate_controller(pomdp, b.controller)["value"] == \
                pytest.approx(b.lower, abs=1e-9)
        assert full.converged and full.lower == pytest.approx(exact, abs=1e-9)
        assert exact <= full.informed_upper + 1e-9 <= full.mdp_upper + 2e-9


def test_lumping_by_groups_is_exact(tmp_path):
    """Observations whose classes have the same rows share a group; the fully observed
    optimum solved on the groups' representatives equals the product's own, and the fast
    informed bound lies between the POMDP's values and it."""
    for model in list(models(tmp_path))[:3]:
        rng = np.random.default_rng(7)
        session = perceived_session(model, random_perception(model, rng))
        pomdp = observed_pomdp(session)
        assert pomdp.groups.max() + 1 < pomdp.n_observations
        direct = session.product.finite.optimum().values
        assert np.array_equal(pomdp.corner_values(), direct)
        informed = pomdp.informed_values().max(axis=2)
        assert np.all(informed <= direct + 1e-9)
        seen = session.seen
        naive = pomdp.values(seen.finite.optimum().policy - seen.mdp.row_start[:-1])
        assert np.all(naive <= informed + 1e-9)


def random_pomdp(seed: int, n: int = 12, horizon: int = 4):
    """A random MDP, states grouped into observations of equal row counts."""
    from helpers import random_mdp
    mdp, *_ = random_mdp(seed, n, 3, 0.9)
    rng = np.random.default_rng(seed)
    counts = np.diff(mdp.row_start)
    obs = np.empty(n, dtype=np.int64)
    next_id = 0
    for c in np.unique(counts):
        at = np.flatnonzero(counts == c)
        labels = rng.integers(0, max(1, at.size // 2), size=at.size)
        _, labels = np.unique(labels, return_inverse=True)
        obs[at] = next_id + labels
        next_id += labels.max() + 1
    return FinitePOMDP(FiniteHorizon(mdp, horizon), obs)


@pytest.mark.parametrize("seed", [1, 2, 3, 4])
def test_bounds_on_random_pomdps(seed):
    pomdp = random_pomdp(seed)
    zero = np.zeros((pomdp.finite.horizon, pomdp.n_observations), dtype=np.int64)
    improved, value = improved_positions(pomdp, zero)
    assert value == pytest.approx(pomdp.finite.evaluate(pomdp.strategy_rows(improved))[
        0, pomdp.finite.kernel.initial], abs=1e-12)
    exact = belief_tree_optimum(pomdp)
    b = belief_bounds(pomdp, zero, gap=0.0, time_limit=20.0)
    assert b.lower <= exact + 1e-9 <= b.upper + 2e-9
    assert exact <= b.informed_upper + 1e-9 <= b.mdp_upper + 2e-9
    assert b.converged and b.upper - b.lower <= 1e-9
    assert evaluate_controller(pomdp, b.controller)["value"] == pytest.approx(b.lower, abs=1e-9)


def test_a_controller_simulated_attains_its_value():
    pomdp = random_pomdp(5, n=10, horizon=5)
    zero = np.zeros((pomdp.finite.horizon, pomdp.n_observations), dtype=np.int64)
    b = belief_bounds(pomdp, zero, gap=0.0, time_limit=5.0)
    c, mdp, obs = b.controller, pomdp.finite.kernel, pomdp.observation
    rng = np.random.default_rng(0)
    returns = np.zeros(4000)
    for i in range(returns.size):
        x, g = mdp.initial, c.start
        for t in range(pomdp.finite.horizon):
            r = mdp.row_start[x] + c.position[g]
            returns[i] += mdp.gamma ** t * mdp.reward[r]
            lo, hi = mdp.indptr[r], mdp.indptr[r + 1]
            x = int(rng.choice(mdp.indices[lo:hi], p=mdp.data[lo:hi]))
            g = int(c.next_node(np.array([g]), np.array([obs[x]]))[0])
    se = returns.std(ddof=1) / np.sqrt(returns.size)
    assert abs(returns.mean() - b.lower) <= 4 * se


def test_the_command_reports_ordered_bounds(tmp_path, capsys):
    path = tmp_path / "m.toml"
    text = BUNDLED.read_text().replace("max_rounds = 50", "max_rounds = 8").replace(
        "max_triggers = 15", "max_triggers = 3")
    path.write_text(text + SECTION)
    code = main(["perception", "--model", str(path), "--policy", "clinician-rule",
                 "--time-limit", "2", "--json"])
    out, _ = capsys.readouterr()
    assert code == 0
    d = json.loads(out)
    naive, clinician = d["strategies"]
    assert clinician["name"] == "clinician-rule"
    b = d["bounds"]
    assert naive["perceived"]["value"] <= b["seed"] + 1e-9 <= b["lower"] + 2e-9
    assert b["lower"] <= b["upper"] <= b["fully_observed_upper"] + 1e-12
    assert b["controller"]["value"] == pytest.approx(b["lower"], abs=1e-9)
    assert naive["perfect"]["value"] == pytest.approx(d["optimum"], abs=1e-12)
    code = main(["perception", "--model", str(path), "--time-limit", "1"])
    out, _ = capsys.readouterr()
    assert code == 0 and "Best strategy acting on perceptions: value in [" in out


# -- exports -------------------------------------------------------------------------------

def undiscounted_session(tmp_path, seed):
    path = tmp_path / f"undiscounted-{seed}.toml"
    path.write_text(random_factor_model_text(seed, max_states=4, max_rounds=3, max_triggers=2)
                    .replace("gamma = 0.9", "gamma = 1.0"))
    model = load_model(path)
    rng = np.random.default_rng(seed)
    return perceived_session(model, random_perception(model, rng, diagonal=1.0))


@pytest.mark.parametrize("seed", [21, 22, 23])
def test_storms_belief_exploration_on_the_drn_agrees(tmp_path, seed):
    """Storm's interval (belief unfolding below, discretisation above) and ours intersect,
    and ours is no wider, on the exported POMDP (undiscounted, the round in the state)."""
    import stormpy
    import stormpy.io
    import stormpy.pomdp

    from rtplan.perception.exports import drn_text, unrolled_pomdp
    session = undiscounted_session(tmp_path, seed)
    path = tmp_path / "pomdp.drn"
    path.write_text(drn_text(unrolled_pomdp(session)))
    options = stormpy.io.DirectEncodingParserOptions()
    options.build_choice_labeling = True
    pomdp = stormpy.pomdp.make_canonic(stormpy.build_model_from_drn(path, options=options))
    query = stormpy.parse_properties('R{"reward"}max=? [F "done"]')[0]
    low = stormpy.pomdp.verify_with_belief_unfolding(pomdp, query).value
    high = stormpy.pomdp.verify_with_belief_discretization(pomdp, query, resolution=4).value
    seen = session.seen
    ours = belief_bounds(observed_pomdp(session),
                         seen.finite.optimum().policy - seen.mdp.row_start[:-1], gap=0.0,
                         time_limit=10.0)
    tol = 1e-6 * max(1.0, abs(high))           # Storm's own precision
    assert ours.lower <= high + tol and low <= ours.upper + tol
    assert ours.upper - ours.lower <= (high - low) + tol


def read_cassandra(text: str):
    """A reader of the lines write_cassandra writes, as an oracle: T, O and R by (action,
    state), the start distribution."""
    lines = [line for line in text.splitlines() if line and not line.startswith("#")]
    head = dict(line.split(": ", 1) for line in lines[:6])
    n, A = int(head["states"]), int(head["actions"])
    T = np.zeros((A, n, n))
    R = np.zeros((A, n))
    obs = np.full(n, -1)
    for line in lines[6:]:
        kind, rest = line.split(": ", 1)
        parts = [p.strip() for p in rest.split(":")]
        if kind == "T":
            a, s = int(parts[0]), int(parts[1])
            to, p = parts[2].split()
            T[a, s, int(to)] += float(p)
        elif kind == "R":
            R[int(parts[0]), int(parts[1])] = float(parts[3].split()[1])
        else:
            obs[int(parts[1])] = int(parts[2].split()[0])
    start = np.array([float(x) for x in head["start"].split()])
    return float(head["discount"]), T, R, obs, start


def test_the_cassandra_file_holds_the_pomdp(tmp_path):
    from rtplan.perception.exports import cassandra_text, unrolled_pomdp
    session = undiscounted_session(tmp_path, 22)
    pomdp = unrolled_pomdp(session)
    discount, T, R, obs, start = read_cassandra(cassandra_text(pomdp, "a comment\nand more"))
    mdp = pomdp.mdp
    assert discount == mdp.gamma and np.array_equal(obs, pomdp.observations)
    assert start[mdp.initial] == 1.0 and start.sum() == 1.0
    dense = mdp.csr().toarray()
    reward = pomdp.model.rewards["reward"].choice
    for s in range(mdp.n_states):
        rows = np.arange(mdp.row_start[s], mdp.row_start[s + 1])
        for a in range(T.shape[0]):
            r = rows[a] if a < rows.size else rows[0]
            assert np.array_equal(T[a, s], dense[r]) and R[a, s] == reward[r]
    # observations are canonic: one observation's states have the same rounds and choices
    for o in np.unique(obs):
        counts = np.diff(mdp.row_start)[obs == o]
        assert np.all(counts == counts[0])


def test_the_command_writes_the_exports_all_or_none(tmp_path, capsys):
    path = tmp_path / "m.toml"
    text = random_factor_model_text(21, max_states=4, max_rounds=3, max_triggers=2)
    path.write_text(text)
    names = load_model(path).space.factors
    path.write_text(text + f"\n[perception]\n{names[0].name} = 0.8\n")
    out = tmp_path / "out"
    code = main(["perception", "--model", str(path), "--time-limit", "1", "--out", str(out)])
    printed, _ = capsys.readouterr()
    assert code == 0 and sorted(p.name for p in out.iterdir()) == ["pomdp.drn", "session.pomdp"]
    assert f"wrote {out / 'pomdp.drn'}" in printed
    assert "@type: POMDP" in (out / "pomdp.drn").read_text().splitlines()


def test_the_sweep_reaches_perfect_perception_at_accuracy_one(tmp_path, capsys):
    path = tmp_path / "m.toml"
    path.write_text(random_factor_model_text(22, max_states=4, max_rounds=3, max_triggers=2))
    factor = load_model(path).space.factors[0].name
    out = tmp_path / "fig"
    code = main(["perception", "--model", str(path), "--sweep", f"{factor}=0.5:1.0:3",
                 "--time-limit", "1", "--json", "--quiet", "--out", str(out)])
    printed, _ = capsys.readouterr()
    assert code == 0
    d = json.loads(printed)
    points = d["points"]
    assert [p["accuracy"] for p in points] == [0.5, 0.75, 1.0]
    last = points[-1]              # only that factor was noisy: exact perception again
    assert last["naive"] == d["perfect"] and last["naive_difference"] == 0.0
    assert last["lower"] <= d["perfect"] + 1e-9 <= last["upper"] + 2e-9
    for p in points:
        assert p["naive"] <= p["lower"] + 1e-9 <= p["upper"] + 2e-9
    assert d["naive_within"]["1 %"] is not None and d["naive_within"]["1 %"] <= 1.0
    assert (out / "perception.png").read_bytes()[:4] == b"\x89PNG"


@pytest.mark.parametrize("value", ["f9=0.5:1", "emotion=0.5", "emotion=0.9:0.5", "x"])
def test_bad_sweeps_are_one_line(capsys, value):
    code = main(["perception", "--sweep", value])
    out, err = capsys.readouterr()
    assert code == 2 and out == "" and len(err.strip().splitlines()) == 1 and "sweep" in err


def test_learners_trained_on_perceptions_are_scored_under_them(tmp_path):
    from rtplan.ql.compare import compare
    from rtplan.ql.protocol import ProtocolSettings
    from rtplan.strategies.rows import strategy_rows
    model = load_model(BUNDLED)
    model = dataclasses.replace(model, episode=dataclasses.replace(
        model.episode, max_rounds=6, max_triggers=2))
    perception = per_factor(model.space, {"emotion": accuracy_matrix(3, 0.7),
                                          "confusion": accuracy_matrix(2, 0.8)})
    settings = ProtocolSettings(epochs=40, episodes=10, last_n=100, greedy_after=5)
    c = compare(model, variants=("revised",), seeds=(0, 1), settings=settings,
                perception=perception, time_limit=2.0)
    rows = {r.name: r for r in c.rows}
    session = perceived_session(model, perception)
    naive = evaluate(session.product, session.product_rows(c.optimum.solution.policy))
    assert rows["optimum"].metrics["value"] == naive.value
    lower, upper = rows["best-lower-bound"].metrics["value"], rows["best-upper-bound"].metrics[
        "value"]
    assert naive.value <= lower + 1e-9 <= upper + 2e-9
    for run in c.runs["revised"]:
        scored = evaluate(session.product, session.product_rows(
            strategy_rows(session.seen, run.best.policy)))
        assert scored.value <= upper + 1e-9
    mean = np.mean([evaluate(session.product, session.product_rows(
        strategy_rows(session.seen, r.best.policy))).value for r in c.runs["revised"]])
    assert rows["revised"].metrics["value"] == pytest.approx(mean, abs=1e-12)
    assert rows["best-upper-bound"].gap_pct == 0.0


def test_compare_ql_refuses_accuracy_without_perception(capsys):
    code = main(["compare-ql", "--accuracy", "emotion=0.8", "--epochs", "2"])
    out, err = capsys.readouterr()
    assert code == 2 and "needs --perception" in err and len(err.strip().splitlines()) == 1


# -- controllers as files ------------------------------------------------------------------

def test_a_controllers_chain_has_its_value_on_random_pomdps():
    from rtplan.mdp.controlled import controlled_chain
    for seed in (1, 2, 3):
        pomdp = random_pomdp(seed)
        zero = np.zeros((pomdp.finite.horizon, pomdp.n_observations), dtype=np.int64)
        b = belief_bounds(pomdp, zero, gap=0.0, time_limit=2.0)
        chain = controlled_chain(pomdp, b.controller).mdp
        v = np.zeros(chain.n_states)
        for _ in range(pomdp.finite.horizon):
            v = chain.reward + chain.gamma * np.add.reduceat(chain.data * v[chain.indices],
                                                             chain.indptr[:-1])
        assert v[chain.initial] == pytest.approx(b.lower, abs=1e-12)


def written_controllers(tmp_path):
    """Per model (the shortened bundled one, random ones, one with trigger kinds): its file,
    the controller's file under a random perception, and the controller's exact numbers."""
    from rtplan.output.jsonout import dumps
    from rtplan.perception.controlled import ControlledSession
    from rtplan.perception.controllerfile import controller_data
    from rtplan.perception.report import perception_report
    rng = np.random.default_rng(7)
    for i, model in enumerate(models(tmp_path)):
        report = perception_report(model, random_perception(model, rng, diagonal=1.0),
                                   gap=0.0, time_limit=0.5)
        path, controller = tmp_path / f"model-{i}.toml", tmp_path / f"controller-{i}.json"
        path.write_text(to_explicit_toml(model))
        data = controller_data(ControlledSession(report.session, report.bounds.controller))
        controller.write_text(dumps(data))
        yield path, controller, report, data


def test_check_runs_a_controller_file_at_its_exact_value(tmp_path, capsys):
    """What the bounds' controller attains (its forward evaluation) is what check finds on
    its chain read back from the file: value, P(stop) and rounds."""
    for path, controller, report, _ in written_controllers(tmp_path):
        gamma = report.session.seen.mdp.gamma
        T = report.session.seen.horizon
        code = main(["check", "--model", str(path), "--policy", str(controller), "--json",
                     f"R=? [Cdiscount={gamma!r}]" if gamma < 1 else f"R=? [C<={T}]",
                     'P=? [F "stopped"]', f'R{{"rounds"}}=? [C<={T}]'])
        out, _ = capsys.readouterr()
        assert code == 0, out
        value, p_stop, rounds = (r["value"] for r in json.loads(out)["results"])
        c = report.controller
        assert value == pytest.approx(report.bounds.lower, abs=1e-9)
        assert p_stop == pytest.approx(c["p_stop"], abs=1e-9)
        assert rounds == pytest.approx(c["expected_rounds"], abs=1e-9)


def test_simulate_runs_a_controller_file_and_logs_what_the_robot_perceives(tmp_path, capsys):
    """The log a controller's sessions write passes the log reader's checks of the model's
    rules (the runs and choices follow the perceived states), and its returns average to
    the controller's value within 4 standard errors."""
    from rtplan.data.log import read_log
    for path, controller, report, _ in written_controllers(tmp_path):
        log = tmp_path / "log.csv"
        code = main(["simulate", "--model", str(path), "--policy", str(controller),
                     "--sessions", "3000", "--seed", "5", "-o", str(log), "--quiet"])
        capsys.readouterr()
        assert code == 0
        read = read_log(log, load_model(path))
        gamma = report.session.seen.mdp.gamma
        returns = np.bincount(read.session, weights=gamma ** read.step * read.reward)
        se = returns.std(ddof=1) / np.sqrt(returns.size)
        assert abs(returns.mean() - report.bounds.lower) <= 4 * se + 1e-12


def broken(data: dict, how: str) -> dict:
    """``data`` with one fault."""
    data = json.loads(json.dumps(data))
    node = data["nodes"][data["start"]]
    name, g2 = next(iter(node["next"].items()))
    if how == "format":
        data["format"] = "rtplan-plan"
    elif how == "rounds":
        data["rounds"] += 1
    elif how == "row sum":
        data["perception"][0][0] += 0.5
    elif how == "shape":
        data["perception"] = data["perception"][1:]
    elif how == "observation":
        node["next"]["no such state"] = g2
    elif how == "next round":
        node["next"][name] = data["start"]
    elif how == "action":
        data["nodes"][g2]["action"] = "sing"
    elif how == "missing":
        del node["next"][name]
    elif how == "start":
        data["start"] = g2
    return data


@pytest.mark.parametrize("how, entry, needle", [
    ("format", "format", "not an rtplan controller file"),
    ("rounds", "rounds", "must be"),
    ("row sum", "perception[0]", "not 1"),
    ("shape", "perception", "must be"),
    ("observation", ".next", "is not a state of the episodic form"),
    ("next round", ".next.", "node of round 1"),
    ("action", ".action", "'sing' is not a choice at"),
    ("missing", ".next", "names no node for"),
    ("start", "start", "node of round 0"),
])
def test_a_bad_controller_file_is_one_line_naming_the_entry(tmp_path, capsys, how, entry,
                                                            needle):
    path, controller, _, data = next(written_controllers(tmp_path))
    if how == "format":        # neither kind of file: the strategy reader refuses it
        needle = "nor a controller file"
    controller.write_text(json.dumps(broken(data, how)))
    for command in (["check", 'P=? [F "stopped"]'],
                    ["simulate", "--sessions", "5", "-o", str(tmp_path / "log.csv")]):
        code = main([*command, "--model", str(path), "--policy", str(controller)])
        _, err = capsys.readouterr()
        assert code == 2 and len(err.strip().splitlines()) == 1, err
        assert str(controller) in err and entry in err and needle in err, err
    assert not (tmp_path / "log.csv").exists()


def test_the_perception_command_writes_a_controller_that_check_runs(tmp_path, capsys):
    path = tmp_path / "m.toml"
    path.write_text(BUNDLED.read_text().replace("max_rounds = 50", "max_rounds = 6").replace(
        "max_triggers = 15", "max_triggers = 2") + SECTION)
    controller = tmp_path / "c.json"
    code = main(["perception", "--model", str(path), "--time-limit", "1", "--json",
                 "--policy-out", str(controller)])
    out, _ = capsys.readouterr()
    assert code == 0 and str(controller) in json.loads(out)["wrote"]
    p_stop = json.loads(out)["bounds"]["controller"]["p_stop"]
    code = main(["check", "--model", str(path), "--policy", str(controller), "--json",
                 'P=? [F "stopped"]'])
    out, _ = capsys.readouterr()
    assert code == 0 and json.loads(out)["results"][0]["value"] == pytest.approx(p_stop,
                                                                                 abs=1e-9)
    code = main(["perception", "--model", str(path), "--no-bounds",
                 "--policy-out", str(tmp_path / "d.json")])
    _, err = capsys.readouterr()
    assert code == 2 and "--no-bounds" in err and not (tmp_path / "d.json").exists()
