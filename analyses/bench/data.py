"""Benchmark: session logs in and out (issue #11's targets), in one run.

* ``rtplan simulate --sessions 100000`` (optimal strategy: ~4·10^6 rows), the whole process
  (target: <= 5 s);
* reading and checking 10^6 log rows and fitting them (``read_log`` + ``fit``, in process;
  target: <= 3 s), beside pandas' ``read_csv`` of the same file when pandas is installed (a
  parser alone, no checks: the floor a CSV reader can reach here).

    python analyses/bench/data.py [--repeat 3]
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def timed(repeat: int, fn):
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return min(times), statistics.median(times)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args(argv)
    from rtplan import compile_episodic, load_model
    from rtplan.data.fit import fit
    from rtplan.data.log import read_log
    from rtplan.data.simulated import log_csv
    from rtplan.pwd.simulate import record
    from rtplan.strategies.named import kernel_strategy
    model = load_model("yuan2021")
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "logs.csv"
        command = [sys.executable, "-m", "rtplan", "simulate", "--sessions", "100000",
                   "--seed", "1", "-o", str(out)]
        subprocess.run(command, check=True, capture_output=True)      # warm numba's cache
        best, median = timed(args.repeat, lambda: subprocess.run(command, check=True,
                                                                  capture_output=True))
        rows = sum(1 for _ in out.open()) - 1
        print(f"rtplan simulate, 100000 sessions ({rows} rows): best {best:.2f} s, median "
              f"{median:.2f} s (target <= 5 s: {'met' if median <= 5 else 'not met'})")
        aug = compile_episodic(model, "R1")
        million = Path(tmp) / "million.csv"
        rounds = record(aug, kernel_strategy(aug, "optimal"), 25_000, 2)
        million.write_bytes(log_csv(aug, rounds))
        n = rounds.session.size

        def read_and_fit():
            fit(read_log(million, model), model, 1.0)
        best, median = timed(args.repeat, read_and_fit)
        per_million = median * 1e6 / n
        print(f"read_log + fit, {n} rows: best {best:.2f} s, median {median:.2f} s, "
              f"{per_million:.2f} s per 10^6 rows (target <= 3 s: "
              f"{'met' if per_million <= 3 else 'not met'})")
        try:
            import pandas
        except ImportError:
            print("pandas is not installed: no read_csv floor")
            return 0
        best_pd, median_pd = timed(args.repeat, lambda: pandas.read_csv(million))
        print(f"pandas.read_csv of the same file (parsing only): median {median_pd:.2f} s; "
              f"rtplan's checked read + fit / pandas' parse = {median / median_pd:.1f}x")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
