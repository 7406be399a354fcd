"""The paper's figures (Fig. 1, Fig. 2) and Table-2 sessions, drawn from a comparison
(:mod:`rtplan.ql.compare`); each figure is returned as PNG bytes (:mod:`rtplan.output.figures`).

Bands are 95 % confidence intervals of the mean over seeds (mean +- 1.96 sd / sqrt(n)); on a
log axis, of the geometric mean (the same on log values). With one seed only the line is
drawn. Beside every Monte Carlo curve stands the exact value of the same strategy, from exact
evaluation, drawn on top of it in a darker shade.
"""

from __future__ import annotations

import numpy as np

from ..output.figures import png, pyplot


def _band(ax, x, runs, label, color, log: bool = False, **kw):
    runs = np.atleast_2d(np.asarray(runs, dtype=float))
    if log:            # a band of the geometric mean: never below zero on the log axis
        runs = np.log(np.maximum(runs, np.finfo(float).tiny))
    mean = runs.mean(axis=0)
    lo = hi = mean
    if runs.shape[0] > 1:
        half = 1.96 * runs.std(axis=0, ddof=1) / np.sqrt(runs.shape[0])
        lo, hi = mean - half, mean + half
    if log:
        mean, lo, hi = np.exp(mean), np.exp(lo), np.exp(hi)
    ax.plot(x, mean, color=color, label=label, lw=1.0, **kw)
    if runs.shape[0] > 1:
        ax.fill_between(x, lo, hi, color=color, alpha=0.25, lw=0)


def learning_figure(comparison, variant: str) -> bytes:
    """The paper's Fig. 1 for one variant: return per epoch (epsilon-greedy, greedy, random)
    with the exact values beside them; Q-value sum; Q-value update."""
    plt = pyplot()
    runs = comparison.runs[variant]
    epochs = np.arange(runs[0].settings.epochs)
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.6), layout="constrained")
    ax = axes[0]
    _band(ax, epochs, [r.train_returns[:, :, 0].mean(axis=1) for r in runs],
          "epsilon-greedy QL (MC)", "#9ecae1")
    _band(ax, epochs, [r.greedy_returns[:, 0] for r in runs], "greedy QL (MC)", "#a1d99b")
    _band(ax, epochs, [r.random_returns[:, 0] for r in runs], "random action (MC)", "#bdbdbd")
    rows = {r.name: r for r in comparison.rows}
    # the exact values on top, dark and thick: the MC curves scatter around them
    ax.plot(comparison.curve_epochs, comparison.curves[variant][:, :, 1].mean(axis=0),
            color="#00441b", lw=2.2, label="greedy QL, exact", zorder=5)
    ax.axhline(rows["optimum"].metrics["value_undiscounted"], color="tab:red", ls="--",
               lw=1.6, label="optimum, exact", zorder=6)
    ax.axhline(rows["random"].metrics["value_undiscounted"], color="black", ls=":", lw=1.6,
               label="random, exact", zorder=6)
    ax.set(xlabel="epoch", ylabel="average return per epoch (undiscounted)",
           title=f"{variant} QL, reward {comparison.reward_set}")
    # below the axes, where it covers no data
    ax.legend(fontsize=8, ncol=2, loc="upper center", bbox_to_anchor=(0.5, -0.16),
              frameon=False)
    _band(axes[1], epochs, [r.qsum for r in runs], "Q-value sum", "tab:purple")
    axes[1].set(xlabel="epoch", ylabel="Q-value sum (epoch average)", title="Q-value sum")
    _band(axes[2], epochs[1:], [r.qsum_change[1:] for r in runs], "relative change",
          "tab:orange", log=True)
    axes[2].set(xlabel="epoch", ylabel="|relative change| of the Q-value sum",
                title="Q-value update", yscale="log")
    return png(fig)


WIDTH_IN, DPI = 8.0, 100     # figures drawn to be read at 800 px: text >= 9 px at 7 pt


