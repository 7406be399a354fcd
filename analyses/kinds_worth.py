"""What the robot's choice of trigger kind is worth: a model whose robot chooses the kind it
offers, against the same model with the kind fixed in advance (in turn, always the same one,
or drawn uniformly); and the first trigger's kind chosen by the robot with its first prompt,
against each kind given as the first and a uniform draw. Every value is the exact optimum of
that model (the prompts optimised in each).

    python analyses/kinds_worth.py [--model engagement_fatigue] [--reward SET] [--json]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys

import numpy as np

from rtplan import load_model
from rtplan.pwd.exact import solve_exact


def variants(model) -> dict[str, object]:
    """The model with each way of finding the next kind."""
    kinds = model.kinds
    J = kinds.n_kinds
    out = {"the robot chooses": model,
           "in turn (" + " -> ".join(kinds.names) + ")":
           dataclasses.replace(model, kinds=dataclasses.replace(kinds, next="cycle"))}
    for j, name in enumerate(kinds.names):
        fixed = np.zeros(J)
        fixed[j] = 1.0
        out[f"always {name}"] = dataclasses.replace(
            model, kinds=dataclasses.replace(kinds, next="drawn", probabilities=fixed))
    out["drawn uniformly"] = dataclasses.replace(
        model, kinds=dataclasses.replace(kinds, next="drawn", probabilities=np.full(J, 1 / J)))
    return out


def first_variants(model) -> dict[str, object]:
    """The model with each way of finding the first kind (the next kind as the model has it)."""
    kinds = model.kinds
    J = kinds.n_kinds
    starts = kinds.starts(model.initial)               # the initial state under each kind

    def opening(how: str | None, first: int = 0, p=None):
        return dataclasses.replace(
            model, initial=int(starts[first]), change_to=int(kinds.change_to[first]),
            kinds=dataclasses.replace(kinds, opening=how, first=first, first_probabilities=p))

    out = {"the robot chooses the first": opening("robot")}
    out.update({f"first always {name}": opening(None, j) for j, name in enumerate(kinds.names)})
    out["first drawn uniformly"] = opening("drawn", p=np.full(J, 1 / J))
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--model", default="engagement_fatigue")
    parser.add_argument("--reward", default=None)
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args(argv)
    model = load_model(args.model)
    if model.kinds is None or not model.kinds.robot_chooses:
        print(f"{args.model}: the robot chooses no trigger kind", file=sys.stderr)
        return 2
    rows = []
    for name, variant in variants(model).items():
        found = solve_exact(variant, args.reward)
        rows.append({"how": name, "value": found.value, "p_stop": found.evaluation.p_stop,
                     "offers": found.offers()})
    best = rows[0]["value"]
    if args.json:
        rows += [{"how": name, "value": found.value, "p_stop": found.evaluation.p_stop,
                  "first": found.first_kind()}
                 for name, found in ((n, solve_exact(v, args.reward))
                                     for n, v in first_variants(model).items())]
        print(json.dumps(rows, indent=1))
        return 0
    print(f"{model.name}: the exact optimum with each way of finding the next trigger kind")
    for r in rows:
        print(f"  {r['how']:32s} value {r['value']:9.4f}  P(stop) {r['p_stop']:.4f}  "
              f"choice worth {best - r['value']:+.4f}")
    offers = rows[0]["offers"]
    chosen = {o: sorted(s for s in offers if offers[s] == o) for o in set(offers.values())}
    print("the optimum's offer where the choice falls due (first round, first trigger):")
    for offer, states in sorted(chosen.items()):
        print(f"  {offer}: {', '.join(states)}")
    print("and with each way of finding the first trigger's kind:")
    firsts = [(name, solve_exact(variant, args.reward))
              for name, variant in first_variants(model).items()]
    top = firsts[0][1].value
    for name, found in firsts:
        print(f"  {name:32s} value {found.value:9.4f}  P(stop) {found.evaluation.p_stop:.4f}  "
              f"choice worth {top - found.value:+.4f}")
    print(f"the optimum opens with {firsts[0][1].first_kind()}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
