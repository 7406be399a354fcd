"""The property forms beyond reachability and bounded rewards: ``R [I=k]``, ``R [C]``,
long-run averages (``S``, ``LRA``, ``R [S]``), ``Rmin [F φ]`` with end components of reward 0,
nested queries and ``filter``, each against Storm's sound engine on random models with end
components (MDPs, DTMCs with several bottom components, periodic ones), in every state."""

from pathlib import Path

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from rtplan.cli.main import main
from rtplan.mdp import MDP
from rtplan.mdp.explicit import ExplicitModel, RewardStructure
from rtplan.mdp.io.drn import read_drn, write_drn
from rtplan.mdp.props.check import check
from rtplan.mdp.props.filters import check_filter
from rtplan.mdp.props.parse import parse_any, parse_property

MDP_QUERIES = ['Rmax=? [I=3]', 'Rmin=? [I=4]', 'Rmax=? [C]', 'Rmin=? [C]', 'LRAmax=? ["a"]',
               'LRAmin=? ["a"]', 'Rmax=? [LRA]', 'Rmin=? [LRA]', 'Rmin=? [F "a"]',
               'Rmax=? [F "a"]', 'Pmax=? [F Pmin>=0.5 [F "a"]]',
               'Pmin=? ["b" U Pmax<0.3 [X "a"]]', 'Rmin=? [F Pmax>=0.9 [G "b"]]']
DTMC_QUERIES = ['S=? ["a"]', 'R=? [S]', 'R=? [C]', 'R=? [I=5]', 'P=? [F P>=0.5 [F "a"]]',
                'R=? [F "a"]', 'P=? [G P<0.4 [X "b"]]']