def policy_chart(model, columns: list[tuple[str, dict[str, str]]], title: str):
    """The strategies of ``columns`` side by side, as a table a person reads: a row per PwD
    state, a column per strategy ((heading, {state: action}), the exact optimum first), each
    cell the action's name on its colour; a cell boxed where the strategy differs from the
    first column's. Returns the matplotlib figure."""
    from matplotlib.patches import Rectangle
    plt = pyplot()
    names = model.state_names
    palette = plt.get_cmap("tab10" if model.n_actions <= 10 else "tab20")
    colour = {a: palette(i) for i, a in enumerate(model.actions)}
    rows, cols = len(names), len(columns)
    fig, ax = plt.subplots(figsize=(WIDTH_IN, 0.3 * rows + 1.4), layout="constrained")
    reference = columns[0][1]
    for j, (_, strategy) in enumerate(columns):
        for i, state in enumerate(names):
            action = strategy[state]
            differs = j > 0 and action != reference[state]
            ax.add_patch(Rectangle((j + 0.04, i + 0.08), 0.92, 0.84,
                                   facecolor=(*colour[action][:3], 0.35),
                                   edgecolor="black" if differs else "none",
                                   linewidth=2.0 if differs else 0))
            ax.text(j + 0.5, i + 0.5, action + (" *" if differs else ""), ha="center",
                    va="center", fontsize=8, fontweight="bold" if differs else "normal")
    ax.set_xlim(0, cols)
    ax.set_ylim(rows, 0)
    ax.set_xticks(np.arange(cols) + 0.5, [heading for heading, _ in columns], fontsize=8)
    ax.xaxis.tick_top()
    ax.set_yticks(np.arange(rows) + 0.5, names, fontsize=8)
    ax.tick_params(length=0)
    for side in ax.spines.values():
        side.set_visible(False)
    ax.set_title(title, fontsize=9, loc="left")
    return fig


def policy_figure(model, columns: list[tuple[str, dict[str, str]]], title: str) -> bytes:
    """:func:`policy_chart` as PNG bytes, 800 px wide."""
    return png(policy_chart(model, columns, title), dpi=DPI, tight=False)


def fig2_figure(model, learned: dict[str, dict[str, str]], exact: dict[str, dict[str, str]],
                learned_label: str) -> bytes:
    """The paper's Fig. 2 as it draws it: over the 18 PwD states, R1's learned pi*' (blue
    squares) and R2's (red circles) in one panel; the exact optima, drawn the same way, in a
    second. ``learned`` and ``exact``: reward set -> {state: action}."""
    plt = pyplot()
    names = model.state_names
    x = np.arange(len(names))
    styles = {"R1": dict(marker="s", s=110, facecolors="none", edgecolors="tab:blue",
                         linewidths=1.6),
              "R2": dict(marker="o", s=34, color="tab:red")}
    fig, axes = plt.subplots(1, 2, figsize=(14, 5), layout="constrained", sharey=True)
    for ax, (title, strategies) in zip(axes, ((learned_label, learned),
                                              ("exact optimum (first round)", exact)),
                                       strict=True):
        for reward_set, strategy in strategies.items():
            y = [model.actions.index(strategy[n]) for n in names]
            ax.scatter(x, y, label=reward_set, **styles.get(reward_set, {}))
        differ = [i for i, n in enumerate(names)
                  if len({s[n] for s in strategies.values()}) > 1]
        for i in differ:
            ax.axvspan(i - 0.45, i + 0.45, color="0.9", zorder=0)
        ax.set_xticks(x, names, rotation=75, fontsize=8)
        ax.set_yticks(range(model.n_actions),
                      [f"a{i + 1} {a}" for i, a in enumerate(model.actions)])
        ax.set_ylim(-0.5, model.n_actions - 0.5)
        ax.set_title(f"{title}: R1 and R2 differ in {len(differ)} states (shaded)")
        ax.grid(alpha=0.3)
        ax.legend(loc="upper right", fontsize=9)
    return png(fig)


