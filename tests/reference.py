"""The reference outputs of the command line: every exact answer (solve in each form and
method, the constrained optimum, check, multi, pareto, export, model show) and every sampled
one (simulate, fit, compare-ql, sensitivity's draws), on the bundled model and on a small
random one, as ``tests/reference/outputs.json`` holds them. A refactor keeps them:
``tests/test_reference.py`` runs the same commands and compares.

    python tests/reference.py            # record them anew (only where a change means to)
    python tests/reference.py --sampled  # the sampled cases only

The JSON answers are kept whole, less what names a file (``read``, ``wrote``, ``source``);
a written file as its text with every number taken out (its SHA-256) and the numbers'
fingerprint (:func:`digest`), less the comment lines it starts with, which name the file read.

The numbers are those of the versions of the numerical libraries recorded with them
(:data:`LIBRARIES`): under those, a number may move by :data:`ULPS` ulps (a sum reordered);
under others, whose kernels round differently, by :data:`DRIFT` of its size. A strategy, a
string or a file's text must not change under any.
"""

from __future__ import annotations

import contextlib
import hashlib
import io
import json
import math
import re
import sys
from importlib import metadata
from pathlib import Path

HERE = Path(__file__).resolve().parent
STORE = HERE / "reference" / "outputs.json"
SMALL = HERE / "reference" / "small.toml"
PATHS = ("read", "wrote", "source", "log", "digest", "study", "outputs")
# a value may move by an ulp or so where a sum is reordered, never a strategy (a string)
ULPS = 8
# under other versions of the libraries below, by this much of max(1, |value|): a sum
# reordered in numpy, an LU pivoted otherwise in SciPy, a solver's iterate (1e-12 seen)
DRIFT = 1e-9
LIBRARIES = ("numpy", "scipy", "numba", "llvmlite", "cvxpy", "clarabel", "highspy")
# a number in a written file: not part of a name (s1, R2) or of a version (0.1.0)
NUMBER = re.compile(r"(?<![\w.])[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?(?![\w.])")


