"""``summary.md`` and its figures: each metric against each varied parameter, and where the
first-round strategy changes.

A figure per numeric parameter shows every point's metric (dots) and its mean at each value
of the parameter (line; ranges are cut into :data:`BINS` bins of equal width). A strategy map
per parameter shows, per PwD state and value (or bin), the first-round action most points
there choose; the table under it lists where that action changes.
"""

from __future__ import annotations

from collections import Counter
from typing import Any

import numpy as np

from ..output.tables import number
from .analyses import state_names
from .study_file import Study

BINS = 12
# the (analysis, metric) pairs a figure shows, where the study has them
PANELS = (("solve", "value"), ("solve", "p_stop"), ("solve", "rounds"),
          ("constrained", "value"), ("compare-ql", "gap_pct"), ("sensitivity", "min_margin"))


def numeric_parameters(study: Study) -> list[str]:
    """The varied parameters a figure can put on an axis."""
    return [p for p in study.parameters if p not in ("model", "reward")]


def figure_names(study: Study) -> list[str]:
    """Every figure the summary may have (declared before the run: the folder is checked)."""
    out = []
    for p in numeric_parameters(study):
        slug = p.replace(".", "_")
        out += [f"metrics_{slug}.png", f"strategy_{slug}.png"]
    return out


def _groups(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per point, the group of its x (the distinct value, or the bin), and the groups' x."""
    distinct = np.unique(x)
    if distinct.size <= BINS:
        return np.searchsorted(distinct, x), distinct
    edges = np.linspace(x.min(), x.max(), BINS + 1)
    group = np.clip(np.searchsorted(edges, x, side="right") - 1, 0, BINS - 1)
    return group, (edges[:-1] + edges[1:]) / 2


def _metric_figure(study: Study, rows: list[dict], param: str) -> bytes | None:
    from ..output.figures import png, pyplot
    panels = []
    for analysis, metric in PANELS:
        picked = [(r[param], r[metric]) for r in rows if r["analysis"] == analysis
                  and r.get(metric) is not None and r.get(param) is not None]
        if picked:
            panels.append((analysis, metric, np.array(picked, dtype=float)))
    for prop in study.properties:
        picked = [(r[param], r["result"]) for r in rows if r["analysis"] == "check"
                  and r["property"] == prop and r.get("result") is not None]
        if picked:
            panels.append(("check", prop, np.array(picked, dtype=float)))
    if not panels:
        return None
    plt = pyplot()
    cols = min(3, len(panels))
    lines = -(-len(panels) // cols)
    fig, axes = plt.subplots(lines, cols, figsize=(4.2 * cols, 3.2 * lines), squeeze=False)
    for ax, (analysis, metric, xy) in zip(axes.flat, panels, strict=False):
        finite = np.isfinite(xy).all(axis=1)
        xy = xy[finite]
        ax.scatter(xy[:, 0], xy[:, 1], s=8, alpha=0.35, color="tab:blue", label="points")
        if xy.size:
            group, centres = _groups(xy[:, 0])
            means = np.array([xy[group == g, 1].mean() if (group == g).any() else np.nan
                              for g in range(centres.size)])
            ax.plot(centres, means, color="tab:red", marker="o", ms=3, label="mean")
        ax.set_xlabel(param)
        ax.set_ylabel(metric if len(metric) < 30 else metric[:27] + "...")
        ax.set_title(analysis, fontsize=9)
        ax.grid(alpha=0.3)
    axes.flat[0].legend(fontsize=7)
    for ax in list(axes.flat)[len(panels):]:
        ax.axis("off")
    fig.suptitle(f"{study.name}: metrics against {param}", fontsize=10)
    fig.tight_layout()
    data = png(fig)
    plt.close(fig)
    return data


def strategy_map(rows: list[dict], param: str, names: list[str]) -> tuple[np.ndarray, list]:
    """Per group of ``param`` (x) and PwD state: the most common first-round optimal action
    (``solve`` rows), shape (states, groups); and the groups' x."""
    solved = [r for r in rows if r["analysis"] == "solve" and r.get("value") is not None]
    if not solved:
        return np.empty((0, 0), dtype=object), []
    x = np.array([r[param] for r in solved], dtype=float)
    group, centres = _groups(x)
    table = np.empty((len(names), centres.size), dtype=object)
    for g in range(centres.size):
        members = [solved[i] for i in np.flatnonzero(group == g)]
        for s, name in enumerate(names):
            counts = Counter(r[f"first.{name}"] for r in members if r.get(f"first.{name}"))
            table[s, g] = counts.most_common(1)[0][0] if counts else None
    return table, list(centres)


def _strategy_figure(table: np.ndarray, centres: list, param: str, study: Study) -> bytes:
    from ..output.figures import png, pyplot
    plt = pyplot()
    # every action of the study's models, in their order: one colour per action in every map
    actions = list(dict.fromkeys(a for m in study.models.values() for a in m.actions))
    code = {a: i for i, a in enumerate(actions)}
    grid = np.array([[code.get(a, np.nan) if a is not None else np.nan for a in line]
                     for line in table], dtype=float)
    cmap = plt.get_cmap("tab10", max(len(actions), 1))
    fig, ax = plt.subplots(figsize=(max(5.0, 0.5 * len(centres) + 3), 6.0))
    ax.imshow(grid, aspect="auto", cmap=cmap, vmin=-0.5, vmax=len(actions) - 0.5,
              interpolation="nearest")
    names = state_names(study)
    ax.set_yticks(range(len(names)), names, fontsize=7)
    ax.set_xticks(range(len(centres)), [f"{c:.3g}" for c in centres], fontsize=7, rotation=45)
    ax.set_xlabel(param)
    shown = {a for a in table.ravel() if a is not None}
    for a, i in code.items():
        if a in shown:
            ax.bar(0, 0, color=cmap(i), label=a)
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0), title="first-round action")
    ax.set_title(f"{study.name}: the most common optimal first-round action", fontsize=10)
    fig.tight_layout()
    data = png(fig)
    plt.close(fig)
    return data