def ec_model(seed: int, n: int, kind: str = "mdp", zero_share: float = 0.5) -> ExplicitModel:
    """A random model with end components: states in clusters that mostly move among
    themselves (some absorbing, some periodic cycles), rewards of 0 in ``zero_share`` of
    the states and choices, labels ``a`` and ``b``."""
    rng = np.random.default_rng(seed)
    cluster = np.sort(rng.integers(0, max(1, n // 3), size=n))
    rows_per = np.ones(n, dtype=int) if kind == "dtmc" else rng.integers(1, 4, size=n)
    row_state = np.repeat(np.arange(n), rows_per)
    entry_row, target, prob = [], [], []
    for r, s in enumerate(row_state):
        kind_of_row = rng.random()
        if kind_of_row < 0.1:                               # absorbing
            succ = np.array([s])
        elif kind_of_row < 0.25:                            # a step of a periodic cycle
            mates = np.flatnonzero(cluster == cluster[s])
            succ = np.array([mates[(np.searchsorted(mates, s) + 1) % mates.size]])
        else:
            mates = np.flatnonzero(cluster == cluster[s])
            pool = mates if rng.random() < 0.8 else np.arange(n)
            succ = np.unique(rng.choice(pool, size=rng.integers(1, 4)))
        p = rng.dirichlet(np.ones(succ.size))
        entry_row += [r] * succ.size
        target += succ.tolist()
        prob += p.tolist()
    reward = np.zeros(len(target))
    labels = {"a": rng.random(n) < 0.3, "b": rng.random(n) < 0.4}
    for mask in labels.values():        # each holds somewhere (DRN keeps only those)
        mask[rng.integers(n)] = True
    mdp = MDP.from_rows(row_state, np.zeros(row_state.size, dtype=np.int64), np.array(entry_row),
                        np.array(target), np.array(prob), reward, n, gamma=1.0, initial=0,
                        labels=labels)
    state = np.where(rng.random(n) < zero_share, 0.0, np.round(rng.random(n) * 3, 2))
    state[rng.integers(n)] = 1.0        # some state reward (DRN writes none of zeros)
    choice = np.where(rng.random(mdp.n_rows) < zero_share, 0.0,
                      np.round(rng.random(mdp.n_rows) * 2, 2))
    model = ExplicitModel(mdp=mdp, rewards={"r": RewardStructure(state=state, choice=choice)},
                          kind=kind, source=f"ec-{seed}", default="r")
    # through DRN text and back: the model Storm reads is the one checked
    return read_drn(write_drn(model), f"ec-{seed}.drn")


def storm_lp_environment():
    """Storm's sound engine with linear programming as its min-max method at 1e-10: with its
    default sound method (optimistic value iteration), interval iteration and policy
    iteration it did not terminate on some of these models' long-run queries (seed 6 of 8
    states; seed 0 of 15, ``Rmin=? [LRA]``; seed 1 of 8), and its exact environment gave
    other long-run values than a brute force over every strategy (1.40 where the best
    strategy earns 1.655); the LP gave the brute force's."""
    import stormpy
    from stormpy import environments
    env = environments.sound()
    env.solver().min_max().method = environments.MinMaxMethod.LINEAR_PROGRAMMING
    env.solver().min_max().precision = stormpy.Rational(1e-10)
    env.solver().native().precision = stormpy.Rational(1e-10)
    return env


def storm_all(path: Path, text: str) -> np.ndarray:
    """Storm's value of a query in every state: numbers, or truth values. MDPs by the sound
    engine (:func:`storm_lp_environment`); DTMCs by its exact environment's direct solvers,
    since its sound iterative methods did not terminate on some long-run rewards (seed
    124420 of 12 states, ``R=? [S]``: neither the sound nor the default environment)."""
    import stormpy
    from stormpy import environments
    model = stormpy.build_model_from_drn(str(path))
    env = environments.exact() if model.model_type.name == "DTMC" \
        else storm_lp_environment()
    result = stormpy.model_checking(model, stormpy.parse_properties(text)[0], environment=env)
    if result.is_qualitative():          # its truth values as the states that hold
        out = np.zeros(model.nr_states, dtype=bool)
        out[list(result.get_truth_values_vector())] = True
        return out
    return np.array([result.get_value(i) for i in range(model.nr_states)], dtype=float)


def agree(ours: np.ndarray, storm: np.ndarray) -> bool:
    both_inf = np.isinf(ours) & np.isinf(storm)
    return bool(np.all(both_inf | np.isclose(ours, storm, atol=1e-6, rtol=1e-6)))


# each MDP form of a reward ``r`` and its form on a Markov chain: the strategy an MDP's
# answer returns, made a chain, must earn that answer in every state (infinite ones too)
ON_THE_CHAIN = {'Rmax=? [LRA]': 'R=? [S]', 'Rmin=? [LRA]': 'R=? [S]',
                'LRAmax=? ["a"]': 'S=? ["a"]', 'LRAmin=? ["a"]': 'S=? ["a"]',
                'Rmax=? [C]': 'R=? [C]', 'Rmin=? [C]': 'R=? [C]',
                'Rmax=? [F "a"]': 'R=? [F "a"]', 'Rmin=? [F "a"]': 'R=? [F "a"]'}


def earned_by_its_strategy(model: ExplicitModel, text: str, found) -> bool:
    """Whether the chain of ``found``'s strategy (a row per state; none where every state
    has one choice, which is then the strategy) has ``found``'s values for the chain's form
    of ``text`` (:data:`ON_THE_CHAIN`)."""
    policy = found.policy
    if policy is None:
        assert model.mdp.is_chain
        policy = model.mdp.row_start[:-1]
    rewards = model.rewards["r"]
    choice = None if rewards.choice is None else rewards.choice[policy]
    chain = ExplicitModel(mdp=model.mdp.chain(policy), kind="dtmc", default="r",
                          rewards={"r": RewardStructure(state=rewards.state, choice=choice)})
    return agree(check(chain, parse_property(ON_THE_CHAIN[text])).values, found.values)


@pytest.mark.oracle("stormpy")
@settings(max_examples=12, deadline=None)
@given(st.integers(0, 10**6), st.integers(3, 24), st.sampled_from(["mdp", "dtmc"]))
@example(124420, 12, "dtmc")        # Storm's sound iterative methods do not end on it
def test_every_new_form_equals_storm_in_every_state(tmp_path_factory, seed, n, kind):
    model = ec_model(seed, n, kind)
    path = tmp_path_factory.mktemp("ec") / "m.drn"
    path.write_text(write_drn(model))
    for text in MDP_QUERIES if kind == "mdp" else DTMC_QUERIES:
        ours = check(model, parse_property(text))
        storm = storm_all(path, text)
        assert agree(ours.values, storm), (text, ours.values, storm)
        assert ours.lower <= ours.value <= ours.upper
        if text in ON_THE_CHAIN and kind == "mdp":
            assert earned_by_its_strategy(model, text, ours), text


@pytest.mark.oracle("stormpy")
@settings(max_examples=8, deadline=None)
@given(st.integers(0, 10**6), st.integers(3, 20))
def test_filters_reduce_storms_values(tmp_path_factory, seed, n):
    model = ec_model(seed, n, "mdp")
    path = tmp_path_factory.mktemp("ec") / "m.drn"
    path.write_text(write_drn(model))
    labels = model.mdp.labels
    cases = [("max", 'Pmax=? [F "a"]', labels["b"]), ("avg", 'Rmin=? [C<=3]', None),
             ("sum", 'LRAmax=? ["b"]', ~labels["a"]), ("min", 'Rmin=? [F "a"]',
                                                       labels["a"] | labels["b"])]
    for op, inner, where in cases:
        mask = np.ones(n, dtype=bool) if where is None else where
        if not mask.any():
            continue
        states = '"b"' if op == "max" else "true" if where is None else \
            '!"a"' if op == "sum" else '"a" | "b"'
        got = check_filter(model, parse_any(f"filter({op}, {inner}, {states})"))
        values = storm_all(path, inner)[mask]
        want = {"max": np.max, "avg": np.mean, "sum": np.sum, "min": np.min}[op](values)
        # Storm's values are within 1e-6 relative each: a sum of them within that
        assert got.value == pytest.approx(want, rel=1e-5, abs=1e-6) or (
            np.isinf(want) and got.value == want)
    holds = storm_all(path, 'Pmax>=0.5 [F "a"]')
    got = check_filter(model, parse_any('filter(count, Pmax>=0.5 [F "a"], true)'))
    assert got.value == holds.sum()
    got = check_filter(model, parse_any('filter(forall, Pmax>=0.5 [F "a"], "b")'))
    assert got.holds == bool(np.all(holds[labels["b"]]))
    got = check_filter(model, parse_any('filter(exists, "a" & "b")'))     # default: initial
    assert got.holds == bool(labels["a"][0] and labels["b"][0])


def closed_trap_model(seed: int, n: int) -> ExplicitModel:
    """A random MDP whose end components no row leaves: a quarter of the states absorbing
    traps (one at least, by one row or two of its own), every row of the others goes to a
    trap with positive probability, so no end component forms among them. Reward ``r`` in
    the states (0 in some traps) and choices, label ``a``."""
    rng = np.random.default_rng(seed)
    trap = rng.random(n) < 0.25
    trap[rng.integers(1, n)] = True
    trap[0] = False
    traps = np.flatnonzero(trap)
    rows_per = rng.integers(1, 3, size=n)
    row_state = np.repeat(np.arange(n), rows_per)
    entry_row, target, prob = [], [], []
    for r, s in enumerate(row_state):
        succ = np.array([s]) if trap[s] else \
            np.unique(np.append(rng.integers(0, n, rng.integers(1, 4)), rng.choice(traps)))
        p = rng.dirichlet(np.ones(succ.size))
        entry_row += [r] * succ.size
        target += succ.tolist()
        prob += p.tolist()
    labels = {"a": rng.random(n) < 0.4}
    labels["a"][traps[0]] = True
    mdp = MDP.from_rows(row_state, np.zeros(row_state.size, dtype=np.int64), np.array(entry_row),
                        np.array(target), np.array(prob), np.zeros(len(target)), n, gamma=1.0,
                        initial=0, labels=labels)
    state = np.where(trap & (rng.random(n) < 0.5), 0.0, np.round(rng.uniform(0.5, 2, n), 2))
    state[traps[0]] = 1.0
    choice = np.where(trap[row_state], 0.0, np.round(rng.random(row_state.size), 2))
    model = ExplicitModel(mdp=mdp, rewards={"r": RewardStructure(state=state, choice=choice)},
                          kind="mdp", source=f"closed-{seed}", default="r")
    return read_drn(write_drn(model), f"closed-{seed}.drn")


@pytest.mark.oracle("stormpy")
@settings(max_examples=10, deadline=None)
@given(st.integers(0, 10**6), st.integers(4, 40))
@example(244, 4)            # one choice in every state: the model is its own strategy
def test_end_components_no_row_leaves_are_solved_without_a_quotient(tmp_path_factory, seed,
                                                                     n):
    # each member is worth its component's gain (or 0) as it is, the rest is solved on the
    # model itself: Storm's values in every state, and the strategy returned earns them
    from rtplan.mdp.graph import end_components
    model = closed_trap_model(seed, n)
    mdp = model.mdp
    component, internal = end_components(mdp, np.ones(n, dtype=bool))
    assert np.all(internal[(component >= 0)[mdp.row_state]])       # none has a way out
    path = tmp_path_factory.mktemp("closed") / "m.drn"
    path.write_text(write_drn(model))
    for text in ('Rmax=? [LRA]', 'Rmin=? [LRA]', 'LRAmax=? ["a"]', 'LRAmin=? ["a"]',
                 'Rmax=? [C]', 'Rmin=? [C]'):
        ours = check(model, parse_property(text))
        assert agree(ours.values, storm_all(path, text)), (text, ours.values)
        assert earned_by_its_strategy(model, text, ours), text


def test_rmin_collapses_end_components_of_reward_0(tmp_path):
    # state 0 can loop for nothing (b) or gamble towards the goal (a); the loop must not win
    text = """@type: MDP
@parameters

@reward_models
r
@nr_states
4
@nr_choices
6
@model
state 0 [0] init
\taction a [1]
\t\t1 : 0.5
\t\t2 : 0.5
\taction b [0]
\t\t0 : 1
state 1 [2] goal
\taction a [0]
\t\t1 : 1
state 2 [0]
\taction a [3]
\t\t3 : 1
\taction b [1]
\t\t0 : 1
state 3 [1] goal
\taction a [0]
\t\t2 : 1
"""
    model = read_drn(text)
    found = check(model, parse_property('Rmin=? [F "goal"]'))
    assert list(found.values) == pytest.approx([2.5, 0.0, 3.0, 0.0])
    assert "collapsed" in found.method
    # the strategy it gives reaches the goal: state 0 gambles, state 2 returns
    assert model.mdp.row_action[found.policy[0]] == 0
    total = check(model, parse_property('Rmin=? [C]'))
    assert list(total.values) == pytest.approx([0.0, np.inf, 1.0, 2.0])


def test_a_periodic_chain_has_the_cesaro_limit():
    # 0 -> 1 -> 2 -> 0 deterministically: a third of the time in each
    mdp = MDP.from_rows(np.arange(3), np.zeros(3, dtype=np.int64), np.arange(3),
                        np.array([1, 2, 0]), np.ones(3), np.zeros(3), 3, gamma=1.0, initial=0,
                        labels={"a": np.array([True, False, False])})
    model = ExplicitModel(mdp=mdp, rewards={"r": RewardStructure(state=np.array([3.0, 0, 0]))},
                          kind="dtmc", source="cycle", default="r")
    assert check(model, parse_property('S=? ["a"]')).value == pytest.approx(1 / 3)
    assert check(model, parse_property('R=? [S]')).value == pytest.approx(1.0)
    assert check(model, parse_property('R=? [C]')).value == np.inf
    assert check(model, parse_property('R=? [I=3]')).value == 3.0


def trap_model(n: int, seed: int) -> ExplicitModel:
    """Two choices of three random successors per state, a fifth of the states absorbing
    traps (label ``t``): every end component a single state, and the rest one large strongly
    connected block, which the long-run and total rewards' last step iterates. Reward ``r``
    in the traps, ``c`` outside them."""
    rng = np.random.default_rng(seed)
    trap = rng.random(n) < 0.2
    trap[0] = False
    row_state = np.repeat(np.arange(n), 2)
    targets = rng.integers(0, n, (2 * n, 3))
    targets[trap[row_state]] = row_state[trap[row_state], None]
    mdp = MDP.from_rows(row_state, np.tile(np.arange(2), n), np.repeat(np.arange(2 * n), 3),
                        targets.ravel(), rng.dirichlet(np.ones(3), 2 * n).ravel(),
                        np.zeros(6 * n), n, gamma=1.0, initial=0, labels={"t": trap})
    gain = np.where(trap, rng.uniform(0.5, 2.0, n), 0.0)      # earned in the traps for ever
    until = np.where(trap, 0.0, rng.uniform(0.5, 2.0, n))     # earned until a trap
    return ExplicitModel(mdp=mdp, rewards={"r": RewardStructure(state=gain),
                                           "c": RewardStructure(state=until)},
                         kind="mdp", source=f"traps-{seed}", default="r")


def trap_chain(n: int, seed: int) -> ExplicitModel:
    """The Markov chain of :func:`trap_model`'s first choices, every other trap labelled
    ``h``: the long-run forms of a chain are solved on the chain itself, its guesses shaped
    by its time to leave."""
    model = trap_model(n, seed)
    mdp = model.mdp.chain(model.mdp.row_start[:-1])
    # every trap is "t", every other one "h": bottom components of two gains for S
    trap = mdp.labels["t"]
    mdp = MDP(row_start=mdp.row_start, row_action=mdp.row_action, indptr=mdp.indptr,
              indices=mdp.indices, data=mdp.data, entry_reward=mdp.entry_reward, gamma=1.0,
              initial=0, labels={"t": trap, "h": trap & (np.cumsum(trap) % 2 == 0)})
    rewards = {name: RewardStructure(state=reward.state) for name, reward in model.rewards.items()}
    return ExplicitModel(mdp=mdp, rewards=rewards, kind="dtmc", source=f"trap-chain-{seed}",
                         default="r")


def cluster_model(n: int, seed: int) -> ExplicitModel:
    """Clusters of 5 states, two choices each: one to three states of its own cluster at
    reward 0 (each cluster an end component of reward 0, mostly), one to three states
    anywhere at a reward in [0.5, 2]; label ``g`` on 1 % of the states."""
    rng = np.random.default_rng(seed)
    row_state = np.repeat(np.arange(n), 2)
    own = np.minimum((row_state // 5 * 5)[:, None] + rng.integers(0, 5, (2 * n, 3)), n - 1)
    leave = np.arange(2 * n) % 2 == 1
    targets = np.where(leave[:, None], rng.integers(0, n, (2 * n, 3)), own)
    goal = rng.random(n) < 0.01
    goal[rng.integers(n)] = True
    mdp = MDP.from_rows(row_state, np.tile(np.arange(2), n), np.repeat(np.arange(2 * n), 3),
                        targets.ravel(), rng.dirichlet(np.ones(3), 2 * n).ravel(),
                        np.zeros(6 * n), n, gamma=1.0, initial=0, labels={"g": goal})
    choice = np.where(leave, rng.uniform(0.5, 2.0, 2 * n), 0.0)
    return ExplicitModel(mdp=mdp, rewards={"z": RewardStructure(choice=choice)}, kind="mdp",
                         source=f"clusters-{seed}", default="z")


@pytest.mark.parametrize("build, text", [
    (trap_model, 'Rmax=? [LRA]'), (trap_model, 'Rmin=? [LRA]'), (trap_model, 'LRAmax=? ["t"]'),
    (trap_model, 'R{"c"}max=? [C]'), (trap_model, 'R{"c"}min=? [C]'),
    (trap_model, 'R{"c"}min=? [F "t"]'), (cluster_model, 'Rmin=? [F "g"]'),
    (trap_chain, 'S=? ["h"]'), (trap_chain, 'R=? [S]'), (trap_chain, 'R{"c"}=? [C]')])
def test_large_end_component_forms_iterate_to_the_precision_asked(build, text):
    # above 2,000 states the last step is value iteration proven from both sides: it must
    # contain the exact solves' answer in every state, within the precision asked, and say so
    from rtplan.mdp.props.check import Numerics
    model = build(12_000 if build is cluster_model else 3000, 3)
    query = parse_property(text)
    exact = check(model, query, numerics=Numerics("exact"))
    assert "exact solves" in exact.method and exact.algorithm == "exact"
    finite = np.isfinite(exact.values)
    assert finite.sum() > 2000
    scale = max(1.0, float(np.max(np.abs(exact.values[finite]))))
    for precision in (1e-9, 1e-6):
        found = check(model, query, numerics=Numerics("auto", precision))
        assert "value iteration, proven from both sides" in found.method
        assert np.array_equal(np.isfinite(found.values), finite)
        half = np.broadcast_to(found.half, found.values.shape)[finite]
        assert np.all(half <= precision * scale * (1 + 1e-9))
        assert np.all(np.abs(found.values - exact.values)[finite] <= half + 1e-12 * scale)
    coarse = check(model, query, numerics=Numerics("auto", 1e-6))
    assert coarse.bound > 100 * check(model, query).bound     # it stopped sooner


def test_a_large_discounted_chain_is_proven_around_its_exact_values():
    # a chain's guesses are shaped by its time to leave, which a discount caps at 1/(1-gamma)
    from rtplan.mdp.props.check import Numerics
    model = trap_chain(3000, 3)
    query = parse_property('R{"c"}=? [Cdiscount=0.99]')
    exact = check(model, query, numerics=Numerics("exact"))
    scale = float(np.max(np.abs(exact.values)))
    for precision in (1e-9, 1e-6):
        found = check(model, query, numerics=Numerics("auto", precision))
        assert "value iteration, proven from both sides" in found.method
        half = np.broadcast_to(found.half, found.values.shape)
        assert np.all(half <= precision * scale * (1 + 1e-9))
        assert np.all(np.abs(found.values - exact.values) <= half + 1e-12 * scale)


@settings(max_examples=20, deadline=None)
@given(st.integers(0, 10**6), st.integers(3, 30))
def test_a_chains_long_run_and_total_are_its_mdps(seed, n):
    """A Markov chain's long-run and total rewards, solved on the chain, are those of the
    same chain written as an MDP of two equal choices a state (its end components
    collapsed), in every state, infinite where those are: several bottom components,
    periodic ones, transient states."""
    chain = ec_model(seed, n, "dtmc")
    mdp = chain.mdp
    twice = np.repeat(np.arange(mdp.n_rows), 2)
    counts = np.diff(mdp.indptr)[twice]
    entry_row = np.repeat(np.arange(twice.size), counts)
    at = np.concatenate([np.arange(mdp.indptr[r], mdp.indptr[r + 1]) for r in twice])
    doubled = MDP.from_rows(mdp.row_state[twice], np.tile(np.arange(2), mdp.n_rows), entry_row,
                            mdp.indices[at], mdp.data[at], np.zeros(at.size), mdp.n_states,
                            gamma=1.0, initial=0, labels=mdp.labels)
    reward = chain.rewards["r"]
    as_mdp = ExplicitModel(mdp=doubled, rewards={"r": RewardStructure(
        state=reward.state, choice=None if reward.choice is None else reward.choice[twice])},
        kind="mdp", source="doubled", default="r")
    for text, twin in (('S=? ["a"]', 'LRAmax=? ["a"]'), ('R=? [S]', 'Rmin=? [LRA]'),
                       ('R=? [C]', 'Rmax=? [C]'), ('R=? [C]', 'Rmin=? [C]')):
        ours = check(chain, parse_property(text))
        assert np.allclose(ours.values, check(as_mdp, parse_property(twin)).values,
                           atol=1e-9), text


@pytest.mark.parametrize("text, fault", [
    ('Rmax=? [I=2]', "no state rewards"),
    ('Pmax=? [F P=? [F "a"]]', "needs a bound"),
    ('S=? ["a"]', "LRAmax=?/LRAmin=?"),
    ('filter(count, Pmax=? [F "a"])', "not a value"),
    ('filter(magic, "a")', "column 8: 'filter(magic, \"a\")': unexpected"),
    ('S>=1.5 ["a"]', "must lie in [0, 1]"),
])
def test_bad_new_forms_are_one_line_naming_the_column(tmp_path, capsys, text, fault):
    model = ec_model(1, 6, "mdp")
    only_choice = ExplicitModel(mdp=model.mdp, rewards={"r": RewardStructure(
        choice=model.rewards["r"].per_row(model.mdp))}, kind="mdp", source="m", default="r")
    path = tmp_path / "m.drn"
    path.write_text(write_drn(only_choice))
    code = main(["check", "--drn", str(path), text])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and fault in err, err


def test_the_new_forms_on_a_pwd_model_are_the_unrolled_forms(capsys):
    import json

    from rtplan import load_model
    from rtplan.pwd.exported import explicit_model
    model = load_model("yuan2021")
    unrolled = explicit_model(model)
    queries = ['R{"rounds"}max=? [C]', 'Rmin=? [LRA]', 'Smax=? ["bad"]',
               'Pmax=? [F Pmin>=0.3 [F "stopped"]]', 'filter(max, Pmax=? [F "stopped"], "init")']
    assert main(["check", "--json", *queries]) == 0
    got = json.loads(capsys.readouterr().out)["results"]
    for text, result in zip(queries, got, strict=True):
        parsed = parse_any(text)
        want = check_filter(unrolled, parsed).value if text.startswith("filter") else \
            check(unrolled, parsed).value
        assert result["value"] == pytest.approx(want, abs=1e-12), text
    assert main(["check", "--policy", "clinician-rule", "--json", 'R{"rounds"}=? [C]']) == 0
    rounds = json.loads(capsys.readouterr().out)["results"][0]["value"]
    from rtplan.pwd.evaluate import evaluate
    from rtplan.pwd.forms import compile_episodic
    from rtplan.strategies.rows import strategy_rows
    aug = compile_episodic(model)
    assert rounds == pytest.approx(evaluate(aug, strategy_rows(aug, model.clinician))
                                   .expected_rounds, abs=1e-9)


def test_rmin_on_a_block_too_large_to_factor_is_solved_from_a_strategy_that_leaves(
        monkeypatch):
    """Collapsing the clusters of reward 0 leaves a block that leaks slowly. Where its LU
    may not fit, the block is iterated on, stalls again and has each strategy's system
    solved by GMRES, from the strategy that heads for the block's exits (greedy on the
    block at 0, the minimum stays in the block, whose matrix is then singular): the bounds
    hold the exact answer, proven in a few hundred sweeps, where the iteration alone
    proves nothing in 1,000."""
    from rtplan.mdp import reach
    from rtplan.mdp.props.check import Numerics
    model = cluster_model(12_000, 3)
    query = parse_property('Rmin=? [F "g"]')
    exact = check(model, query, numerics=Numerics("exact"))
    assert "centred on an exact solve" in check(model, query).method
    monkeypatch.setattr(reach, "BLOCK_FILL_BUDGET", 10)
    krylov = check(model, query)
    assert "by GMRES" in krylov.method and "exact solve" not in krylov.method
    assert reach.KRYLOV_STALL_SWEEPS < krylov.iterations < reach.AUTO_SWEEPS
    finite = np.isfinite(exact.values)
    assert np.array_equal(np.isfinite(krylov.values), finite)
    half = np.broadcast_to(krylov.half, krylov.values.shape)
    assert np.all(np.abs(krylov.values - exact.values)[finite] <= half[finite] + 1e-12)
