"""Calibrate the knobs of the bundled yuan2021 model to everything the paper reports.

What is kept, as constraints (each a margin held above a floor):

* every inequality of Section 2 (``rtplan.model.checks.section2_margins`` >= SECTION2_FLOOR);
* every strategy fact (``rtplan.paper.fidelity.paper_facts``: the text's seven and Table 2's ten):
  at the fact's state, ``Q*(paper's action) - Q*(b) >= MARGIN`` for every other action b;
* agreement of R1 and R2 outside ``DIFFERING`` (``rtplan.paper.facts``): in every other
  state one action beats every other by MARGIN under both reward sets.

What is maximised: the log-likelihood of Table 2's transitions (the choice probabilities are
assumptions of the model file and stay as they are: one logged choice cannot fit three).

Two stages of ``scipy.optimize.minimize``, deterministic given a start:

1. feasibility (SLSQP): maximise ``sum_i min(margin_i, MARGIN)`` (slack variables make it
   smooth) from the model file's knobs, then from ``--starts - 1`` starts drawn around them with
   ``--seed``, until one start meets every margin;
2. likelihood: from that point, maximise the log-likelihood with every constraint above,
   written as Q-differences with the agreed action fixed at its stage-1 choice (each smooth
   where the optimum elsewhere does not switch), by ``method="trust-constr"``.

    python analyses/calibrate_yuan2021.py --seed 1 [--write]     # about 11 minutes here

The start is the model file's knobs: a second run goes on from the first one's result.

``--write`` puts the knobs (rounded to 4 digits, then re-checked) and the fidelity block in
the model file; tests/test_bundled_model.py checks that block against the model.
"""

from __future__ import annotations

import argparse
import dataclasses
import re
import sys
from types import MappingProxyType

import numpy as np
from scipy.optimize import Bounds, NonlinearConstraint, minimize

from rtplan import load_model
from rtplan.data.log import log_likelihood, read_log
from rtplan.model.checks import section2_margins
from rtplan.model.family import Yuan2021
from rtplan.model.reader import BUNDLED
from rtplan.paper.facts import DIFFERING
from rtplan.paper.fidelity import (
    TABLE2_LOG,
    action_margins,
    agreement_margins,
    fidelity,
    first_round_q,
    paper_facts,
    report_lines,
)

MARGIN = 0.05            # Q-margin every fact and agreement keeps (Q is in reward units)
SECTION2_FLOOR = 1e-3    # probability margin every Section-2 inequality keeps
ORDERED_CUTS = {"rel_cut_rr": "rel_cut_ir", "emo_cut_pos": "emo_cut_neu"}  # high: low
# carries, penalties and bonuses have a sign by their meaning (Section 2): never below 0
NONNEGATIVE = ("rel_carry", "rel_negative", "rel_confused", "rel_comfort_bad", "rel_clarify",
               "rel_explain_nr", "emo_carry", "emo_confused", "emo_comfort_bad", "emo_clarify",
               "conf_carry", "conf_clarify")
NAMES = tuple(Yuan2021.KNOBS)


class Problem:
    """The knobs as a vector x (the upper cuts as gaps above the lower, so that bounds keep
    them ordered) and every function the two stages need."""

    def __init__(self, model):
        self.model = model
        self.log = read_log(TABLE2_LOG, model)
        self.facts = [(r, model.state_names.index(s), model.actions.index(a))
                      for _, r, s, a in paper_facts(model)]
        self.agree = [s for s, n in enumerate(model.state_names) if n not in DIFFERING]
        self.bounds = [(0.0, 0.95) if n.startswith("stay_") else (0.05, 8.0)
                       if n in ORDERED_CUTS else (0.0, 8.0) if n in NONNEGATIVE
                       else (-8.0, 8.0) for n in NAMES]
        self._q: tuple[bytes, dict] | None = None

    def knobs(self, x) -> dict[str, float]:
        # clipped: finite differences and trust regions probe just outside the bounds
        lower, upper = np.array(self.bounds).T
        k = dict(zip(NAMES, map(float, np.clip(x, lower, upper)), strict=True))
        for high, low in ORDERED_CUTS.items():
            k[high] += k[low]
        return k

    def vector(self, knobs) -> np.ndarray:
        k = {**Yuan2021.DEFAULTS, **knobs}
        return np.array([k[n] - (k[ORDERED_CUTS[n]] if n in ORDERED_CUTS else 0.0)
                         for n in NAMES])

    def with_x(self, x):
        knobs = self.knobs(x)
        tables = Yuan2021.tables(knobs, self.model.states, self.model.actions)
        return dataclasses.replace(self.model, transitions=tables,
                                   knobs=MappingProxyType(knobs))

    def log_likelihood(self, x) -> float:
        return log_likelihood(self.with_x(x), self.log)

    def section2(self, x) -> np.ndarray:
        return section2_margins(self.with_x(x)) - SECTION2_FLOOR

    def q(self, x) -> dict[str, np.ndarray]:
        key = np.asarray(x).tobytes()
        if self._q is None or self._q[0] != key:
            m = self.with_x(x)
            self._q = (key, {r: first_round_q(m, r) for r in ("R1", "R2")})
        return self._q[1]

    def margins(self, x) -> np.ndarray:
        """Per fact its margin, per agreed state its agreement margin (rtplan.paper.fidelity)."""
        m = {r: action_margins(q) for r, q in self.q(x).items()}
        facts = [m[r][s, a] for r, s, a in self.facts]
        agree = agreement_margins(m["R1"], m["R2"])[self.agree]
        return np.concatenate([facts, agree])

    def differences(self, x, agreed: dict[int, int]) -> np.ndarray:
        """Every constraint of stage 2 as ``Q(kept action) - Q(other) - MARGIN``."""
        q = self.q(x)
        out = []
        for r, s, a in self.facts:
            out.append(q[r][s, a] - np.delete(q[r][s], a) - MARGIN)
        for s, a in agreed.items():
            for r in ("R1", "R2"):
                out.append(q[r][s, a] - np.delete(q[r][s], a) - MARGIN)
        return np.concatenate(out)


