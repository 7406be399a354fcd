"""Benchmark: a 10,000-point solve sweep on this machine, with the local executor.

Writes a study of N points (Sobol' draws over two knobs and a reward weight of the bundled
model; analysis ``solve``), runs ``rtplan sweep`` on it as a user would (a fresh folder, every
core), and prints the wall time, the time per point and the target (10,000 points <= 30 s).
It then checks a few rows against ``solve_exact`` on the same points.

    python analyses/bench/sweep.py [--points 10000] [--workers 2]
"""

from __future__ import annotations

import argparse
import csv
import subprocess
import sys
import tempfile
import time
from pathlib import Path

STUDY = """
[study]
name = "bench"
design = "sobol"
samples = {points}
[ranges]
knobs.rel_easy = [0.0, 1.0]
knobs.stay_easy = [0.0, 0.3]
"rewards.emotion.Pos" = [0.5, 4.0]
"""


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--points", type=int, default=10_000)
    parser.add_argument("--workers", type=int, default=None)
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        study = Path(tmp) / "study.toml"
        study.write_text(STUDY.format(points=args.points))
        cmd = [sys.executable, "-m", "rtplan", "sweep", str(study), "--out", str(Path(tmp) / "out"),
               "--format", "csv", "--quiet"]
        if args.workers:
            cmd += ["--workers", str(args.workers)]
        start = time.perf_counter()
        subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
        seconds = time.perf_counter() - start
        with open(Path(tmp) / "out" / "results.csv", newline="") as f:
            rows = list(csv.DictReader(f))
        from rtplan.pwd.exact import solve_exact
        from rtplan.sweep.params import point_model
        from rtplan.sweep.study_file import read_study
        s = read_study(study)
        worst = 0.0
        for i in range(0, args.points, max(1, args.points // 5)):
            values = s.point(i)
            exact = solve_exact(point_model(s.model_of(values), values, s.choice_rest))
            worst = max(worst, abs(exact.value - float(rows[i]["value"])))
    per = 1000 * seconds / args.points
    print(f"{args.points} points, {s.n_chunks} tasks: {seconds:.1f} s for the whole command "
          f"({per:.2f} ms per point amortised)")
    print(f"largest difference to solve_exact on 5 points: {worst:.2e}")
    print(f"target: 10,000 points <= 30 s (<= 5 ms per point): "
          f"{'met' if seconds * 10_000 / args.points <= 30 and per <= 5 else 'NOT met'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
