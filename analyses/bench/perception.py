"""Benchmark: `rtplan perception`'s bounds beside Storm's belief exploration on the same
POMDP, in one run.

1. The bundled model with emotion 80 %, confusion 75 % and relevance 90 % accurate: the
   product chain's compile, and the bounds' gap after 10 s and 60 s of refinement
   (target, issue 27: within 1 % in 10 s), and sessions of a strategy that tracks the exact
   belief (which of the two bounds is loose). Its unrolled POMDP (the form Storm reads) is too
   large for a DRN file, so Storm is not run on it.
2. The bundled model shortened (rounds x triggers below) with the same accuracies,
   undiscounted (Storm's POMDP analysis is undiscounted): rtplan's bounds with the time
   limit, and Storm's belief unfolding (lower) and discretisation (upper) on the exported
   DRN, timed with the parse; the gaps and the time ratio.

    python analyses/bench/perception.py [--sizes 3x2,4x2,6x2]
"""

from __future__ import annotations

import argparse
import dataclasses
import tempfile
import time
from pathlib import Path


def perception(model):
    from rtplan.model.perception import accuracy_matrix, per_factor
    return per_factor(model.space, {"emotion": accuracy_matrix(3, 0.8),
                                    "confusion": accuracy_matrix(2, 0.75),
                                    "relevance": accuracy_matrix(3, 0.9)})


def ours(model, time_limit: float):
    from rtplan.mdp.beliefs import belief_bounds
    from rtplan.perception.product import perceived_session
    from rtplan.perception.report import observed_pomdp
    began = time.perf_counter()
    session = perceived_session(model, perception(model))
    built = time.perf_counter() - began
    seen = session.seen
    positions = seen.finite.optimum().policy - seen.mdp.row_start[:-1]
    bounds = belief_bounds(observed_pomdp(session), positions, time_limit=time_limit)
    return session, built, bounds


def belief_greedy(session, sessions: int, seed: int = 0):
    """Which bound is loose: sessions of a strategy that tracks the exact belief and takes,
    each round, the position best by a one-step look-ahead over the fast informed bound.
    It has infinite memory (not a finite-state controller), so its mean is an estimate, not
    a bound; returns the mean discounted return (the belief's expected reward each round,
    observations drawn) and its standard error."""
    import numpy as np

    from rtplan.mdp.beliefs import dynamics_of, informed_bound
    from rtplan.perception.report import observed_pomdp
    pomdp = observed_pomdp(session)
    informed = pomdp.informed_values()
    members, slot = pomdp.classes
    gamma, T = pomdp.finite.kernel.gamma, pomdp.finite.horizon
    x0 = pomdp.finite.kernel.initial
    rng = np.random.default_rng(seed)
    dynamics: dict = {}
    returns = np.zeros(sessions)
    for n in range(sessions):
        y, b = int(pomdp.observation[x0]), np.eye(members.shape[1])[slot[x0]]
        for t in range(T):
            dyn = dynamics.setdefault(y, dynamics_of(pomdp, y))
            tau = np.einsum("c,cyjd->yjd", b, dyn.move)                # (Y, A, C)
            seen, _ = informed_bound(informed, members, t + 1, dyn.next_obs, tau)
            j = int((b @ dyn.reward + gamma * seen.sum(axis=0)).argmax())
            returns[n] += gamma ** t * float(b @ dyn.reward[:, j])
            mass = tau[:, j].sum(axis=1)
            if mass.sum() <= 0:
                break
            i = int(rng.choice(mass.size, p=mass / mass.sum()))
            y, b = int(dyn.next_obs[i]), tau[i, j] / mass[i]
    return float(returns.mean()), float(returns.std(ddof=1) / np.sqrt(sessions))


def storm(session, folder: Path, resolution: int):
    import stormpy
    import stormpy.io
    import stormpy.pomdp

    from rtplan.perception.exports import drn_text, unrolled_pomdp
    path = folder / "pomdp.drn"
    path.write_text(drn_text(unrolled_pomdp(session)))
    began = time.perf_counter()
    options = stormpy.io.DirectEncodingParserOptions()
    options.build_choice_labeling = True
    pomdp = stormpy.pomdp.make_canonic(stormpy.build_model_from_drn(path, options=options))
    query = stormpy.parse_properties('R{"reward"}max=? [F "done"]')[0]
    low = stormpy.pomdp.verify_with_belief_unfolding(pomdp, query).value
    high = stormpy.pomdp.verify_with_belief_discretization(pomdp, query,
                                                           resolution=resolution).value
    return low, high, time.perf_counter() - began


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", default="3x2,4x2,6x2",
                        help="rounds x triggers of the shortened models (default 3x2,4x2,6x2)")
    parser.add_argument("--resolution", type=int, default=4,
                        help="Storm's discretisation resolution (default 4)")
    parser.add_argument("--sessions", type=int, default=4000,
                        help="sessions of the belief-tracking strategy (default 4000)")
    args = parser.parse_args()
    from rtplan.model import load_model
    bundled = load_model()
    print("1. bundled model, emotion 80 %, confusion 75 %, relevance 90 %")
    for limit in (10.0, 60.0):
        session, built, b = ours(bundled, limit)
        print(f"   compile {built:.1f} s ({session.product.n_states} states, "
              f"{session.product.mdp.indices.size} transitions); after {limit:.0f} s: "
              f"[{b.lower:.6g}, {b.upper:.6g}], gap {100 * b.gap / abs(b.upper):.2f} % "
              f"(target 1 % in 10 s); fully observed {b.mdp_upper:.6g}, informed "
              f"{b.informed_upper:.6g}")
    mean, se = belief_greedy(session, args.sessions)
    print(f"   a belief-tracking strategy, greedy on the fast informed bound (an estimate, "
          f"not a bound): {mean:.4g} +- {se:.2g} over {args.sessions} sessions")
    print("2. shortened, undiscounted, beside Storm")
    print(f"   {'size':>5} {'ours':>22} {'s':>6} {'storm':>22} {'s':>6} {'gap ours':>9} "
          f"{'gap storm':>9}")
    with tempfile.TemporaryDirectory() as tmp:
        for size in args.sizes.split(","):
            rounds, triggers = (int(x) for x in size.split("x"))
            model = dataclasses.replace(bundled, episode=dataclasses.replace(
                bundled.episode, max_rounds=rounds, max_triggers=triggers, gamma=1.0))
            began = time.perf_counter()
            session, _, b = ours(model, 10.0)
            mine = time.perf_counter() - began
            low, high, theirs = storm(session, Path(tmp), args.resolution)
            print(f"   {size:>5} [{b.lower:9.5g}, {b.upper:9.5g}] {mine:6.2f} "
                  f"[{low:9.5g}, {high:9.5g}] {theirs:6.2f} {b.gap:9.3g} {high - low:9.3g}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
