"""Regenerate the figures and tables of the paper's Section 4, for R1 and R2, into a folder.

Alongside them goes ``summary.md``. It puts our numbers beside the paper's claims (QL beats
random; greedy beats epsilon-greedy; the return converges within ~200 epochs and the Q-value
sum within ~800; the policy of the last 600 episodes still changes). For each claim it says
whether the claim holds here and why, and whether the exact optimum and QL's pi*' reproduce the
strategy the paper reports.

    python analyses/reproduce_paper.py --out paper_results [--seeds 5] [--epochs 1500]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from rtplan import load_model
from rtplan.output.files import OutputFolder
from rtplan.output.progress import Progress
from rtplan.paper.figures import fig2_figure, output_files, output_names
from rtplan.ql.compare import compare
from rtplan.ql.contract import VARIANTS as LEARNERS
from rtplan.ql.protocol import ProtocolSettings

VARIANTS = tuple(LEARNERS)


def moving_average(x: np.ndarray, width: int = 20) -> np.ndarray:
    kernel = np.ones(width) / width
    return np.convolve(x, kernel, mode="valid")


def settle_epoch(curve: np.ndarray, tolerance: float, final_window: int) -> int | None:
    """First epoch at which the 20-epoch moving average comes within ``tolerance`` (relative)
    of the curve's final level (the mean of its last ``final_window`` epochs): where a rising
    learning curve, read by eye, has converged."""
    final = curve[-final_window:].mean()
    ma = moving_average(curve)
    inside = np.flatnonzero(np.abs(ma - final) <= tolerance * abs(final))
    return int(inside[0] + 19) if inside.size else None


def quiet_epoch(change: np.ndarray, final_window: int = 300) -> int | None:
    """First epoch from which the 20-epoch moving average of ``change`` (given for epochs
    1, 2, ...) stays below twice its final level (its mean over the last ``final_window``
    epochs) to the end. With a constant learning rate the Q-value update never reaches 0: it
    settles on a noise floor, and this is where it has."""
    ma = moving_average(change)
    above = np.flatnonzero(ma >= 2 * change[-final_window:].mean())
    if above.size == ma.size:
        return None
    return int(above[-1] + 1 + 20) if above.size else 20


CONVERGENCE_RULE = ("Convergence is read as a reader of a figure would: the first epoch at which "
                    "the 20-epoch moving average comes within 2 % (return) or 1 % (Q-value sum) "
                    "of its final level (the mean of the last 300 / 100 epochs), and for the "
                    "Q-value update the first epoch from which its 20-epoch average stays "
                    "below twice its final level (the mean of the last 300); a claim of "
                    "\"within ~N epochs\" holds up to 1.25 N.")


def optimum_depends_on(optimum) -> list[str]:
    """What the exact optimum's first-round action depends on besides the PwD state, among
    "the bad-moment run" (k), "the round" and "the trigger": each named only if some
    reachable state's action changes with it."""
    reachable = optimum.reachable()
    strategy, changes = optimum.strategy(), optimum.changes()
    on_k = any(len({strategy[s][k] for k in ks}) > 1 for s, ks in reachable.items())
    on_round = any(changes[s][k]["rounds"] for s, ks in reachable.items() for k in ks)
    on_trigger = any(changes[s][k]["triggers"] for s, ks in reachable.items() for k in ks)
    return [name for name, yes in (("the bad-moment run", on_k), ("the round", on_round),
                                   ("the trigger", on_trigger)) if yes]


def depends_sentence(optimum) -> str:
    """The clause that says what a Q over PwD states cannot see, computed from the optimum."""
    names = optimum_depends_on(optimum)
    if not names:
        return ("; the optimum itself depends on the PwD state alone, so a Q over PwD states "
                "could represent it")
    listed = names[0] if len(names) == 1 else ", ".join(names[:-1]) + " or " + names[-1]
    return (f". A Q over PwD states also cannot see {listed}, on which the optimum's "
            "first-round action depends")