def exact_curve_figure(comparison) -> bytes:
    """Exact discounted value of each variant's greedy strategy, epoch by epoch."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(7, 4))
    colors = {"revised": "tab:blue", "standard": "tab:orange", "counter-aware": "tab:green"}
    for variant, curve in comparison.curves.items():
        _band(ax, comparison.curve_epochs, curve[:, :, 0], variant, colors.get(variant, "k"))
    opt = next(r for r in comparison.rows if r.name == "optimum")
    ax.axhline(opt.metrics["value"], color="tab:red", ls=":", label="optimum")
    ax.set(xlabel="epoch", ylabel="exact value of the greedy strategy (discounted)",
           title=f"Exact value of QL's greedy strategy, reward {comparison.reward_set}")
    ax.legend(fontsize=8)
    return png(fig)


def trajectory_rows(model, trajectories: np.ndarray) -> list[dict]:
    """The sessions of pi*' as rows: session, step, state (name and [rel, emo, conf]), k,
    action (0-indexed as in the paper: 6 = offer choice) and the PwD's choice."""
    choice = {0: "Stop", 1: "Continue", 2: "Change picture"}
    from ..model import index_form
    names = (*model.actions, model.forced_action)
    paper = model.space.is_paper      # only the paper's space has an index form
    out = []
    for i, traj in enumerate(trajectories):
        for step, s, k, a, outcome in traj[traj[:, 0] >= 0]:
            st = model.states[s]
            out.append({"session": i, "step": int(step), "state": st.name,
                        **({"index_form": index_form(st)} if paper else {}), "k": int(k),
                        "action": int(a), "action_name": names[a],
                        "choice": choice[outcome] if outcome >= 0 else ""})
    return out


def trajectory_csv(rows: list[dict]) -> str:
    """The rows as CSV text, one column per key."""
    import csv
    import io
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=list(rows[0]) if rows else ["session"])
    writer.writeheader()
    writer.writerows(rows)
    return buffer.getvalue()


def trajectory_markdown(rows: list[dict], session: int = 0) -> str:
    """One session's rows as the paper's Table 2, in Markdown."""
    lines = ["| Step | State [rel, emo, conf] | Action |", "|---:|---|---|"]
    for r in rows:
        if r["session"] == session:
            action = f"{r['action']} ({r['action_name']})"
            if r["choice"]:
                action += f" ({r['choice']})"
            lines.append(f"| {r['step']} | {r['state']} {r.get('index_form', '')} | {action} |")
    return "\n".join(lines) + "\n"


def policy_columns(c) -> tuple[list[tuple[str, dict[str, str]]], str]:
    """The compare-ql Fig. 2: the exact optimum's first-round action beside each learner's
    pi*' (the one most seeds found, and which seeds those are), and its title."""
    columns = [("exact optimum", c.optimum.first_round())]
    for variant in c.runs:
        row = next(r for r in c.rows if r.name == variant)
        seeds = row.policy_seeds
        columns.append((f"{variant}\npi*' of seed {seeds[0]}\n(found by {len(seeds)} of "
                        f"{row.seeds} seeds)", row.policy))
    title = (f"First-round action per PwD state, reward {c.reward_set}: the exact optimum and "
             f"each learner's pi*'\n(the strategy most seeds found; * and boxed: it differs "
             f"from the optimum)")
    return columns, title


def output_names(variants) -> list[str]:
    """The files of a comparison of these learners (:func:`output_files`)."""
    return ([f"fig1_learning_{v}.png" for v in variants]
            + ["fig2_policy.png", "exact_value_curve.png"]
            + [f"table2_{v}.{ext}" for v in variants for ext in ("csv", "md")])


def output_files(c) -> dict[str, bytes | str]:
    """The figures and tables of the comparison ``c``, by file name: Fig. 1 per learner,
    Fig. 2, the exact-value curves, and Table 2 (CSV and Markdown) per learner."""
    out: dict[str, bytes | str] = {}
    for variant in c.runs:
        out[f"fig1_learning_{variant}.png"] = learning_figure(c, variant)
    if c.runs:
        out["fig2_policy.png"] = policy_figure(c.model, *policy_columns(c))
        out["exact_value_curve.png"] = exact_curve_figure(c)
    for variant, runs in c.runs.items():
        rows = trajectory_rows(c.model, runs[0].trajectories)
        out[f"table2_{variant}.csv"] = trajectory_csv(rows)
        out[f"table2_{variant}.md"] = (f"# Sessions of pi*' ({variant} QL, seed {runs[0].seed}, "
                                       f"reward {c.reward_set}): session 0\n\n"
                                       + trajectory_markdown(rows))
    return out