def cases(folder: Path) -> dict[str, tuple[list[str], list[str]]]:
    """Per case: the command line, and the files it writes whose bytes are part of it."""
    small, out = str(SMALL), str(folder)
    s = ["--model", small]
    props = ['Pmax=? [F "stopped"]', 'Pmin=? [F "stopped"]', 'Pmax=? [F<=10 "bad"]',
             'Pmin=? [G !"confused"]', 'Pmax=? [X "bad"]', 'Pmin=? ["relevant" U "stopped"]',
             'Pmax=? [!"bad" U<=4 "stopped"]', 'R{"R1"}max=? [C<=50]', 'R{"R2"}min=? [C<=7]',
             'Rmax=? [Cdiscount=0.9]', 'R{"rounds"}min=? [F "stopped" | "ended"]',
             'R{"bad"}max=? [F "stopped" | "ended"]', 'P<=0.36 [F "stopped"]']
    return {
        "solve": (["solve", "--json"], []),
        "solve R2": (["solve", "--reward", "R2", "--json"], []),
        "solve stationary": (["solve", "--form", "stationary", "--json"], []),
        "solve stationary vi": (["solve", "--form", "stationary", "--method",
                                 "value-iteration", "--json"], []),
        "solve stationary lp": (["solve", "--form", "stationary", "--method", "lp", "--json"],
                                []),
        "solve small": (["solve", *s, "--json", "--policy-out", f"{out}/s.json"],
                        [f"{out}/s.json"]),
        "solve small lp": (["solve", *s, "--method", "lp", "--json"], []),
        "solve small stationary": (["solve", *s, "--form", "stationary", "--json",
                                    "--policy-out", f"{out}/st.json"], [f"{out}/st.json"]),
        "constrained": (["solve", "--constraint", 'P<=0.36 [F "stopped"]', "--json"], []),
        "constrained bad": (["solve", "--constraint", 'R{"bad"}<=8 [C<=50]', "--json"], []),
        "constrained small": (["solve", *s, "--constraint", 'P<=0.5 [F "stopped"]', "--json"],
                              []),
        "check": (["check", *props, "--json", "--policy-out", f"{out}/c.json"],
                  [f"{out}/c.json"]),
        "check small": (["check", *s, *props, "--json"], []),
        "check stationary": (["check", "--form", "stationary", *props[:4], *props[7:8],
                              'Rmax=? [Cdiscount=0.9]', "--json"], []),
        "check under strategies": (["check", *s, "--policy", "random", 'P=? [F "stopped"]',
                                    'R{"R1"}=? [C<=50]', 'R{"rounds"}=? [F "stopped" | "ended"]',
                                    "--json"], []),
        "check clinician": (["check", "--policy", "clinician-rule", 'P=? [F "stopped"]',
                             'R=? [Cdiscount=0.95]', "--json"], []),
        "multi": (["check", 'multi(R{"R1"}max=? [C<=50], P<=0.36 [F "stopped"])',
                   'multi(R{"R1"}>=130 [C<=50], P<=0.36 [F "stopped"])', "--json"], []),
        "multi pareto": (["check", *s, 'multi(R{"R1"}max=? [C<=50], Pmin=? [F "stopped"])',
                          "--json"], []),
        "pareto": (["pareto", "--out", f"{out}/pf", "--json"],
                   [f"{out}/pf/pareto.csv", f"{out}/pf/pareto.json"]),
        "pareto bad": (["pareto", *s, "--x", 'R{"bad"} [C<=50]', "--out", f"{out}/pb",
                        "--json"], [f"{out}/pb/pareto.csv"]),
        "export drn": (["export", "-o", f"{out}/m.drn", "--json"], [f"{out}/m.drn"]),
        "export stationary": (["export", "--form", "stationary", "-o", f"{out}/st.drn",
                               "--json"], [f"{out}/st.drn"]),
        "export prism": (["export", *s, "--format", "prism", "-o", f"{out}/m.prism", "--json"],
                         [f"{out}/m.prism"]),
        "export json": (["export", *s, "--format", "json", "-o", f"{out}/m.json", "--json"],
                        [f"{out}/m.json"]),
        "export dot": (["export", *s, "--format", "dot", "-o", f"{out}/m.dot", "--json"],
                       [f"{out}/m.dot"]),
        "export chain": (["export", *s, "--policy", "random", "-o", f"{out}/chain.drn",
                          "--json"], [f"{out}/chain.drn"]),
        "model show": (["model", "show", "--json"], []),
        "model show small": (["model", "show", *s, "--json"], []),
        "model explicit": (["model", "explicit", "-o", f"{out}/e.toml", "--json"],
                           [f"{out}/e.toml"]),
        "check drn": (["check", "--drn", f"{out}/m.drn", *props[:2], 'Pmax=? [F<=10 "bad"]',
                       'R{"R1"}max=? [C<=50]', "--json"], []),
        # sampled: the same seed, the same numbers
        "simulate": (["simulate", "--sessions", "200", "--policy", "random", "--seed", "3",
                      "-o", f"{out}/log.csv", "--json"], [f"{out}/log.csv"]),
        "simulate small": (["simulate", *s, "--sessions", "300", "--seed", "1", "-o",
                            f"{out}/small.csv", "--json"], [f"{out}/small.csv"]),
        "fit": (["fit", f"{out}/small.csv", *s, "--prior-strength", "2", "-o",
                 f"{out}/fitted.toml", "--json"], [f"{out}/fitted.toml"]),
        "compare-ql": (["compare-ql", "--epochs", "40", "--episodes", "10", "--seeds", "2",
                        "--json"], []),
        "sensitivity": (["sensitivity", *s, "--samples", "60", "--seed", "4", "--out",
                         f"{out}/sens", "--json"], [f"{out}/sens/report.json"]),
        "study": (["study", *s, "--sessions", "20", "60", "--replicates", "4", "--json"], []),
    }


def normalised(value):
    """A JSON answer without what names a file."""
    if isinstance(value, dict):
        return {k: normalised(v) for k, v in value.items() if k not in PATHS}
    if isinstance(value, list):
        return [normalised(v) for v in value]
    return value


def environment() -> dict[str, str | None]:
    """The installed version of each of :data:`LIBRARIES` (None where it is missing)."""
    def version(name: str) -> str | None:
        try:
            return metadata.version(name)
        except metadata.PackageNotFoundError:
            return None
    return {name: version(name) for name in LIBRARIES}


