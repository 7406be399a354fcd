"""Benchmark: rtplan's exact solve of the episodic model against its peers, in one run.

For the bundled model (or --model), on the same compiled arrays:

* rtplan: compile + backward induction + P_min/P_max + exact evaluation (the generic sparse
  path), and the structured path of rtplan.pwd.batch (compile the structure + one compiled sweep
  computing the same numbers), and that sweep alone on a structure already compiled (what a
  sweep or a re-solve after a knob moves pays);
* stormpy: explicit build of the unrolled MDP + the same queries
  (Pmax/Pmin F "stopped", R max Cdiscount), the way a Storm user gets these numbers; the
  unrolling itself (rtplan's, the export Storm reads) is timed apart and not counted;
* quantecon: DiscreteDP (state-action pairs, sparse) + backward_induction on the kernel;
* pymdptoolbox: FiniteHorizon on the kernel (dense, missing actions padded with a copy);
* the whole ``rtplan solve --exact --json`` process against a bare
  ``python -c "import numpy, scipy"``.

Prints the times, the ratios and whether the values agree.

    python analyses/bench/solve.py [--model yuan2021] [--repeat 7]
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "tests"))


def best_of(repeat: int, fn):
    times, out = [], None
    for _ in range(repeat):
        start = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - start)
    return min(times), statistics.median(times), out


def rtplan_solve(model):
    from rtplan import compile_model
    from rtplan.mdp import backward_induction
    from rtplan.pwd.evaluate import evaluate, stop_bounds
    aug = compile_model(model)
    bi = backward_induction(aug.mdp, aug.horizon)
    bounds = stop_bounds(aug)
    ev = evaluate(aug, bi.policy)
    return aug, bi.values[0, aug.mdp.initial], bounds, ev


def structured_solve(model):
    from rtplan.pwd.batch import Shape, solve_models
    return solve_models(Shape.of_model(model), [model])


def storm_solve(aug, unrolled):
    from helpers import storm_mdp, storm_value
    storm = storm_mdp(unrolled)
    return (storm_value(storm, 'Pmax=? [F "stopped"]'), storm_value(storm, 'Pmin=? [F "stopped"]'),
            storm_value(storm, f'R{{"r"}}max=? [Cdiscount={aug.mdp.gamma!r}]'))


def quantecon_solve(aug):
    from quantecon.markov import DiscreteDP, backward_induction
    mdp = aug.mdp
    ddp = DiscreteDP(mdp.reward, mdp.csr(), mdp.gamma, mdp.row_state, mdp.row_action + 1)
    vs, _ = backward_induction(ddp, aug.horizon)
    return vs[0, mdp.initial]


def pymdptoolbox_solve(aug):
    import mdptoolbox.mdp
    mdp = aug.mdp
    n, width = mdp.n_states, int(np.diff(mdp.row_start).max())
    dense = mdp.csr().toarray()
    P = np.empty((width, n, n))
    R = np.empty((n, width))
    for a in range(width):       # a state's a-th row, or its first row where it has fewer
        rows = np.where(np.diff(mdp.row_start) > a, mdp.row_start[:-1] + a, mdp.row_start[:-1])
        P[a] = dense[rows]
        R[:, a] = mdp.reward[rows]
    fh = mdptoolbox.mdp.FiniteHorizon(P, R, mdp.gamma, aug.horizon)
    fh.run()
    return fh.V[mdp.initial, 0]


def process_time(argv, repeat):
    """Best and median wall time of a whole process. Byte-code caching is on, as on a user's
    machine (pip writes the .pyc files at install), even where the shell turned it off."""
    env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}

    def run():
        subprocess.run(argv, check=True, stdout=subprocess.DEVNULL, env=env)
    run()
    return best_of(repeat, run)[:2]


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--model", default="yuan2021")
    parser.add_argument("--repeat", type=int, default=7)
    args = parser.parse_args(argv)
    from rtplan import load_model
    model = load_model(args.model)

    rows = []
    t_rt, m_rt, (aug, value, bounds, ev) = best_of(args.repeat, lambda: rtplan_solve(model))
    rows.append(("rtplan compile+solve (BI, P_min/max, evaluation)", t_rt, m_rt, "1"))
    t_sp, m_sp, fast = best_of(args.repeat, lambda: structured_solve(model))
    rows.append(("rtplan structured: compile structure + sweep", t_sp, m_sp,
                 f"{t_sp / t_rt:.2f}x"))
    from rtplan.pwd.batch import Shape, solve_models
    shape = Shape.of_model(model)
    t_sw, m_sw, _ = best_of(args.repeat, lambda: solve_models(shape, [model]))
    rows.append(("rtplan structured: sweep alone (structure kept)", t_sw, m_sw,
                 f"{t_sw / t_rt:.2f}x"))
    from rtplan.mdp import backward_induction
    t_bi, m_bi, _ = best_of(args.repeat, lambda: backward_induction(aug.mdp, aug.horizon))
    rows.append(("rtplan backward induction alone", t_bi, m_bi, f"{t_bi / t_rt:.2f}x"))
    t_un, m_un, unrolled = best_of(max(1, args.repeat // 3), aug.unroll)
    rows.append(("rtplan unroll (the explicit MDP Storm reads)", t_un, m_un,
                 f"{t_un / t_rt:.1f}x"))
    t_st, m_st, storm = best_of(max(1, args.repeat // 3), lambda: storm_solve(aug, unrolled))
    rows.append(("stormpy explicit build + 3 queries", t_st, m_st, f"{t_st / t_rt:.0f}x"))
    t_qe, m_qe, qe_value = best_of(max(1, args.repeat // 3), lambda: quantecon_solve(aug))
    rows.append(("quantecon DiscreteDP + backward_induction (BI only)", t_qe, m_qe,
                 f"{t_qe / t_rt:.2f}x"))
    t_mt, m_mt, mt_value = best_of(1, lambda: pymdptoolbox_solve(aug))
    rows.append(("pymdptoolbox FiniteHorizon (dense)", t_mt, m_mt, f"{t_mt / t_rt:.0f}x"))

    floor = process_time([sys.executable, "-c", "import numpy, scipy"], args.repeat)
    cli = process_time([sys.executable, "-m", "rtplan", "solve", "--exact", "--json",
                        "--model", args.model], args.repeat)
    rows.append(('process: python -c "import numpy, scipy"', *floor, "1"))
    rows.append(("process: rtplan solve --exact --json", *cli, f"{cli[0] / floor[0]:.2f}x"))

    print(f"model {model.name}: {aug.n_states} kernel states, {int(aug.layers.sum())} "
          f"(round, state) pairs reachable, horizon {aug.horizon}\n")
    print(f"{'what':52s} {'best s':>9s} {'median s':>9s}  ratio to rtplan / floor")
    for name, best, median, ratio in rows:
        print(f"{name:52s} {best:9.4f} {median:9.4f}  {ratio}")

    checks = {"storm Pmax": (storm[0], bounds.p_max), "storm Pmin": (storm[1], bounds.p_min),
              "storm value": (storm[2], value), "quantecon value": (qe_value, value),
              "pymdptoolbox value": (mt_value, value),
              "structured value": (float(fast.value[0]), value),
              "structured Pmax": (float(fast.p_max[0]), bounds.p_max),
              "structured P(stop)": (float(fast.p_target[0]), ev.p_stop)}
    print()
    ok = True
    for name, (theirs, ours) in checks.items():
        agree = abs(theirs - ours) <= 1e-6 * max(1.0, abs(ours))
        ok &= agree
        verdict = "agree" if agree else "DIFFER"
        print(f"{name:20s} theirs {theirs:.10f}  rtplan {ours:.10f}  {verdict}")
    print(f"\ntargets: compile+solve >= 30x faster than stormpy: generic {t_st / t_rt:.0f}x, "
          f"structured {t_st / t_sp:.0f}x "
          f"({'met' if t_st / t_sp >= 30 else 'NOT met'}); whole process <= 1.5x the floor: "
          f"{cli[0] / floor[0]:.2f}x ({'met' if cli[0] / floor[0] <= 1.5 else 'NOT met'})")
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
