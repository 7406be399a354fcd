"""Benchmark: rtplan's exact solve on person models of growing shape, beside Storm on the same
DRN, in one run.

Models: the bundled one (18 states, its own episode), and random models whose factors are the
paper's three (3 x 3 x 2) and then one factor more each time (x 4, x 3, x 3): 18, 72, 216 and
648 PwD states, every transition row dense (as the bundled model's), six actions, a bad-moment
rule over two factors, reward terms per level of every factor and per action on the first.
The 18-state one has the bundled episode (50 rounds, 15 triggers); the larger ones fewer rounds
and triggers (:data:`SIZES`), so that every unrolled DRN stays within some 150 MB for Storm to
read. The time per entry and round is what compares across sizes.

Per model:

* rtplan: the structured kernel (:func:`rtplan.pwd.batch.Shape.of_model` and
  :func:`~rtplan.pwd.batch.solve_models`: compile the structure and one sweep computing V*,
  P(stop), P_min and P_max), best of ``--repeat``; and that time per transition entry per
  round: over the entries of the rows the kernel applies in each round (those of the states
  active in it: reachable from the start, or from a state whose first-round action is
  reported), against the bundled model's. The unrolled model's entries (the rows reachable
  from the start only, what Storm reads) are shown beside;
* Storm (stormpy): read the DRN of the unrolled model and check Pmax/Pmin F "stopped" and
  R max Cdiscount, in one go (build + check), and the three queries alone on the model already
  built.

Prints the table, the ratios and whether the values agree.

    python analyses/bench/shapes.py [--repeat 5] [--no-storm]
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path
from types import MappingProxyType

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from solve import best_of as timed  # noqa: E402  (min, median, last answer of a few runs)

# (levels per factor, rounds, triggers): the episode shrinks as the rows grow, so that every
# unrolled DRN holds a few million entries (the largest some 150 MB for Storm to read)
SIZES = (((3, 3, 2), 50, 15), ((3, 3, 2, 4), 20, 4), ((3, 3, 2, 4, 3), 10, 2),
         ((3, 3, 2, 4, 3, 3), 4, 1))
ACTIONS = ("easy", "moderate", "difficult", "repeat", "explain", "comfort")


def random_model(sizes: tuple[int, ...], rounds: int, triggers: int, seed: int):
    """A model of factors f0..fn with ``sizes`` levels, dense random rows."""
    from rtplan.model import EpisodeSettings, Factor, PwdModel, Space
    from rtplan.model.rewards import RewardTerms
    from rtplan.model.rules import condition_mask
    rng = np.random.default_rng(seed)
    space = Space.product(tuple(Factor(f"f{i}", tuple(f"L{j}" for j in range(n)))
                                for i, n in enumerate(sizes)))
    S, A = space.n_states, len(ACTIONS)
    transitions = rng.dirichlet(np.ones(S), size=(A, S))
    choice = np.tile([0.3, 0.4, 0.3], (S, 1))
    rules = {"bad": condition_mask("f1 = L0 or f2 = L1", space),
             "good": condition_mask("f0 = L2", space)}
    per_level = {f.name: rng.normal(0, 2, len(f.levels)) for f in space.factors}
    per_action = {"R": {"f0": rng.normal(0, 2, (A + 1, sizes[0]))}}
    for array in (transitions, choice, *rules.values(), *per_level.values(),
                  per_action["R"]["f0"]):
        array.setflags(write=False)
    terms = RewardTerms(per_level=MappingProxyType(per_level),
                        per_action=MappingProxyType({"R": MappingProxyType(per_action["R"])}),
                        tables=MappingProxyType({}), sets=("R",))
    return PwdModel(name=f"random-{S}", source="analyses/bench/shapes.py", description="",
                    space=space, initial=0, actions=ACTIONS, forced_action="choice",
                    transitions=transitions, choice=choice, reward_terms=terms,
                    default_reward="R", stop_reward=0.0,
                    episode=EpisodeSettings(rounds, triggers, 2, 0.95),
                    rules=MappingProxyType(rules), good_rule="good", good_measure="good",
                    change_to=0)


def measure(model, repeat: int, storm: bool) -> dict:
    from rtplan.mdp.io.drn import write_drn
    from rtplan.pwd.batch import Shape, solve_models
    from rtplan.pwd.exported import explicit_model
    from rtplan.pwd.forms import compile_episodic

    def ours():
        return solve_models(Shape.of_model(model), [model])

    best, median, solution = timed(repeat, ours)
    shape = Shape.of_model(model)
    active, lay = shape.active, shape.layout
    applied = int(active[:, lay.decision_states].sum()) * model.n_actions * model.n_states \
        + int(active[:, shape.forced].sum()) * shape.forced_targets.shape[1]
    aug = compile_episodic(model)
    unrolled = aug.unroll()
    row = {"states": model.n_states, "kernel states": aug.n_states, "kernel rows": aug.mdp.n_rows,
           "kernel entries": int(aug.mdp.indices.size), "rounds": aug.horizon,
           "triggers": model.episode.max_triggers,
           "unrolled entries": int(unrolled.indices.size), "applied entries": applied,
           "rtplan s": best, "rtplan median s": median,
           "per entry-round ns": 1e9 * best / applied,
           "value": float(solution.value[0]), "p_min": float(solution.p_min[0]),
           "p_max": float(solution.p_max[0])}
    if not storm:
        return row
    import stormpy
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "m.drn"
        path.write_text(write_drn(explicit_model(model, reward_set=model.default_reward)))
        queries = ['Pmax=? [F "stopped"]', 'Pmin=? [F "stopped"]',
                   f'R{{"{model.default_reward}"}}max=? [Cdiscount={model.episode.gamma!r}]']
        props = [stormpy.parse_properties(q)[0] for q in queries]

        def check(built):
            return [stormpy.model_checking(built, p).get_value(built.initial_states[0])
                    for p in props]

        def build_and_check():
            return check(stormpy.build_model_from_drn(str(path)))

        runs = max(1, repeat // 2)
        row["storm build+check s"], _, values = timed(runs, build_and_check)
        built = stormpy.build_model_from_drn(str(path))
        row["storm check s"], _, _ = timed(runs, lambda: check(built))
    row["storm agrees"] = bool(np.allclose(values, [row["p_max"], row["p_min"], row["value"]],
                                           atol=1e-5))
    return row


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--no-storm", action="store_true")
    args = parser.parse_args(argv)
    from rtplan import load_model
    print("warming up the compiled kernels ...", file=sys.stderr)
    measure(random_model(SIZES[0][0], 3, 1, 0), 1, storm=False)
    rows = [("bundled yuan2021", measure(load_model("yuan2021"), args.repeat, not args.no_storm))]
    for sizes, rounds, triggers in SIZES:
        model = random_model(sizes, rounds, triggers, seed=len(sizes))
        print(f"{model.n_states} states ...", file=sys.stderr)
        rows.append((" x ".join(map(str, sizes)), measure(model, args.repeat,
                                                          not args.no_storm)))
    base = rows[0][1]["per entry-round ns"]
    head = (f"{'model':22s} {'S':>4s} {'T':>3s} {'M':>3s} {'kernel':>7s} {'rows':>7s} "
            f"{'entries':>9s} {'applied':>9s} {'unrolled':>9s} {'rtplan ms':>9s} "
            f"{'ns/entry':>8s} {'vs bundled':>10s}")
    if not args.no_storm:
        head += f" {'Storm b+c s':>11s} {'ratio':>6s} {'Storm chk s':>11s} {'ratio':>6s}  agree"
    print(f"times best of {args.repeat}; T rounds, M triggers, choice after 2 bad moments; "
          "entries: the kernel's transition entries; applied: those of the rows the kernel "
          "applies, summed over the rounds; unrolled: the unrolled model's (Storm's DRN)")
    print(head)
    worst = {"entry": 0.0, "build": np.inf, "check": np.inf}
    for name, r in rows:
        per = r["per entry-round ns"] / base
        line = (f"{name:22s} {r['states']:4d} {r['rounds']:3d} {r['triggers']:3d} "
                f"{r['kernel states']:7d} {r['kernel rows']:7d} "
                f"{r['kernel entries']:9d} {r['applied entries']:9d} {r['unrolled entries']:9d} "
                f"{1e3 * r['rtplan s']:9.2f} {r['per entry-round ns']:8.2f} {per:9.2f}x")
        worst["entry"] = max(worst["entry"], per)
        if "storm check s" in r:
            build, check = r["storm build+check s"] / r["rtplan s"], \
                r["storm check s"] / r["rtplan s"]
            worst["build"], worst["check"] = min(worst["build"], build), \
                min(worst["check"], check)
            line += (f" {r['storm build+check s']:11.3f} {build:5.0f}x "
                     f"{r['storm check s']:11.3f} {check:5.0f}x  {r['storm agrees']}")
        print(line)
    print(f"\ntargets: time per entry-round within 1.5x of the bundled model's: worst "
          f"{worst['entry']:.2f}x"
          + ("" if args.no_storm else
             f"; >= 30x Storm's build + check: worst {worst['build']:.0f}x; >= 10x Storm's "
             f"check alone: worst {worst['check']:.0f}x"))
    return 0


if __name__ == "__main__":
    sys.exit(main())