def claims(c) -> list[tuple[str, str, bool, str]]:
    """(claim, our numbers, holds, why) for the revised learner."""
    runs = c.runs["revised"]
    rows = {r.name: r for r in c.rows}
    eps = np.mean([r.train_returns[-100:, :, 0].mean() for r in runs])
    greedy = np.mean([r.greedy_returns[-100:, 0].mean() for r in runs])
    rnd = np.mean([r.random_returns[:, 0].mean() for r in runs])
    ret_curve = np.mean([r.train_returns[:, :, 0].mean(axis=1) for r in runs], axis=0)
    q_curve = np.mean([r.qsum for r in runs], axis=0)
    ret_epoch = settle_epoch(ret_curve, 0.02, 300)
    q_epoch = settle_epoch(q_curve, 0.01, 100)
    update = np.mean([r.qsum_change[1:] for r in runs], axis=0)     # epochs 1, 2, ...
    upd_epoch = quiet_epoch(update)
    floor = update[-300:].mean()
    distinct = [r.distinct_last for r in runs]
    margins = sorted(((entry["margin"], state, k, entry["best"], entry["runner_up"])
                      for state, by_k in c.optimum.margins().items()
                      for k, entry in by_k.items()
                      if int(k) == c.optimum.decision_k()[state]))[:3]
    margin_text = "; ".join(f"{s} (k={k}): {b} over {r} by {m:.3f}" for m, s, k, b, r in margins)
    out = [
        ("epsilon-greedy QL earns much more than the random strategy",
         f"epsilon-greedy {eps:.1f} vs random {rnd:.1f} per session (last 100 epochs; exact: "
         f"random {rows['random'].metrics['value_undiscounted']:.1f}, pi*' "
         f"{rows['revised'].metrics['value_undiscounted']:.1f})", eps > rnd,
         "the random strategy keeps provoking bad moments (exact share of bad moments "
         f"{rows['random'].metrics['bad_share']:.2f} vs "
         f"{rows['revised'].metrics['bad_share']:.2f}) "
         f"and so the choice, and the PwD stops with probability "
         f"{rows['random'].metrics['p_stop']:.2f} vs {rows['revised'].metrics['p_stop']:.2f}"),
        ("greedy QL earns more than epsilon-greedy QL",
         f"greedy {greedy:.1f} vs epsilon-greedy {eps:.1f} (last 100 epochs)", greedy > eps,
         "exploration (epsilon = 0.1) takes a random action one round in ten, and a single "
         "wrong prompt can start a run of bad moments"),
        ("the average return converges within ~200 epochs",
         f"the 20-epoch average comes within 2 % of its final level at epoch {ret_epoch}",
         ret_epoch is not None and ret_epoch <= 250,
         "the return rises until the greedy strategy handles bad moments; later changes of "
         "the strategy move its exact value little (exact_value_curve.png)"),
        ("the Q-value sum converges within ~800 epochs",
         f"the 20-epoch average comes within 1 % of its final level at epoch {q_epoch}",
         q_epoch is not None and q_epoch <= 1000,
         "with alpha = 0.05, rarely visited (state, action) pairs keep rising long after the "
         "return has settled (the middle panel of fig1_learning_revised.png)"),
        ("the Q-value update converges within ~800 epochs",
         "the 20-epoch average of the relative change of the Q-value sum stays below twice "
         f"its final level ({floor:.1e} per epoch) "
         + (f"from epoch {upd_epoch}" if upd_epoch is not None else "at no epoch"),
         upd_epoch is not None and upd_epoch <= 1000,
         "with a constant learning rate the change never reaches 0; it falls to a noise floor "
         "set by alpha and the rarely visited pairs (the right panel of "
         "fig1_learning_revised.png)"),
        ("the greedy policy of the last 600 episodes still changes",
         f"distinct greedy strategies in the last 600 sessions, per seed: {distinct}",
         min(distinct) > 1,
         "the optimum's decision margins are small where the learner hesitates (the smallest, "
         f"at reachable states: {margin_text}); with alpha = 0.05 the noise in Q exceeds them"
         + depends_sentence(c.optimum)),
    ]
    return out


