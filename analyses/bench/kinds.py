"""Benchmark: memory-trigger kinds, the robot choosing which to offer, beside one kind and
beside Storm on the same DRN, in one run.

A random 72-state model (factors 3 x 3 x 2 x 4, dense rows, six actions), 50 rounds and
``--triggers`` triggers: once with one kind, once with three kinds of their own tables and the
robot choosing the kind it offers with the choice. For each, best of ``--repeat``: rtplan's
structured kernel (compile the structure + one sweep: V*, P(stop), P_min, P_max) and its generic
engine (compile + backward induction + P_min/P_max); and for the three-kind model Storm's build
of the unrolled DRN + the same queries (Pmax/Pmin F "stopped", Rmax discounted).

    python analyses/bench/kinds.py [--repeat 5] [--triggers 4] [--no-storm]
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from shapes import random_model, timed  # noqa: E402


def with_kinds(model, n_kinds: int, seed: int):
    """``model`` with ``n_kinds`` trigger kinds of their own random tables, robot-chosen."""
    import dataclasses

    from rtplan.model.kinds import Kinds, whole_space
    from rtplan.model.rewards import RewardTerms
    rng = np.random.default_rng(seed)
    base, S, A = model.space, model.n_states, model.n_actions
    names = tuple(f"kind{j}" for j in range(n_kinds))
    space = whole_space(base, names)
    tables = np.zeros((A, n_kinds * S, n_kinds * S))
    for j in range(n_kinds):
        block = slice(j * S, (j + 1) * S)
        tables[:, block, block] = model.transitions if j == 0 else \
            rng.dirichlet(np.ones(S), size=(A, S))
    kinds = Kinds(names=names, next="robot", first=0, probabilities=None,
                  change_to=np.arange(n_kinds) * S + model.change_to, base=base,
                  families=tuple((None, ()) for _ in names))
    from rtplan.model.rules import condition_mask
    rules = {"bad": condition_mask("f1 = L0 or f2 = L1", space),
             "good": condition_mask("f0 = L2", space)}
    terms = model.reward_terms
    for array in (tables, *rules.values()):
        array.setflags(write=False)
    return dataclasses.replace(
        model, name=f"{model.name}-{n_kinds}-kinds", space=space, transitions=tables,
        choice=np.tile(model.choice[:1], (n_kinds * S, 1)), kinds=kinds, rules=rules,
        reward_terms=RewardTerms(per_level=terms.per_level, per_action=terms.per_action,
                                 tables=terms.tables, sets=terms.sets))


def structured(model):
    from rtplan.pwd.batch import Shape, solve_models
    return solve_models(Shape.of_model(model), [model])


def solve(model):
    from rtplan.mdp import backward_induction
    from rtplan.pwd.evaluate import stop_bounds
    from rtplan.pwd.forms import compile_episodic
    aug = compile_episodic(model)
    bi = backward_induction(aug.mdp, aug.horizon)
    return aug, float(bi.values[0, aug.mdp.initial]), stop_bounds(aug)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--triggers", type=int, default=4)
    parser.add_argument("--no-storm", action="store_true")
    args = parser.parse_args(argv)
    one = random_model((3, 3, 2, 4), 50, args.triggers, seed=4)
    three = with_kinds(one, 3, seed=5)
    solve(one), structured(one), structured(three)         # warm the compiled loops
    t_one, _, (aug1, v1, b1) = timed(args.repeat, lambda: solve(one))
    t_three, _, (aug3, v3, b3) = timed(args.repeat, lambda: solve(three))
    s_one, _, f1 = timed(args.repeat, lambda: structured(one))
    s_three, _, f3 = timed(args.repeat, lambda: structured(three))
    print(f"72 PwD states, 50 rounds, {args.triggers} triggers; best of {args.repeat}")
    print(f"{'model':28s} {'kernel states':>13s} {'entries':>10s} {'structured ms':>13s} "
          f"{'generic ms':>10s}  value, P_min, P_max (both paths agree)")
    for name, aug, s, t, v, b, f in (("one kind", aug1, s_one, t_one, v1, b1, f1),
                                     ("three kinds, robot-chosen", aug3, s_three, t_three, v3,
                                      b3, f3)):
        same = np.allclose([f.value[0], f.p_min[0], f.p_max[0]], [v, b.p_min, b.p_max],
                           atol=1e-9)
        print(f"{name:28s} {aug.n_states:13d} {aug.mdp.indices.size:10d} {1e3 * s:13.2f} "
              f"{1e3 * t:10.1f}  {v:.6f}, {b.p_min:.6f}, {b.p_max:.6f} ({same})")
    print(f"three kinds / one kind: structured {s_three / s_one:.2f}x, generic "
          f"{t_three / t_one:.2f}x (target <= 3.5x)")
    if args.no_storm:
        return 0
    import stormpy

    from rtplan.mdp.io.drn import write_drn
    from rtplan.pwd.exported import explicit_model
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "m.drn"
        start = time.perf_counter()
        path.write_text(write_drn(explicit_model(three, reward_set=three.default_reward)))
        print(f"(the DRN export, not counted: {time.perf_counter() - start:.1f} s, "
              f"{path.stat().st_size / 2**20:.0f} MB)")
        queries = ['Pmax=? [F "stopped"]', 'Pmin=? [F "stopped"]',
                   f'R{{"{three.default_reward}"}}max=? [Cdiscount={three.episode.gamma!r}]']
        props = [stormpy.parse_properties(q)[0] for q in queries]

        def build_and_check():
            built = stormpy.build_model_from_drn(str(path))
            return [stormpy.model_checking(built, p).get_value(built.initial_states[0])
                    for p in props]

        t_storm, _, values = timed(max(1, args.repeat // 2), build_and_check)
    agree = np.allclose(values, [b3.p_max, b3.p_min, v3], atol=1e-5)
    print(f"Storm build + check: {t_storm:.2f} s, {t_storm / s_three:.0f}x rtplan's structured "
          f"kernel, {t_storm / t_three:.0f}x its generic engine (target >= 30x); values agree "
          f"to 1e-5: {agree}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
