"""Benchmark: `rtplan explain` on the bundled model, beside the greedy fit (dtControl's approach)
in one run.

Per depth 1, 2, 3: the branch and bound's time, whether it proved its rule the best of its
depth (and the gap left at the time limit), its value against the greedy fit's of the same
depth; then the default command's whole run (up to the smallest rule within 1 %), timed as a
user runs it. Targets (issue 25): depths 1 and 2 proven within 10 s, depth 3 proven or its gap
reported within 60 s, the default command within 30 s.

    python analyses/bench/explain.py [--time-limit 60]
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import time


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--time-limit", type=float, default=60.0,
                        help="seconds for the depth-3 search (default 60)")
    args = parser.parse_args()
    from rtplan.explain.cells import Cells, candidate_tests
    from rtplan.explain.report import _optimal_cells
    from rtplan.explain.search import Search
    from rtplan.model import load_model
    from rtplan.pwd.forms import compile_episodic
    aug = compile_episodic(load_model())
    cells = Cells.of(aug)
    search = Search(cells, candidate_tests(cells))
    target, weight = _optimal_cells(cells)
    optimum = search.free_bound
    print(f"bundled model, {len(search.tests)} tests, optimum {optimum:.6g}")
    print(f"{'depth':>5} {'seconds':>8} {'proven':>7} {'value':>9} {'gap':>8} {'greedy':>9} "
          f"{'bounds':>7}")
    previous: list = []
    total = 0.0
    for depth in (1, 2, 3):
        began = time.perf_counter()
        greedy = search.greedy(target, weight, depth)
        start = [search.improved(greedy), *[search.improved(search.grown(t, depth))
                                            for t in previous]]
        found = search.best_of_depth(depth, start, args.time_limit if depth == 3 else 600)
        seconds = time.perf_counter() - began
        total += seconds if depth < 3 else 0.0
        previous = [found.rule.tree]
        print(f"{depth:>5} {seconds:>8.1f} {'yes' if found.proven else 'no':>7} "
              f"{found.value:>9.5g} {found.bound - found.value:>8.3g} "
              f"{search.score(greedy)[0]:>9.5g} {found.bounds:>7}")
    print(f"depths 1 and 2 together: {total:.1f} s (target <= 10 s)")
    began = time.perf_counter()
    subprocess.run([sys.executable, "-m", "rtplan.cli.main", "explain", "--quiet"], check=True,
                   stdout=subprocess.DEVNULL)
    print(f"the default command (rtplan explain): {time.perf_counter() - began:.1f} s "
          f"(target <= 30 s)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