def _max_capped_margins(p: Problem, start: np.ndarray, margins) -> np.ndarray:
    n, size = len(start), len(margins(start))
    z0 = np.concatenate([start, np.minimum(margins(start), MARGIN)])
    r = minimize(lambda z: -z[n:].sum(), z0, method="SLSQP",
                 jac=lambda z: np.concatenate([np.zeros(n), -np.ones(size)]),
                 bounds=p.bounds + [(-50.0, MARGIN)] * size,
                 constraints=[{"type": "ineq", "fun": lambda z: p.section2(z[:n])},
                              {"type": "ineq", "fun": lambda z: margins(z[:n]) - z[n:]}],
                 options={"maxiter": 200, "ftol": 1e-9})
    return r.x[:n]


def feasible_point(p: Problem, start: np.ndarray) -> tuple[np.ndarray, float]:
    """Stage 1 from ``start``: the knobs and their smallest margin. The facts first, then
    the agreement too: from the file's knobs, asking for both at once stalls at ties."""
    x = _max_capped_margins(p, start, lambda x: p.margins(x)[:len(p.facts)])
    x = _max_capped_margins(p, x, p.margins)
    return x, float(min(p.margins(x).min(), p.section2(x).min() + MARGIN))


def most_likely(p: Problem, start: np.ndarray, iterations: int) -> np.ndarray:
    """Stage 2 from a feasible ``start`` (trust-constr: its interior steps keep the
    constraints, where SLSQP's linearisations of the many Q-differences fail)."""
    q = p.q(start)
    agreed = {s: int(np.argmax(np.minimum(q["R1"][s] - q["R1"][s].max(),
                                          q["R2"][s] - q["R2"][s].max())))
              for s in p.agree}
    lower, upper = np.array(p.bounds).T
    r = minimize(lambda x: -p.log_likelihood(x), start, method="trust-constr",
                 bounds=Bounds(lower, upper),
                 constraints=[NonlinearConstraint(p.section2, 0.0, np.inf),
                              NonlinearConstraint(lambda x: p.differences(x, agreed), 0.0,
                                                  np.inf)],
                 options={"maxiter": iterations})
    x = np.clip(r.x, lower, upper)
    ok = p.section2(x).min() >= 0 and p.margins(x).min() >= MARGIN * (1 - 1e-6)
    return x if ok and p.log_likelihood(x) > p.log_likelihood(start) else start


def rounded(p: Problem, x: np.ndarray) -> dict[str, float]:
    """The knobs rounded to 4 digits for the file; refuses a rounding that breaks a
    constraint (it would make the header untrue)."""
    knobs = {n: round(v, 4) for n, v in p.knobs(x).items()}
    y = p.vector(knobs)
    if p.section2(y).min() < -SECTION2_FLOOR or p.margins(y).min() <= 0:
        raise SystemExit("rounding to 4 digits breaks a constraint; not written")
    return knobs


FIDELITY_START = "# Fidelity (analyses/calibrate_yuan2021.py writes this block; " \
                 "tests/test_bundled_model.py checks it):"
FIDELITY_END = "# (end of the fidelity block)"


def write(path, knobs: dict[str, float], lines: list[str]) -> None:
    """Put the knob values and the fidelity block into the model file, comments kept."""
    text = path.read_text()
    for name, value in knobs.items():
        text, count = re.subn(rf"^{name} = .*$", f"{name} = {value!r}", text, flags=re.M)
        if count != 1:
            raise SystemExit(f"{path}: no single line for knob {name}")
    block = "\n".join([FIDELITY_START, *(f"#   {line}" for line in lines), FIDELITY_END])
    head, rest = text.split(FIDELITY_START, 1)
    text = head + block + rest.split(FIDELITY_END, 1)[1]
    path.write_text(text)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--starts", type=int, default=4)
    parser.add_argument("--iterations", type=int, default=150,
                        help="trust-constr iterations of stage 2 (about 3 s each)")
    parser.add_argument("--write", action="store_true")
    args = parser.parse_args(argv)
    path = BUNDLED / "yuan2021.toml"
    p = Problem(load_model(path))
    rng = np.random.default_rng(args.seed)
    base = p.vector(p.model.knobs)
    lower, upper = np.array(p.bounds).T
    best = None
    for i in range(args.starts):
        start = base if i == 0 else np.clip(base + rng.normal(0.0, 0.3, base.size), lower,
                                            upper)
        x, worst = feasible_point(p, start)
        print(f"start {i}: smallest margin {worst:.4f}, log-likelihood "
              f"{p.log_likelihood(x):.2f}", file=sys.stderr)
        if worst >= MARGIN * (1 - 1e-6):
            best = x
            break
        if best is None or worst > p.margins(best).min():
            best = x
    assert best is not None
    feasible = p.margins(best).min() >= MARGIN * (1 - 1e-6)
    x = most_likely(p, best, args.iterations) if feasible else best
    knobs = rounded(p, x)
    model = p.with_x(p.vector(knobs))
    lines = report_lines(fidelity(model))
    for name in NAMES:
        print(f"{name} = {knobs[name]!r}")
    print("\n".join(lines))
    if args.write:
        write(path, knobs, lines)
        print(f"wrote {path}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
