"""``rtplan study``: how many logged sessions a study needs (rtplan.data.sample_size)."""

from __future__ import annotations

import argparse

from .common import (
    add_model_option,
    add_output_folder,
    add_output_options,
    add_policy_option,
    add_reward_option,
    add_seed_option,
    read_line,
    wrote_lines,
)

FILES = ("study.png", "study.csv", "study.json")
BAND = (0.1, 0.9)          # the quantiles of the regret band the table and figure show
AGREEMENT, REGRET_PCT = 0.95, 1.0     # what a study size must reach: mean agreement, regret


def add_parser(sub) -> None:
    """Add the subcommand to the subparsers ``sub``."""
    p = sub.add_parser(
        "study", help="how many logged sessions a study needs",
        description=(
            "For each study size: simulate that many sessions under a logging strategy, fit "
            "the posterior-mean model (prior: uniform rows, --prior-strength C), and judge its "
            "exact optimum on the true model: how often it takes the true first-round action "
            "per state, its regret, and P(stop) under it. --out DIR writes study.png, "
            "study.csv and study.json."))
    add_model_option(p)
    add_reward_option(p)
    p.add_argument("--sessions", type=int, nargs="+", default=[10, 30, 100, 300, 1000],
                   metavar="N", help="study sizes (default 10 30 100 300 1000)")
    p.add_argument("--replicates", type=int, default=200, help="studies per size (default 200)")
    add_policy_option(p, "random", "the logging strategy (random: as an exploratory study)")
    p.add_argument("--prior-strength", type=float, default=1.0, metavar="C",
                   help="the uniform prior counts as C observations of each row (default 1)")
    add_seed_option(p)
    add_output_folder(p, "write the figure, CSV and JSON into this folder")
    add_output_options(p)
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """Check the options and the folder, run the study, report."""
    from ..data.sample_size import run_study
    from ..output.files import OutputFolder
    from ..output.jsonout import dumps
    from ..output.progress import Progress
    from .common import load, progress_enabled
    out = OutputFolder(args.out, FILES) if args.out else None
    model = load(args)
    total = len(args.sessions) * args.replicates
    with Progress(total, "study: replicates", enabled=progress_enabled(args)) as bar:
        found = run_study(model, args.reward, args.sessions, args.replicates, args.policy,
                          prior_strength=args.prior_strength, seed=args.seed, progress=bar)
    from ..strategies.named import STRATEGIES
    d = {"read": [model.source] + ([args.policy] if args.policy not in STRATEGIES else []),
         "wrote": [str(out.path / name) for name in FILES] if out is not None else [],
         **data(found)}
    if out is not None:
        with out:
            out.add("study.png", figure(found))
            out.add("study.csv", csv(d))
            out.add("study.json", dumps(d))
            out.commit()
    print(dumps(d) if args.json else render(d))
    return 0


def data(study) -> dict:
    """The study as JSON: settings, the truth, and per size its summaries."""
    import numpy as np
    names = study.model.state_names
    return {
        "model": study.model.name, "reward": study.reward_set, "policy": study.policy,
        "prior": "uniform rows", "prior_strength": study.prior_strength,
        "replicates": study.replicates, "seed": study.seed,
        "true_value": study.true_value, "true_p_stop": study.true_p_stop,
        "sizes": [{"sessions": s.sessions,
                   "agreement_mean": float(s.agreement.mean()),
                   "agreement_min": float(s.agreement.min()),
                   "agreement": {n: float(a) for n, a in zip(names, s.agreement, strict=True)},
                   "all_agree": s.all_agree,
                   "regret_pct_mean": float(s.regret_pct.mean()),
                   "regret_quantiles": list(BAND),
                   "regret_pct_q10": float(np.quantile(s.regret_pct, BAND[0])),
                   "regret_pct_q90": float(np.quantile(s.regret_pct, BAND[1])),
                   "p_stop_mean": float(s.p_stop.mean())} for s in study.sizes],
        "targets": {"agreement_mean": AGREEMENT, "regret_pct_mean": REGRET_PCT},
        "first_size_meeting_targets": study.first_size(AGREEMENT, REGRET_PCT),
    }


