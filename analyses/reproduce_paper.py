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
from rtplan.compare import compare
from rtplan.model.paper import POLICY_FACTS, POLICY_FACTS_UNCERTAIN
from rtplan.output.files import OutputFolder
from rtplan.output.progress import Progress
from rtplan.paper_figures import output_files, output_names, policy_figure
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


CONVERGENCE_RULE = ("Convergence is read as a reader of a figure would: the first epoch at which "
                    "the 20-epoch moving average comes within 2 % (return) or 1 % (Q-value sum) "
                    "of its final level (the mean of the last 300 / 100 epochs); a claim of "
                    "\"within ~N epochs\" holds up to 1.25 N.")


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
        ("the greedy policy of the last 600 episodes still changes",
         f"distinct greedy strategies in the last 600 sessions, per seed: {distinct}",
         min(distinct) > 1,
         "the optimum's decision margins are small where the learner hesitates (the smallest, "
         f"at reachable states: {margin_text}); with alpha = 0.05 the noise in Q exceeds them. "
         "A Q over PwD states also cannot see the bad-moment run, the round or the trigger, on "
         "which the optimum depends"),
    ]
    return out


def fact_lines(c_by_reward) -> list[str]:
    lines = ["| reward | state | paper | exact optimum | revised QL pi*' (most common) |",
             "|---|---|---|---|---|"]
    for reward, state, action in POLICY_FACTS + POLICY_FACTS_UNCERTAIN:
        c = c_by_reward[reward]
        exact = c.optimum.strategy()[state][c.optimum.decision_k()[state]]
        ql = next(r for r in c.rows if r.name == "revised").policy[state]
        mark = "" if (reward, state, action) in POLICY_FACTS else " (uncertain in the paper)"
        lines.append(f"| {reward} | {state} | {action}{mark} | {exact}"
                     f"{' ✓' if exact == action else ' ✗'} | "
                     f"{ql}{' ✓' if ql == action else ' ✗'} |")
    return lines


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
    panels = []
    for reward, c in by_reward.items():
        at_k = c.optimum.decision_k()
        exact = {n: c.optimum.strategy()[n][at_k[n]] for n in model.state_names}
        learned = next(r for r in c.rows if r.name == "revised").policy
        panels.append((reward, exact, learned))
    figure = policy_figure(model, panels, "revised QL pi*'")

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
    md += ["## The strategy the paper reports", "", *fact_lines(by_reward), "",
           "The exact optimum is time-dependent; shown is its first-round action at the "
           "bad-moment run each state is reached with. QL's pi*' is over PwD states only.", ""]
    with top:
        top.add("summary.md", "\n".join(md))
        top.add("fig2_policy_R1_R2.png", figure)
        top.commit()
    print(f"wrote {out}/summary.md, {out}/fig2_policy_R1_R2.png, {out}/R1/, {out}/R2/")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
