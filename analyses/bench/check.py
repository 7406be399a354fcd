"""Model checking, timed side by side with Storm in one run; prints the ratios and checks that
the answers agree.

    python analyses/bench/check.py [--repeat 3] [--states 20000] [--quiet]

* a property on the bundled episodic model in process: rtplan (compiled and checked on the
  round kernel, as `rtplan check` does; and the unrolled explicit model built, then checked)
  against Storm (its DRN read of rtplan's export, then the same property);
* the constrained optimum (`multi(R{"R1"}max=? [C<=50], P<=0.36 [F "stopped"])`, Storm's model
  already built) against rtplan's Lagrangian search;
* the Pareto front (`multi(R{"R1"}max=? [C<=50], Pmin=? [F "stopped"])`) against rtplan's front;
* imported random cyclic MDPs (``--states``, two choices of three successors each; 1 % goal
  states, 1 % or 20 % absorbing traps): ``Pmax=?`` and ``Pmin=? [F "goal"]``, parsing excluded
  on both sides, against Storm's default engine and its sound one (at 1e-9);
  and on the 20 % one with a reward per state, ``R{"r"}max=?`` and ``R{"r"}min=?`` until a goal
  or a trap, and ``R{"r"}max=? [Cdiscount=0.99]``; ``filter(avg, Pmax=? [F "goal"], true)``
  and ``filter(max, R{"r"}min=? [F "done"], true)`` (Storm's values in every state, reduced
  by its check result); the long-run averages
  ``R{"r"}max=? [LRA]`` and ``min``, ``R{"r"}max=? [I=100]`` and a nested
  ``Pmax=? [F Pmin>=0.5 [F "done"]]``, and the reward until absorbed, ``R{"c"}max=? [C]``
  and ``min``; the long-run forms ``S=? ["done"]``, ``S=? ["half"]`` and ``R{"r"}=? [S]``
  and the reward until absorbed ``R{"c"}=? [C]`` on its Markov chain (each state's first
  choice); ``R{"z"}min=? [F "goal"]`` on a model of
  clusters that are end components of reward 0 (:func:`clustered_mdp`; up to 10^5 states);
  the reach and reward queries on a chain of strongly connected layers of 50 states
  (``--states`` in all), numbered breadth-first; each imported query timed by rtplan at
  both precisions and by Storm's two engines in turn, the best of ``--repeat`` such rounds;
* the whole `rtplan check` process against a bare `python -c "import numpy, scipy"`, with
  rtplan's bytecode compiled first (as any first run leaves it).
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

# the filters' reductions over every state, as a Storm check result computes them
REDUCE = {"min": "get_min", "max": "get_max", "avg": "average", "sum": "sum"}


def best(fn, repeat: int) -> tuple[float, object]:
    times, out = [], None
    for _ in range(repeat):
        start = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - start)
    return min(times), out


def interleaved(fns, repeat: int) -> list[tuple[float, object]]:
    """:func:`best` of each of ``fns``, timed in turn within each of ``repeat`` rounds: a
    slow spell of the machine (its speed swings 2-3x within minutes) then slows every side
    of a ratio, not the one that happened to run through it."""
    times: list[list[float]] = [[] for _ in fns]
    outs: list[object] = [None] * len(fns)
    for _ in range(repeat):
        for i, fn in enumerate(fns):
            start = time.perf_counter()
            outs[i] = fn()
            times[i].append(time.perf_counter() - start)
    return [(min(t), out) for t, out in zip(times, outs, strict=True)]


def random_mdp(n: int, traps: float = 0.01, seed: int = 0):
    """A random MDP: two choices per state, three successors each, 1 % goal states and a
    share ``traps`` of absorbing traps. With 1 % the graph pre-computation decides almost
    every state; with 20 % most are left to the numerics (P_max is fractional in ~80 %)."""
    import numpy as np

    from rtplan.mdp import MDP
    from rtplan.mdp.explicit import ExplicitModel
    rng = np.random.default_rng(seed)
    m, k = 2, 3
    trap = rng.random(n) < traps
    trap[0] = False
    row_state = np.repeat(np.arange(n), m)
    targets = rng.integers(0, n, (n * m, k))
    targets[trap[row_state]] = row_state[trap[row_state], None]     # traps loop on themselves
    probs = rng.dirichlet(np.ones(k), n * m)
    mdp = MDP.from_rows(row_state, np.tile(np.arange(m), n), np.repeat(np.arange(n * m), k),
                        targets.ravel(), probs.ravel(), np.zeros(n * m * k), n, gamma=1.0,
                        initial=0, labels={"goal": (rng.random(n) < 0.01) & ~trap},
                        action_names=("a", "b"))
    return ExplicitModel(mdp=mdp)


def layered_mdp(layers: int, width: int, seed: int = 0):
    """A chain of strongly connected layers, numbered layer by layer as a breadth-first
    exploration numbers them: each row (two per state) goes to three random states of its
    own layer or, each with probability 0.7, of the next; the last layer holds the goal, 5 %
    of the states are absorbing traps."""
    import numpy as np

    from rtplan.mdp import MDP
    from rtplan.mdp.explicit import ExplicitModel
    rng = np.random.default_rng(seed)
    n, m, k = layers * width, 2, 3
    layer = np.arange(n) // width
    goal = layer == layers - 1
    trap = (rng.random(n) < 0.05) & ~goal
    trap[0] = False
    row_state = np.repeat(np.arange(n), m)
    ahead = np.minimum(layer[row_state][:, None] + (rng.random((n * m, k)) < 0.7), layers - 1)
    targets = ahead * width + rng.integers(0, width, (n * m, k))
    sink = (goal | trap)[row_state]
    targets[sink] = row_state[sink, None]
    probs = rng.dirichlet(np.ones(k), n * m)
    mdp = MDP.from_rows(row_state, np.tile(np.arange(m), n), np.repeat(np.arange(n * m), k),
                        targets.ravel(), probs.ravel(), np.zeros(n * m * k), n, gamma=1.0,
                        initial=0, labels={"goal": goal}, action_names=("a", "b"))
    return ExplicitModel(mdp=mdp)


def rewarded(model):
    """``model`` with a reward per state (uniform in [0.5, 2]), the label "done" on its
    goal and absorbing states and "half" on every other of them (by index)."""
    import numpy as np

    from rtplan.mdp import MDP
    from rtplan.mdp.explicit import ExplicitModel, RewardStructure
    base = model.mdp
    done = base.absorbing_states | base.labels["goal"]
    return ExplicitModel(
        mdp=MDP(row_start=base.row_start, row_action=base.row_action, indptr=base.indptr,
                indices=base.indices, data=base.data, entry_reward=base.entry_reward,
                gamma=1.0, initial=0, action_names=("a", "b"),
                labels={"done": done, "half": done & (np.arange(base.n_states) % 2 == 0)}),
        rewards={"r": RewardStructure(state=np.random.default_rng(1).uniform(0.5, 2.0,
                                                                             base.n_states))})


def until_absorbed(model):
    """``rewarded(model)`` with a second reward structure ``c``: the same rewards outside the
    absorbing states and 0 in them, so that ``R{"c"} [C]`` (the reward until absorbed) is
    finite."""
    import dataclasses

    import numpy as np

    from rtplan.mdp.explicit import RewardStructure
    base = rewarded(model)
    state = base.rewards["r"].state
    return dataclasses.replace(base, rewards={**base.rewards, "c": RewardStructure(
        state=np.where(base.mdp.absorbing_states, 0.0, state))})


def clustered_mdp(n: int, size: int = 10, seed: int = 0):
    """Clusters of ``size`` consecutive states, two choices each: ``a`` to three states of
    its own cluster (reward 0: every cluster an end component of reward 0, mostly), ``b`` to
    three states, each of its cluster or, with probability 0.5, of any (reward in [0.5, 2]);
    1 % goal states. ``R{"z"}min=? [F "goal"]`` must collapse those components (a strategy
    could stay in one for nothing)."""
    import numpy as np

    from rtplan.mdp import MDP
    from rtplan.mdp.explicit import ExplicitModel, RewardStructure
    rng = np.random.default_rng(seed)
    row_state = np.repeat(np.arange(n), 2)
    base = (row_state // size) * size
    targets = np.minimum(base[:, None] + rng.integers(0, size, (2 * n, 3)), n - 1)
    anywhere = (np.arange(2 * n) % 2 == 1)[:, None] & (rng.random((2 * n, 3)) < 0.5)
    targets = np.where(anywhere, rng.integers(0, n, (2 * n, 3)), targets)
    mdp = MDP.from_rows(row_state, np.tile(np.arange(2), n), np.repeat(np.arange(2 * n), 3),
                        targets.ravel(), rng.dirichlet(np.ones(3), 2 * n).ravel(),
                        np.zeros(6 * n), n, gamma=1.0, initial=0,
                        labels={"goal": rng.random(n) < 0.01}, action_names=("a", "b"))
    choice = np.where(np.arange(2 * n) % 2 == 0, 0.0, rng.uniform(0.5, 2.0, 2 * n))
    return ExplicitModel(mdp=mdp, rewards={"z": RewardStructure(choice=choice)})


def chain_of(model):
    """The Markov chain of each state's first choice in ``model`` (rewards and labels
    kept)."""
    import dataclasses

    import numpy as np

    from rtplan.mdp import MDP
    from rtplan.mdp.explicit import RewardStructure
    mdp = model.mdp
    first = mdp.row_start[:-1]
    rows = mdp.select_rows(first)
    n = mdp.n_states
    chain = MDP(row_start=np.arange(n + 1), row_action=np.zeros(n, dtype=np.int64),
                indptr=rows.indptr, indices=rows.indices, data=rows.data,
                entry_reward=rows.entry_reward, gamma=1.0, initial=0, labels=mdp.labels,
                action_names=("a",))
    rewards = {name: RewardStructure(state=r.state,
                                     choice=None if r.choice is None else r.choice[first])
               for name, r in model.rewards.items()}
    return dataclasses.replace(model, mdp=chain, rewards=rewards, kind="dtmc")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--states", type=int, default=20_000)
    parser.add_argument("--quiet", action="store_true",
                        help="no progress bar on stderr (none either where it is no terminal)")
    args = parser.parse_args(argv)
    import stormpy

    from rtplan import compile_episodic, load_model
    from rtplan.mdp.constrained import lagrangian, pareto_front
    from rtplan.mdp.io.drn import write_drn
    from rtplan.mdp.props.ast import Filter
    from rtplan.mdp.props.check import Numerics, check
    from rtplan.mdp.props.filters import check_filter
    from rtplan.mdp.props.parse import parse_any, parse_property
    from rtplan.output.progress import Progress
    from rtplan.pwd.exported import explicit_model
    COARSE = Numerics("auto", 1e-6)      # Storm's default precision, proven here

    model = load_model("yuan2021")
    query = 'Pmax=? [F "stopped"]'
    folder = Path(tempfile.mkdtemp())
    drn = folder / "m.drn"
    drn.write_text(write_drn(explicit_model(model, reward_set="R1")))
    rows = []

    def ours_query():
        return check(explicit_model(model, reward_set="R1"), parse_property(query)).value

    def storm_query():
        built = stormpy.build_model_from_drn(str(drn))
        result = stormpy.model_checking(built, stormpy.parse_properties(query)[0])
        return result.get_value(built.initial_states[0])

    from rtplan.checking.kernel import check_kernel, kernel_model

    def kernel_query():
        return check_kernel(kernel_model(model, "R1"), parse_property(query)).value

    t_storm, v_storm = best(storm_query, args.repeat)
    t_kernel, v_kernel = best(kernel_query, args.repeat)
    rows.append(("a property, round kernel (build+check)", t_kernel, t_storm, v_kernel, v_storm))
    t_ours, v_ours = best(ours_query, args.repeat)
    rows.append(("a property, unrolled (build + check)", t_ours, t_storm, v_ours, v_storm))

    aug = compile_episodic(model, "R1")
    built = stormpy.build_model_from_drn(str(drn))

    def storm_multi(text):
        result = stormpy.model_checking(built, stormpy.parse_properties(text)[0])
        return result

    from rtplan.pwd.batch import scalarised_solver

    def structured():          # what `rtplan solve --constraint` and `rtplan pareto` use
        return scalarised_solver(aug, aug.mdp.reward, aug.stop_step, 1.0)

    t_ours, c = best(lambda: lagrangian(aug.finite, aug.mdp.reward, aug.stop_step, 0.36,
                                        gamma=1.0, best=structured()), args.repeat)
    t_storm, r = best(lambda: storm_multi(
        'multi(R{"R1"}max=? [C<=50], P<=0.36 [F "stopped"])'), 1)
    rows.append(("constrained optimum (no build)", t_ours, t_storm, c.value,
                 r.get_value(built.initial_states[0])))
    t_ours, front = best(lambda: pareto_front(aug.finite, aug.mdp.reward, aug.stop_step,
                                              gamma=1.0, best=structured()),
                         args.repeat)
    t_storm, _ = best(lambda: storm_multi(
        'multi(R{"R1"}max=? [C<=50], Pmin=? [F "stopped"])'), 1)
    rows.append((f"Pareto front ({len(front)} vertices)", t_ours, t_storm, None, None))

    sound = stormpy.environments.sound()        # at rtplan's precision, 1e-9
    sound.solver().min_max().precision = stormpy.Rational(1e-9)
    imported = []

    def time_imported(name, model, queries, bar):
        """Each query on ``model`` by rtplan (1e-9 and 1e-6) and Storm (default, sound),
        parsing excluded; a row each in ``imported``, a tick of ``bar`` each."""
        path = folder / "imported.drn"
        path.write_text(write_drn(model))
        built = stormpy.build_model_from_drn(str(path))
        for text in queries:
            prop = parse_any(text)
            ours = check_filter if isinstance(prop, Filter) else check
            ours(model, prop)                       # numba's cache loaded, not timed
            storm_prop = stormpy.parse_properties(text)[0]

            def storm_check(env=None, storm_prop=storm_prop, prop=prop):
                if isinstance(prop, Filter):
                    # stormpy leaves the filter to its caller (as Storm's command line
                    # applies it): every state's value, then its result's own reduction
                    kwargs = {} if env is None else {"environment": env}
                    found = stormpy.model_checking(built, storm_prop,
                                                   only_initial_states=False, **kwargs)
                    return getattr(found, REDUCE[prop.op])()
                found = stormpy.model_checking(built, storm_prop, environment=env) \
                    if env is not None else stormpy.model_checking(built, storm_prop)
                return found.get_value(built.initial_states[0])
            (t_ours, found), (t_coarse, _), (t_storm, v_storm), (t_sound, v_sound) = \
                interleaved((lambda prop=prop, ours=ours: ours(model, prop),
                             lambda prop=prop, ours=ours: ours(model, prop, numerics=COARSE),
                             storm_check, lambda f=storm_check: f(sound)), args.repeat)
            imported.append((f"{text}, {name}", t_ours, t_coarse, t_storm, t_sound, found,
                             v_storm, v_sound))
            bar()

    reach = ('Pmax=? [F "goal"]', 'Pmin=? [F "goal"]')
    rewards = ('R{"r"}max=? [F "done"]', 'R{"r"}min=? [F "done"]',
               'R{"r"}max=? [Cdiscount=0.99]')
    big = random_mdp(args.states, 0.2)
    layers = layered_mdp(args.states // 50, 50)
    # (row name, the model, made when its turn comes, its queries)
    suites = [
        (f"{args.states} states, 1% traps", lambda: random_mdp(args.states, 0.01), reach),
        # a filter over every state (Storm's side reduces the values it returns for all
        # states)
        (f"{args.states} states, 20% traps", lambda: big,
         reach + ('filter(avg, Pmax=? [F "goal"], true)',)),
        # expected rewards on the 20 % model (every path ends in a goal or a trap)
        (f"{args.states} states", lambda: rewarded(big),
         rewards + ('filter(max, R{"r"}min=? [F "done"], true)',)),
        # the forms of the end components and the nested ones, on the same 20 % model; the
        # reward until absorbed; the long-run forms of its chain (each state's first
        # choice); the minimum with end components of reward 0
        (f"{args.states} states", lambda: until_absorbed(big),
         ('R{"r"}max=? [LRA]', 'R{"r"}min=? [LRA]', 'R{"r"}max=? [I=100]',
          'Pmax=? [F Pmin>=0.5 [F "done"]]', 'R{"c"}max=? [C]', 'R{"c"}min=? [C]')),
        # on the chain every bottom component is a trap, so "done" holds in all of them (the
        # graph settles S) and "half" in half of them (S is the chance to end in one)
        (f"{args.states} states, its chain", lambda: chain_of(until_absorbed(big)),
         ('S=? ["done"]', 'S=? ["half"]', 'R{"r"}=? [S]', 'R{"c"}=? [C]')),
    ]
    if args.states <= 100_000:
        # up to 10^5 states: there one block of 24,725 states leaks 2.6e-4 a sweep under
        # the minimum, and each of Storm's engines takes 31-51 s to check it (rtplan 1.6-2.6 s:
        # the block iterated 256 sweeps more, then solved by GMRES, its bounds proven in
        # 294 sweeps in all)
        suites.append((f"{args.states} states, clusters of 10",
                       lambda: clustered_mdp(args.states), ('R{"z"}min=? [F "goal"]',)))
    suites += [(f"{args.states // 50} layers of 50", lambda: layers, reach),
               (f"{args.states // 50} layers of 50", lambda: rewarded(layers), rewards)]
    with Progress(sum(len(queries) for _, _, queries in suites), "imported MDPs",
                  enabled=False if args.quiet else None) as bar:
        for name, make, queries in suites:
            time_imported(name, make(), queries, bar)

    def process(cmd):
        return best(lambda: subprocess.run(cmd, capture_output=True, check=True), args.repeat)[0]
    # Python keeps compiled bytecode beside the sources after a first run, as numpy's and
    # scipy's installed copies have it from the start; where PYTHONDONTWRITEBYTECODE forbids
    # that (as on the CI host), rtplan's own would be compiled anew in every process
    import rtplan
    subprocess.run([sys.executable, "-m", "compileall", "-q", str(Path(rtplan.__file__).parent)],
                   check=True)
    floor = process([sys.executable, "-c", "import numpy, scipy"])
    whole = process([sys.executable, "-m", "rtplan", "check", query])

    print(f"{'what':38s} {'rtplan s':>9s} {'storm s':>9s} {'ratio':>7s}  values")
    ok = True
    for name, ours, theirs, a, b in rows:
        agree = "" if a is None else (f"{a:.10f} vs {b:.10f}")
        if a is not None:
            ok &= abs(a - b) <= 1e-6 * max(1.0, abs(b))
        print(f"{name:38s} {ours:9.3f} {theirs:9.3f} {theirs / ours:6.1f}x  {agree}")
    print("\nimported MDP (parsing excluded). rtplan at its default precision 1e-9, proven,"
          " against Storm's sound engine at 1e-9 and its default one (1e-6, relative, not "
          "proven); and rtplan at 1e-6 (proven) against that default one")
    print(f"{'':48s} {'rtplan s':>8s} {'1e-6 s':>7s} {'storm s':>8s} {'sound s':>8s} "
          f"{'ratios: sound':>13s} {'default':>7s} {'1e-6':>5s}  rtplan [lower, upper]; "
          "Storm, sound")
    for name, ours, coarse, theirs, sound_t, found, a, b in imported:
        ok &= found.lower - 1e-6 * max(1.0, abs(b)) <= b <= found.upper + 1e-6 * max(1.0, abs(b))
        print(f"{name:48s} {ours:8.3f} {coarse:7.3f} {theirs:8.3f} {sound_t:8.3f} "
              f"{sound_t / ours:12.2f}x {theirs / ours:6.2f}x {theirs / coarse:4.2f}x  "
              f"[{found.lower:.9f}, {found.upper:.9f}]; {a:.9f}, {b:.9f}")
    print(f"\nprocess: rtplan check {whole:.3f} s, python -c 'import numpy, scipy' {floor:.3f} s: "
          f"{whole / floor:.2f}x (target <= 1.6x)")
    print("targets: a property >= 30x Storm's build + check; constrained and Pareto >= 100x "
          "Storm's multi-objective queries; an imported MDP no slower than 2x Storm "
          "(ratio >= 0.5)")
    print("values agree" if ok else "VALUES DIFFER")
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