def learned_strategies(c_by_reward, seed_index: int) -> dict[str, dict[str, str]]:
    """Revised QL's pi*' of one seed, per reward set, as {state: action} (at the k each state
    is decided with)."""
    model = next(iter(c_by_reward.values())).model
    out = {}
    for reward, c in c_by_reward.items():
        at_k = c.optimum.decision_k()
        policy = c.runs["revised"][seed_index].best.policy
        out[reward] = {st.name: model.actions[policy[s, at_k[st.name]]]
                       for s, st in enumerate(model.states)}
    return out


def exact_strategies(c_by_reward) -> dict[str, dict[str, str]]:
    """The exact optimum's first-round action per state, per reward set."""
    return {reward: c.optimum.first_round() for reward, c in c_by_reward.items()}


def fact_table(c_by_reward, seeds) -> tuple[list[str], list[float], str]:
    """The table fact x seed (does revised QL's pi*' of that seed take the paper's action?),
    with the exact optimum's verdict and margin beside each fact; the share of facts met per
    seed; and a sentence naming the facts missed most often, with their margins (the smaller
    the margin, the less Q-noise it takes to miss it)."""
    from rtplan.paper.fidelity import decision_margins, facts_met, paper_facts
    model = next(iter(c_by_reward.values())).model
    facts = paper_facts(model)
    margins = {r: decision_margins(model, r) for r in c_by_reward}
    margin = [margins[r][model.state_names.index(s), model.actions.index(a)]
              for _, r, s, a in facts]
    exact = facts_met(facts, exact_strategies(c_by_reward))
    per_seed = [facts_met(facts, learned_strategies(c_by_reward, i)) for i in range(len(seeds))]
    head = " | ".join(f"seed {s}" for s in seeds)
    lines = [f"| source | reward | state | paper | exact optimum (margin) | {head} | QL met |",
             "|---|---|---|---|---|" + "---|" * len(seeds) + "---:|"]
    for i, (source, reward, state, action) in enumerate(facts):
        marks = " | ".join("✓" if met[i] else "✗" for met in per_seed)
        share = sum(met[i] for met in per_seed) / len(seeds)
        lines.append(f"| {source} | {reward} | {state} | {action} | "
                     f"{'✓' if exact[i] else '✗'} ({margin[i]:+.3f}) | {marks} | {share:.0%} |")
    shares = [sum(met) / len(facts) for met in per_seed]
    lines.append("| | | | | facts met, per seed | "
                 + " | ".join(f"{sum(met)}/{len(facts)}" for met in per_seed)
                 + f" | mean {np.mean(shares):.0%} |")
    misses = [sum(not met[i] for met in per_seed) for i in range(len(facts))]
    order = sorted((i for i in range(len(facts)) if misses[i]), key=lambda i: -misses[i])
    if not order:
        return lines, shares, "Every seed's pi*' meets every fact."
    parts = [f"{facts[i][1]} {facts[i][2]} {facts[i][3]} (missed by {misses[i]} of "
             f"{len(seeds)} seeds; exact margin {margin[i]:+.3f})" for i in order[:3]]
    return lines, shares, (
        "Missed most often: " + "; ".join(parts) + ". A margin is the Q-value by which the "
        "exact optimum prefers the paper's action; a learner's Q carries noise of that order "
        "with alpha = 0.05, so small margins are where it errs.")