def _changes(table: np.ndarray, centres: list, names: list[str]) -> list[str]:
    out = []
    for s, name in enumerate(names):
        line = table[s]
        for g in range(1, len(centres)):
            if line[g] != line[g - 1]:
                out.append(f"| {name} | {centres[g - 1]:.4g} -> {centres[g]:.4g} | "
                           f"{line[g - 1]} -> {line[g]} |")
    return out


def summary(study: Study, rows: list[dict[str, Any]], table_name: str,
            seconds: float | None = None) -> tuple[str, dict[str, bytes]]:
    """The summary's Markdown and its figures (name -> PNG)."""
    figures: dict[str, bytes] = {}
    failed = Counter(r["analysis"] for r in rows if r.get("error"))
    lines = [f"# Study: {study.name}", "",
             f"- study file: `{study.source}` (digest `{study.digest[:16]}`)",
             f"- points: {study.n_points} ({_design(study)}); seeds: {len(study.seeds)}; "
             f"analyses: {', '.join(study.analyses)}",
             f"- rows: {len(rows)} in `{table_name}`; rows with an error: "
             f"{sum(failed.values())}" + (f" ({', '.join(f'{a}: {n}' for a, n in failed.items())})"
                                           if failed else ""),
             *( [f"- computed in {seconds:.1f} s (this run)"] if seconds is not None else []),
             "", "## Metrics", "", "| analysis | metric | min | median | max | rows |",
             "|---|---|---|---|---|---|"]
    for analysis, metric in PANELS:
        got = np.array([r[metric] for r in rows if r["analysis"] == analysis
                        and r.get(metric) is not None], dtype=float)
        if got.size:
            lines.append(f"| {analysis} | {metric} | {number(got.min())} | "
                         f"{number(float(np.median(got)))} | {number(got.max())} | {got.size} |")
    for prop in study.properties:
        got = np.array([r["result"] for r in rows if r["analysis"] == "check"
                        and r["property"] == prop and r.get("result") is not None], dtype=float)
        if got.size:
            lines.append(f"| check | `{prop}` | {number(got.min())} | "
                         f"{number(float(np.median(got)))} | {number(got.max())} | {got.size} |")
    errors = Counter(r["error"] for r in rows if r.get("error"))
    if errors:
        lines += ["", "## Errors", "", "| error | rows |", "|---|---|"]
        lines += [f"| {e} | {n} |" for e, n in errors.most_common(10)]
    for param in numeric_parameters(study):
        slug = param.replace(".", "_")
        lines += ["", f"## Against `{param}`", ""]
        metric_png = _metric_figure(study, rows, param)
        if metric_png is not None:
            figures[f"metrics_{slug}.png"] = metric_png
            lines += [f"![metrics against {param}](metrics_{slug}.png)", ""]
        table, centres = strategy_map(rows, param, state_names(study))
        if len(centres):
            figures[f"strategy_{slug}.png"] = _strategy_figure(table, centres, param, study)
            lines += [f"![first-round strategy against {param}](strategy_{slug}.png)", ""]
            changes = _changes(table, centres, state_names(study))
            if changes:
                lines += ["Where the most common first-round action changes:", "",
                          "| PwD state | between | action |", "|---|---|---|", *changes]
            else:
                lines.append("The most common first-round action is the same at every value.")
    return "\n".join(lines) + "\n", figures


def _design(study: Study) -> str:
    sizes = " x ".join(str(len(v)) for _, v in study.grid) or "1"
    if study.ranges:
        return f"grid {sizes} x {study.samples} {study.design} draws"
    return f"grid {sizes}"
