"""Benchmark: a PRISM program explored and checked by rtplan beside Storm's parse + build +
check of the same program, in one run.

The consensus family (randomised consensus with a shared coin, stormpy's ``coin2.nm`` grown
to N processes by renaming): the build at about 10^5, 10^6 and 2.4 10^6 states, and the whole
job (build, two probability properties and the expected steps) at ``--whole`` (default
43,136, 104,576 and 327,936 states; see docs/reference/properties.md). Targets (issue 28):
rtplan's exploration + check >= 1x Storm's whole process; its build alone within 2x of
Storm's build. The first build of a process loads the compiled loops; it is run once before
timing.

    python analyses/bench/prism.py [--sizes 4x10,5x12,6x4] [--whole 4x4,4x10,5x4]
"""

from __future__ import annotations

import argparse
import re
import tempfile
import time
from pathlib import Path

# the family's two probability properties and its expected steps
QUERIES = ('Pmin=? [F "finished" & "all_coins_equal_1"]',
           'Pmax=? [F "finished" & !"agree"]',
           'R{"steps"}max=? [F "finished"]')


def consensus(n: int) -> str:
    """stormpy's two-process consensus program with n processes."""
    import stormpy
    text = (Path(stormpy.__file__).parent / "examples" / "files" / "mdp" /
            "coin2.nm").read_text()
    text = text.replace("const int N=2;", f"const int N={n};")
    copies = "".join(f"module process{i} = process1[pc1=pc{i},coin1=coin{i}] endmodule\n"
                     for i in range(3, n + 1))
    last = "module process2 = process1[pc1=pc2,coin1=coin2] endmodule\n"
    text = text.replace(last, last + copies)

    def every(pattern: str) -> str:
        return " & ".join(pattern.format(i=i) for i in range(1, n + 1))
    text = re.sub(r'label "finished" = [^;]*;', f'label "finished" = {every("pc{i}=3")};', text)
    text = re.sub(r'label "all_coins_equal_1" = [^;]*;',
                  f'label "all_coins_equal_1" = {every("coin{i}=1")};', text)
    text = re.sub(r'label "all_coins_equal_0" = [^;]*;',
                  f'label "all_coins_equal_0" = {every("coin{i}=0")};', text)
    agree = " & ".join(f"coin{i}=coin{i + 1}" for i in range(1, n))
    text = re.sub(r'label "agree" = [^;]*;', f'label "agree" = {agree};', text)
    return text


def ours(path: Path, k: int, checked: bool = True):
    from rtplan.mdp.prism.build import load_prism
    from rtplan.mdp.props.check import check
    from rtplan.mdp.props.parse import parse_property
    began = time.perf_counter()
    built = load_prism(path, {"K": k})
    build = time.perf_counter() - began
    values = [check(built.model, parse_property(q)).value for q in QUERIES] if checked else []
    return built.model.mdp.n_states, build, time.perf_counter() - began, values


def storms(path: Path, k: int, checked: bool = True):
    import stormpy
    began = time.perf_counter()
    program = stormpy.parse_prism_program(str(path))
    manager = program.expression_manager
    program = program.define_undefined_constants(
        {program.get_constant("K").expression_variable: manager.integer(k)})
    properties = [p for q in QUERIES for p in stormpy.parse_properties(q, program)]
    model = stormpy.build_model(program, properties)
    build = time.perf_counter() - began
    values = [stormpy.model_checking(model, p).get_value(model.initial_states[0])
              for p in properties] if checked else []
    return model.nr_states, build, time.perf_counter() - began, values


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", default="4x10,5x12,6x4",
                        help="processes x K of the programs built (default 4x10,5x12,6x4)")
    parser.add_argument("--whole", default="4x4,4x10,5x4",
                        help="processes x K of the programs built and checked "
                             "(default 4x4,4x10,5x4)")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        warm = Path(tmp) / "warm.nm"
        warm.write_text(consensus(2))
        ours(warm, 2)
        print(f"{'program':>14} {'states':>9} {'build':>7} {'storm':>7} {'ratio':>6} "
              f"{'whole':>7} {'storm':>7} {'ratio':>6}  values agree")
        jobs = [(size, False) for size in args.sizes.split(",")] + \
            [(size, True) for size in args.whole.split(",") if size]
        for size, checked in jobs:
            n, k = (int(x) for x in size.split("x"))
            path = Path(tmp) / f"consensus{n}.nm"
            path.write_text(consensus(n))
            states, build, whole, mine = ours(path, k, checked)
            theirs_states, their_build, their_whole, theirs = storms(path, k, checked)
            agree = states == theirs_states and all(
                abs(a - b) <= 1e-6 * max(1.0, abs(b)) for a, b in zip(mine, theirs, strict=True))
            wholes = (f"{whole:>7.2f} {their_whole:>7.2f} {their_whole / whole:>6.2f}"
                      if checked else f"{'-':>7} {'-':>7} {'-':>6}")
            print(f"{f'N={n}, K={k}':>14} {states:>9} {build:>7.2f} {their_build:>7.2f} "
                  f"{their_build / build:>6.2f} {wholes}  {agree}")
    print("ratio = Storm's time / rtplan's (>= 1: rtplan no slower); whole = build + the "
          "three properties")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