def digest(path: str) -> dict:
    """A written file as ``text``, the SHA-256 of its text with every number replaced by
    ``#``, and ``numbers``: their count, and their sum weighted by position (weights in [1,
    2), so a number moved or changed shows) and the sum of their sizes. The text is without
    the comment lines it starts with (where rtplan names its version and the file it was
    made from); a JSON file's without the paths it names."""
    if path.endswith(".json"):
        text = json.dumps(normalised(json.loads(Path(path).read_text())), sort_keys=True)
    else:
        lines = Path(path).read_text().split("\n")
        while lines and lines[0].startswith(("#", "//")):
            lines.pop(0)
        text = "\n".join(lines)
    numbers = [float(m) for m in NUMBER.findall(text)]
    weights = [1.0 + (i * 0.6180339887498949) % 1.0 for i in range(len(numbers))]
    return {"text": hashlib.sha256(NUMBER.sub("#", text).encode()).hexdigest(),
            "numbers": [len(numbers), math.fsum(w * x for w, x in zip(weights, numbers)),
                        math.fsum(abs(x) for x in numbers)]}


def run(argv: list[str]) -> dict:
    from rtplan.cli.main import main
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        code = main([*argv, "--quiet"])
    assert code == 0, argv
    return json.loads(out.getvalue())


def outputs(folder: Path) -> dict:
    """Every case's answer and file digests, in order (a later case may read an earlier
    one's file)."""
    found = {}
    for name, (argv, files) in cases(folder).items():
        found[name] = {"answer": normalised(run(argv)),
                       "files": {Path(f).name: digest(f) for f in files}}
    return found


def differences(want, got, where: str = "", drift: float = 0.0) -> list[str]:
    """Where ``got`` departs from ``want``: a key lost, a string or a file's text changed, a
    number moved by more than :data:`ULPS` ulps, or, with ``drift``, by more than ``drift *
    max(1, |number|)`` (keys ``got`` adds are allowed)."""
    if isinstance(want, dict):
        if not isinstance(got, dict):
            return [f"{where}: not an object"]
        out = []
        for k, v in want.items():
            if k not in got:
                out.append(f"{where}.{k}: missing")
            else:
                out += differences(v, got[k], f"{where}.{k}", drift)
        return out
    if isinstance(want, list):
        if not isinstance(got, list) or len(got) != len(want):
            return [f"{where}: a list of another length"]
        return [d for i, (a, b) in enumerate(zip(want, got)) for d in
                differences(a, b, f"{where}[{i}]", drift)]
    if isinstance(want, float) and isinstance(got, int | float) and not isinstance(got, bool):
        if want == got or (math.isnan(want) and math.isnan(got)):
            return []
        if math.isfinite(want) and abs(want - got) <= max(
                ULPS * math.ulp(max(abs(want), abs(got))), drift * max(1.0, abs(want))):
            return []
        return [f"{where}: {want!r} -> {got!r}"]
    return [] if want == got else [f"{where}: {want!r} -> {got!r}"]


def recorded() -> tuple[dict, float]:
    """The recorded cases, and the drift their numbers are allowed here: 0 under the
    versions they were recorded with, else :data:`DRIFT`."""
    stored = json.loads(STORE.read_text())
    return stored["cases"], 0.0 if stored["environment"] == environment() else DRIFT


SAMPLED = ("simulate", "simulate small", "fit", "compare-ql", "sensitivity", "study")


if __name__ == "__main__":
    # python tests/reference.py [--sampled]: every case, or only the sampled ones (where a
    # change of the sampler means to change them)
    import tempfile
    sys.path.insert(0, str(HERE))
    with tempfile.TemporaryDirectory() as folder:
        found = outputs(Path(folder))
    if "--sampled" in sys.argv:
        kept = json.loads(STORE.read_text())
        if kept["environment"] != environment():
            sys.exit("tests/reference.py --sampled: the exact cases were recorded under other "
                     "library versions; record them all anew")
        found = {name: found[name] if name in SAMPLED else kept["cases"][name]
                 for name in kept["cases"]}
    STORE.write_text(json.dumps({"environment": environment(), "cases": found}, indent=1,
                                sort_keys=True) + "\n")
    print(f"wrote {STORE}: {len(found)} cases")
