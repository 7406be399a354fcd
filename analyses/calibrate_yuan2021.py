"""Calibrate the knobs of models/yuan2021.toml (seeded random search; prints the best knobs).

Candidates must satisfy every Section-2 check (rtplan.checks) on their tables; among those,
the score counts the paper's policy facts (rtplan.paper.POLICY_FACTS) that the exact optimum
(episodic form, first round, m = 1, at the k the state is reachable with) reproduces, and, as a
tie-break, the smallest Q-margin by which a fact holds (larger is more robust).

    python analyses/calibrate_yuan2021.py --samples 3000 --seed 1
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from types import MappingProxyType

import numpy as np

from rtplan import compile_model, load_model
from rtplan.mdp import backward_induction
from rtplan.model.checks import section2
from rtplan.model.family import Yuan2021
from rtplan.model.paper import POLICY_FACTS, POLICY_FACTS_UNCERTAIN


def fact_margins(model, facts=POLICY_FACTS) -> list[float]:
    """Per fact: Q(target action) - best other Q, at t=0, m=1 (>0: the fact holds)."""
    out = []
    by_set = {}
    for reward_set in sorted({f[0] for f in facts}):
        aug = compile_model(model, reward_set)
        sol = backward_induction(aug.mdp, aug.horizon)
        by_set[reward_set] = (aug, aug.mdp.q_values(sol.values[1]))
    names = model.state_names
    for reward_set, state, action in facts:
        aug, q = by_set[reward_set]
        s = names.index(state)
        k = 1 if model.states[s].bad else 0
        x = aug.state(s, k, 1)
        rows = np.arange(aug.mdp.row_start[x], aug.mdp.row_start[x + 1])
        acts = aug.mdp.row_action[rows]
        target = q[rows[acts == model.actions.index(action)][0]]
        out.append(float(target - q[rows[acts != model.actions.index(action)]].max()))
    return out


# carries, penalties and bonuses have a sign by their meaning (Section 2): never below 0
NONNEGATIVE = ("rel_carry", "rel_negative", "rel_confused", "rel_comfort_bad", "rel_clarify",
               "emo_carry", "emo_confused", "emo_comfort_bad", "emo_clarify", "conf_carry",
               "conf_clarify")
MARGIN_ENOUGH = 0.25   # a fact that holds by this Q-margin is robust enough; then stay close


def _score(model, start: dict) -> tuple:
    """(facts met, uncertain facts met, worst margin up to MARGIN_ENOUGH, -distance from the
    starting knobs): prefer the smallest change that reproduces the paper robustly."""
    m = fact_margins(model)
    u = fact_margins(model, POLICY_FACTS_UNCERTAIN)
    distance = sum(abs(model.knobs[k] - start[k]) for k in start)
    margin = min(m + [x for x in u if x > 0])      # an uncertain fact met must be robust too
    return (sum(x > 0 for x in m), sum(x > 0 for x in u), round(min(margin, MARGIN_ENOUGH), 4),
            -round(distance, 3))


def sample(rng, base: dict) -> dict:
    k = dict(base)
    for name in k:
        k[name] = base[name] + rng.normal(0, 0.2)
    for name in NONNEGATIVE:
        k[name] = abs(k[name])
    # keep the qualitative orders of Section 2 (checked again on the tables)
    for prefix, sign in (("rel", 1), ("emo", 1), ("conf", -1)):
        vals = sorted([k[f"{prefix}_easy"], k[f"{prefix}_moderate"], k[f"{prefix}_difficult"]],
                      reverse=sign > 0)
        k[f"{prefix}_easy"], k[f"{prefix}_moderate"], k[f"{prefix}_difficult"] = vals
    if k["rel_cut_ir"] >= k["rel_cut_rr"]:
        k["rel_cut_ir"], k["rel_cut_rr"] = k["rel_cut_rr"] - 0.1, k["rel_cut_ir"] + 0.1
    if k["emo_cut_neu"] >= k["emo_cut_pos"]:
        k["emo_cut_neu"], k["emo_cut_pos"] = k["emo_cut_pos"] - 0.1, k["emo_cut_neu"] + 0.1
    return {name: round(v, 2) for name, v in k.items()}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--model", default="yuan2021")
    parser.add_argument("--samples", type=int, default=2000)
    parser.add_argument("--seed", type=int, default=1)
    args = parser.parse_args(argv)
    base_model = load_model(args.model)
    rng = np.random.default_rng(args.seed)
    states, actions = base_model.states, base_model.actions

    def with_knobs(knobs):
        tables = Yuan2021.tables(knobs, states, actions)
        return dataclasses.replace(base_model, transitions=tables,
                                   knobs=MappingProxyType(knobs))

    start = dict(base_model.knobs)
    best_knobs = dict(start)
    best_model = with_knobs(best_knobs)
    best = (-1, -np.inf)
    if not any(section2(best_model).values()):
        best = _score(best_model, start)
    print(f"start: {best}", file=sys.stderr)
    for i in range(args.samples):
        knobs = sample(rng, best_knobs)
        try:
            model = with_knobs(knobs)
        except ValueError:      # cuts out of order after rounding
            continue
        if any(section2(model).values()):
            continue
        score = _score(model, start)
        if score > best:
            best, best_knobs = score, knobs
            print(f"{i}: score {score}", file=sys.stderr)
    for name in Yuan2021.KNOBS:
        print(f"{name} = {best_knobs[name]}")
    print(f"# score (facts met of {len(POLICY_FACTS)}, uncertain facts met, worst margin, "
          f"-distance): {best}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