def csv(d: dict) -> str:
    """One row per study size."""
    keys = ["sessions", "agreement_mean", "agreement_min", "all_agree", "regret_pct_mean",
            "regret_pct_q10", "regret_pct_q90", "p_stop_mean"]
    return "\n".join([",".join(keys)] + [",".join(repr(s[k]) for k in keys)
                                         for s in d["sizes"]]) + "\n"


def render(d: dict) -> str:
    """The study as text."""
    from ..output.tables import number, table
    rows = [[s["sessions"], number(s["agreement_mean"], ".3f"), number(s["agreement_min"], ".3f"),
             number(s["all_agree"], ".3f"),
             f"{s['regret_pct_mean']:.2f} ({s['regret_pct_q10']:.2f}–{s['regret_pct_q90']:.2f})",
             number(s["p_stop_mean"], ".3f")] for s in d["sizes"]]
    first = d["first_size_meeting_targets"]
    target = (f"a mean agreement of {100 * AGREEMENT:g} % and a mean regret below "
              f"{REGRET_PCT:g} %")
    verdict = (f"{first} sessions reach {target}" if first is not None
               else f"no size here reaches {target}")
    lines = [f"rtplan study: {read_line(*d['read'])} (model {d['model']}), reward "
             f"{d['reward']}, logging strategy "
             f"{d['policy']}, prior uniform x {d['prior_strength']:g}, {d['replicates']} "
             f"replicates per size, seed {d['seed']}; true optimum {d['true_value']:.6g}, "
             f"P(stop) {d['true_p_stop']:.3f}", "",
             table(["sessions", "agreement (mean over states)", "worst state", "all states",
                    "regret % (10–90 %)", "P(stop)"], rows, "rrrrrr"), "", verdict + "."]
    return "\n".join(lines + wrote_lines(d["wrote"]))


def figure(study) -> bytes:
    """Regret and agreement against the study size, with bands."""
    import numpy as np

    from ..output.figures import png, pyplot
    plt = pyplot()
    n = np.array([s.sessions for s in study.sizes])
    fig, (left, right) = plt.subplots(1, 2, figsize=(12, 4.6), layout="constrained")
    floor = 1e-3           # a log axis: regrets of 0 (the optimum found) are drawn at 0.001 %
    mean = np.maximum([s.regret_pct.mean() for s in study.sizes], floor)
    low = np.maximum([np.quantile(s.regret_pct, BAND[0]) for s in study.sizes], floor)
    high = np.maximum([np.quantile(s.regret_pct, BAND[1]) for s in study.sizes], floor)
    left.fill_between(n, low, high, alpha=0.25, color="tab:red", label="10–90 % of studies")
    left.plot(n, mean, "o-", color="tab:red", label="mean")
    left.axhline(1.0, color="gray", ls="--", lw=1, label="1 %")
    left.set_xscale("log")
    left.set_yscale("log")
    left.set_xlabel("logged sessions")
    left.set_ylabel("regret of the fitted optimum on the true model (%, log)")
    left.set_title("what the fitted strategy loses")
    agree = np.array([s.agreement for s in study.sizes])
    right.fill_between(n, agree.min(axis=1), agree.max(axis=1), alpha=0.2, color="tab:blue",
                       label="states: worst to best")
    right.plot(n, agree.mean(axis=1), "o-", color="tab:blue", label="mean over states")
    right.plot(n, [s.all_agree for s in study.sizes], "s--", color="tab:green",
               label="every state at once")
    right.axhline(0.95, color="gray", ls="--", lw=1, label="95 %")
    right.set_xscale("log")
    right.set_ylim(-0.02, 1.02)
    right.set_xlabel("logged sessions")
    right.set_ylabel("share of studies taking the true first-round action")
    right.set_title("does the study find the optimal strategy?")
    for ax in (left, right):
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.suptitle(f"How many sessions? {study.model.name}, {study.reward_set}, logging "
                 f"{study.policy}, {study.replicates} studies per size")
    return png(fig)
