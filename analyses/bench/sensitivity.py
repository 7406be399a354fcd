"""Benchmark: the uncertainty section's batched solver against one exact solve per drawn model.

Draws N models of the bundled model (rows ~ Dirichlet(C x nominal row)) and solves each
exactly: rtplan's batched kernel (one backward sweep per model computing the optimum, P(stop)
under it, the nominal strategy's value and the first-round strategy), against the generic
path (compile + backward induction + two exact evaluations) on a few of the same models,
scaled per model. Prints the times, the ratio and that the answers agree.

    python analyses/bench/sensitivity.py [--samples 10000] [--generic 20]
"""

from __future__ import annotations

import argparse
import dataclasses
import time

import numpy as np


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, default=10_000)
    parser.add_argument("--concentration", type=float, default=50.0)
    parser.add_argument("--generic", type=int, default=20)
    args = parser.parse_args(argv)
    from rtplan import load_model
    from rtplan.pwd.evaluate import evaluate
    from rtplan.pwd.exact import solve_exact
    from rtplan.sensitivity.sampling import draw, sample_models
    model = load_model("yuan2021")
    nominal = solve_exact(model, "R1")
    at_k = nominal.decision_k()
    start = time.perf_counter()
    sample_models(nominal.aug, nominal.solution, at_k, 10, args.concentration, 0)
    warm = time.perf_counter() - start
    start = time.perf_counter()
    s = sample_models(nominal.aug, nominal.solution, at_k, args.samples, args.concentration, 1)
    batched = time.perf_counter() - start

    rng = np.random.default_rng(np.random.SeedSequence(1).spawn(1)[0])
    drawn = draw(model.transitions, args.concentration, args.generic, rng).transpose(0, 2, 1, 3)
    start = time.perf_counter()
    worst = 0.0
    for b in range(args.generic):
        exact = solve_exact(dataclasses.replace(model, transitions=drawn[b]), "R1")
        there = evaluate(exact.aug, nominal.solution.policy).value
        worst = max(worst, abs(exact.value - s.value[b]), abs(there - s.nominal_value[b]))
    generic = (time.perf_counter() - start) / args.generic

    print(f"first call (kernel from the on-disk cache, or compiled): {warm:.2f} s")
    print(f"batched: {args.samples} models in {batched:.2f} s "
          f"({batched / args.samples * 1e3:.2f} ms each; target 10,000 in <= 10 s)")
    print(f"generic exact path: {generic * 1e3:.1f} ms per model "
          f"(~{generic * args.samples:.0f} s for {args.samples}); "
          f"ratio {generic * args.samples / batched:.0f}x")
    print(f"largest difference on the {args.generic} shared models: {worst:.2e}")
    return 0 if worst < 1e-8 else 1


if __name__ == "__main__":
    raise SystemExit(main())