def rows_table(c) -> list[str]:
    lines = ["| strategy | return | value (disc.) | gap % | P(stop) | rounds | RR | bad share "
             "| differs |", "|---|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for r in c.rows:
        m = r.metrics

        def sd(key, r=r):
            return f" ± {r.sd[key]:.2f}" if r.seeds and r.seeds > 1 else ""
        differs = "-" if r.differs is None else f"{r.differs:.1f}"
        lines.append(f"| {r.name} | {m['value_undiscounted']:.2f}{sd('value_undiscounted')} | "
                     f"{m['value']:.3f}{sd('value')} | {r.gap_pct:.2f} | {m['p_stop']:.3f} | "
                     f"{m['expected_rounds']:.2f} | {m['expected_rr']:.2f} | "
                     f"{m['bad_share']:.3f} | {differs} |")
    return lines


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--model", default="yuan2021")
    parser.add_argument("--out", default="paper_results")
    parser.add_argument("--seeds", type=int, default=5)
    parser.add_argument("--epochs", type=int, default=1500)
    parser.add_argument("--quiet", action="store_true")
    args = parser.parse_args(argv)
    model = load_model(args.model)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    top = OutputFolder(out, ("summary.md", "fig2_policy_R1_R2.png"))
    folders = {reward: OutputFolder(out / reward, output_names(VARIANTS))
               for reward in ("R1", "R2")}
    settings = ProtocolSettings(epochs=args.epochs, last_n=min(600, args.epochs * 30))
    seeds = list(range(args.seeds))
    by_reward = {}
    # two reward sets; compare() ticks twice per run (the run, then its exact curve)
    with Progress(2 * 2 * len(VARIANTS) * len(seeds), "reproducing",
                  enabled=False if args.quiet else None) as bar:
        for reward in ("R1", "R2"):
            c = compare(model, reward, VARIANTS, seeds, settings, progress=bar)
            by_reward[reward] = c
            with folders[reward] as folder:
                for name, content in output_files(c).items():
                    folder.add(name, content)
                folder.commit()
    figure = fig2_figure(model, learned_strategies(by_reward, 0), exact_strategies(by_reward),
                         f"revised QL pi*' (seed {seeds[0]})")
    facts, shares, hardest = fact_table(by_reward, seeds)

    md = ["# Yuan et al. (2021), Section 4, reproduced with rtplan", "",
          f"Model `{model.name}` ({model.source}); {args.epochs} epochs x 30 episodes, seeds "
          f"{seeds}. Every table entry is an exact evaluation of the strategy on the episodic "
          "model; the curves in `R1/` and `R2/` are Monte Carlo with the exact values beside "
          "them. `fig2_policy_R1_R2.png` is the paper's Fig. 2 (revised QL's pi*' beside the "
          "exact optimum).", "", CONVERGENCE_RULE, ""]
    for reward, c in by_reward.items():
        md += [f"## Reward {reward}", "", *rows_table(c), "",
               "| the paper says | here | holds | why |", "|---|---|---|---|"]
        for claim, ours, holds, why in claims(c):
            md.append(f"| {claim} | {ours} | {'yes' if holds else 'no'} | {why} |")
        md.append("")
    md += ["## The strategy the paper reports, per seed", "",
           "Each fact is a (reward set, PwD state, action) the paper reports: the Results "
           "text's seven and Table 2's ten state -> action pairs under R1 (where the two "
           "disagree, at NR-Pos-No under R1, Table 2 decides). The exact optimum is "
           "time-dependent; shown is its first-round action at the bad-moment run each state is "
           "reached with, and its margin for the paper's action. QL's pi*' is over PwD states.",
           "", *facts, "",
           f"Revised QL's pi*' meets {np.mean(shares):.0%} of the facts on average over "
           f"{len(seeds)} seeds (from {min(shares):.0%} to {max(shares):.0%}). "
           + hardest, ""]
    with top:
        top.add("summary.md", "\n".join(md))
        top.add("fig2_policy_R1_R2.png", figure)
        top.commit()
    print(f"wrote {out}/summary.md, {out}/fig2_policy_R1_R2.png, {out}/R1/, {out}/R2/")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
