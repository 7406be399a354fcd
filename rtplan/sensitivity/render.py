"""The sensitivity report as files: figures (PNG), ``report.md`` (figures linked),
``report.html`` (self-contained, figures embedded) and ``report.json``."""

from __future__ import annotations

import base64
import html
import re

import numpy as np

from ..output.figures import png, pyplot
from ..output.jsonout import dumps
from ..output.tables import number
from .analysis import Sensitivity

FIGURES = ("tornado.png", "switching.png", "samples.png")
DOCUMENTS = ("report.md", "report.html", "report.json")
FILES = FIGURES + DOCUMENTS


# -- figures --------------------------------------------------------------------------------

def _png(fig) -> bytes:
    return png(fig, dpi=110)


KNOB_STEP = 0.1        # the tornado's knob bars: a change of 10 % of max(1, |knob|)
MASS_STEP = 0.05       # ... and its transition bars: this much probability mass moved


def _tornado(plt, data: dict, model) -> bytes:
    """The linearised change of V* for each knob moved by +-KNOB_STEP x max(1, |knob|), and
    for MASS_STEP of probability mass moved in the top transition directions: ranked by the
    bar drawn (not by the raw derivative, whose scale differs from knob to knob)."""
    knobs = [(k, KNOB_STEP * max(1.0, abs(model.knobs[k])) * g["value"])
             for k, g in data["knob_gradient"].items()]
    knobs = sorted(knobs, key=lambda kv: -abs(kv[1]))[:20][::-1]
    top = sorted(data["top_directions"][:20], key=lambda d: abs(d["dvalue"]))
    rows = (len(knobs) + len(top)) or 1
    ratios = [max(len(knobs), 1), max(len(top), 1)]
    fig, axes = plt.subplots(2, 1, figsize=(10, 0.32 * rows + 3), layout="constrained",
                             height_ratios=ratios)
    if knobs:
        labels = [k for k, _ in knobs]
        deltas = [d for _, d in knobs]
        axes[0].barh(labels, deltas, color="tab:blue", label=f"+{KNOB_STEP:.0%}")
        axes[0].barh(labels, [-d for d in deltas], color="tab:orange",
                     label=f"-{KNOB_STEP:.0%}")
        axes[0].axvline(0, color="k", lw=0.8)
        axes[0].set_title(f"Knobs: change of V* when a knob moves by {KNOB_STEP:.0%} of "
                          "max(1, |knob|) (linearised)", fontsize=11)
        axes[0].set_xlabel("change of the optimal value V*")
        axes[0].legend(fontsize=9, loc="lower right")
        axes[0].tick_params(axis="y", labelsize=9)
    else:
        axes[0].set_axis_off()
    axes[1].barh([f"{d['action']} @ {d['state']}: {d['from']} -> {d['to']}" for d in top],
                 [MASS_STEP * d["dvalue"] for d in top], color="tab:green")
    axes[1].axvline(0, color="k", lw=0.8)
    axes[1].set_title(f"Transitions: change of V* when {MASS_STEP:g} of probability mass "
                      "moves (after the action, in the state)", fontsize=11)
    axes[1].set_xlabel("change of the optimal value V*")
    axes[1].tick_params(axis="y", labelsize=8)
    return _png(fig)


SWITCH_WIDTH_IN, SWITCH_DPI = 8.0, 100     # read at 800 px: ticks at 8 pt are 11 px
SWITCH_FLOOR = 1e-4          # the symmetric log axis is linear within this of the nominal


def switching_chart(plt, switching: dict):
    """How far each knob (relative to max(1, |nominal|)) and each top transition direction
    (in probability mass) may move down and up before the optimal first-round strategy
    changes: one row each, most fragile first, on a symmetric log axis, so that an interval
    of 1e-3 and one of 3 are both read; a red end is a switch, a gray one the end of the range
    searched."""
    panels = [(switching.get("knobs", []), True), (switching.get("directions", []), False)]
    panels = [(ivs, relative) for ivs, relative in panels if ivs]
    heights = [0.24 * len(ivs) + 1.1 for ivs, _ in panels]
    fig, axes = plt.subplots(len(panels), 1, squeeze=False, layout="constrained",
                             figsize=(SWITCH_WIDTH_IN, sum(heights) + 0.4),
                             height_ratios=heights)
    for ax, (ivs, relative) in zip(axes[:, 0], panels, strict=True):
        ends = []
        for iv in ivs:
            scale = max(1.0, abs(iv["nominal"])) if relative else 1.0
            ends.append(((iv["low"] - iv["nominal"]) / scale,
                         (iv["high"] - iv["nominal"]) / scale, iv))
        ends.sort(key=lambda e: min(-e[0], e[1]))             # the most fragile first
        for i, (lo, hi, iv) in enumerate(ends):
            ax.plot([lo, hi], [i, i], color="tab:blue", lw=3, solid_capstyle="butt")
            for end, limit, marker in ((lo, iv["low_is_limit"], "<"),
                                       (hi, iv["high_is_limit"], ">")):
                ax.plot([end], [i], marker=marker, color="gray" if limit else "tab:red", ms=6)
        ax.axvline(0, color="k", lw=0.8)
        ax.set_xscale("symlog", linthresh=SWITCH_FLOOR, linscale=0.5)
        widest = max(max(-lo, hi) for lo, hi, _ in ends)
        ax.set_xlim(-1.6 * widest, 1.6 * widest)          # room for the end markers
        ax.set_yticks(range(len(ends)), [e[2]["name"] for e in ends], fontsize=8)
        ax.set_ylim(len(ends) - 0.4, -0.6)
        ax.tick_params(axis="x", labelsize=8)
        ax.grid(axis="x", alpha=0.3)
        if relative:
            ax.set_title("Knobs: how far each may move, relative to max(1, |nominal|)",
                         fontsize=9, loc="left")
            ax.set_xlabel("(switching point - nominal) / max(1, |nominal|), symmetric log "
                          "scale", fontsize=8)
        else:
            ax.set_title("Transition directions: the probability mass that may move",
                         fontsize=9, loc="left")
            ax.set_xlabel("probability mass moved (from -> to), symmetric log scale",
                          fontsize=8)
    fig.suptitle("Where the optimal first-round strategy stays the same, most fragile first\n"
                 "(red end: the strategy changes there; gray end: the searched range ends)",
                 fontsize=9)
    return fig


def figures(result: Sensitivity) -> dict[str, bytes]:
    """The report's figures, by file name (those its sections have data for)."""
    data, model, sampled = result.data, result.model, result.samples
    plt = pyplot()
    out = {}
    out["tornado.png"] = _tornado(plt, data, model)
    switching = data.get("switching", {})
    if switching.get("knobs") or switching.get("directions"):
        out["switching.png"] = png(switching_chart(plt, switching), dpi=SWITCH_DPI,
                                   tight=False)

    if sampled is not None:
        fig, axes = plt.subplots(1, 3, figsize=(14, 4.2), layout="constrained")
        for ax, values, title, line in (
                (axes[0], sampled.value, "optimal value", data["nominal"]["value"]),
                (axes[1], sampled.p_stop, "P(stop) under the optimum", data["nominal"]["p_stop"]),
                (axes[2], sampled.regret, "regret of the nominal strategy", 0.0)):
            ax.hist(values, bins=50, color="tab:blue", alpha=0.8)
            ax.axvline(line, color="tab:red", ls="--", label="nominal")
            ax.set(title=title, ylabel="models")
            ax.legend(fontsize=8)
        drawn = ("rows ~ the fitted model's posterior" if np.ndim(sampled.concentration)
                 else f"rows ~ Dirichlet({sampled.concentration:g} x nominal row)")
        fig.suptitle(f"{len(sampled.value)} models, {drawn}", fontsize=12)
        out["samples.png"] = _png(fig)
    return out


# -- writing ----------------------------------------------------------------------------------

def _table(headers, rows) -> tuple[str, str]:
    """(Markdown, HTML) of one table."""
    md = ["| " + " | ".join(headers) + " |", "|" + "---|" * len(headers)]
    md += ["| " + " | ".join(str(c) for c in row) + " |" for row in rows]
    h = ["<table><tr>" + "".join(f"<th>{html.escape(str(x))}</th>" for x in headers) + "</tr>"]
    h += ["<tr>" + "".join(f"<td>{html.escape(str(c))}</td>" for c in row) + "</tr>"
          for row in rows]
    return "\n".join(md), "\n".join(h) + "</table>"


def sections(data: dict) -> list[tuple[str, str, list, list]]:
    """(title, text, headers, rows) for each section of the report."""
    out: list[tuple[str, str, list, list]] = [
        ("Nominal model", f"Optimal value {data['nominal']['value']:.4f}, P(stop) "
         f"{data['nominal']['p_stop']:.4f} (reward {data['reward']}).", [], [])]
    out.append(("Local sensitivity: transition probabilities",
                "The 20 row-stochastic directions with the largest effect on the optimal value "
                "(mass moved from one successor to another; derivative per unit of mass).",
                ["action", "state", "from", "to", "dV/dp", "dP(stop)/dp"],
                [[d["action"], d["state"], d["from"], d["to"], number(d['dvalue'], ".3f"),
                  number(d['dp_stop'], ".4f")] for d in data["top_directions"]]))
    if "posterior" in data:
        post = data["posterior"]
        out.append(("Which rows to observe more: the posterior",
                    "Each (action, state) row's share of the optimal value's posterior variance, "
                    "to first order (gradient x posterior spread: (sum p g^2 - (sum p g)^2) / "
                    f"(C + N + 1)); the value's sd to first order is {post['linearised_sd']:.4f}.",
                    ["action", "state", "observations (C + N)", "share of the variance"],
                    [[r["action"], r["state"], number(r["concentration"], ".6g"),
                      f"{100 * r['share']:.1f} %"] for r in post["rows"]]))
    if data["knob_gradient"]:
        ranked = sorted(data["knob_gradient"].items(), key=lambda kv: -abs(kv[1]["value"]))[:20]
        out.append(("Local sensitivity: knobs", "The 20 knobs with the largest derivative.",
                    ["knob", "dV/dknob", "dP(stop)/dknob"],
                    [[k, number(v["value"], ".4f"), number(v["p_stop"], ".5f")]
                     for k, v in ranked]))
    rows = []
    for state, by_k in data["margins"].items():
        for k, e in by_k.items():
            rows.append([state, k, e["best"], e["runner_up"], number(e['margin'], ".4f")])
    out.append(("Decision margins", "Q*(best) - Q*(runner-up) in the first round (trigger 1). "
                "Where the margin is small, a learner's noisy Q-values flip between the two "
                "actions: why the paper saw its learned policy keep changing.",
                ["state", "k", "best", "runner-up", "margin"], rows))
    if "switching" in data:
        rows = [[iv["name"], number(iv['low'], ".4g") + (" (end)" if iv["low_is_limit"] else ""),
                 number(iv['nominal'], ".4g"),
                 number(iv['high'], ".4g") + (" (end)" if iv["high_is_limit"] else ""),
                 "; ".join(f"{s}: {a}->{b}" for s, (a, b) in iv["below"].items()),
                 "; ".join(f"{s}: {a}->{b}" for s, (a, b) in iv["above"].items())]
                for iv in data["switching"]["knobs"] + data["switching"]["directions"]]
        out.append(("Switching points", "The interval in which the optimal first-round "
                    "strategy stays the nominal one, and what takes over beyond each end.",
                    ["parameter", "low", "nominal", "high", "below low", "above high"], rows))
    if "samples" in data:
        s = data["samples"]
        q = ", ".join(f"{x:g}" for x in s["quantiles"])
        drawn = ("the posterior the model records (Dirichlet(prior strength x prior row + "
                 "counts) per row)" if s["concentration"] == "posterior"
                 else f"Dirichlet({s['concentration']:g} x nominal row)")
        out.append(("Uncertainty", f"{s['n']} models with rows ~ {drawn}; quantiles {q}. Mean "
                    f"regret of the nominal strategy {s['regret']['mean']:.3f}.",
                    ["quantity"] + [f"q{x:g}" for x in s["quantiles"]],
                    [["optimal value"] + [number(v, ".3f") for v in s["value"]],
                     ["P(stop)"] + [number(v, ".4f") for v in s["p_stop"]],
                     ["regret"] + [number(v, ".3f") for v in s["regret"]["quantiles"]]]))
        out.append(("Stability", "Share of the drawn models in which the nominal action stays "
                    "optimal.", ["state", "nominal action", "stays optimal"],
                    [[n, data["nominal"]["strategy"][n], number(v, ".3f")]
                     for n, v in s["stability"].items()]))
    out.append(("Robustness", "Every row may move within an L1 ball of the given radius; "
                "exact robust dynamic programming. The robust strategy is its first-round "
                "action where it differs from the nominal one.",
                ["radius", "nominal strategy, worst case", "robust optimum",
                 "robust strategy (changes)"],
                [[f"{r['radius']:g}", number(r['nominal_worst_case'], ".4f"),
                  number(r['robust_optimum'], ".4f"),
                  "; ".join(f"{n}: {a}" for n, a in r["robust_strategy"].items()
                            if a != data["nominal"]["strategy"][n]) or "as nominal"]
                 for r in data["robust"]]))
    return out


def inline_html(markdown: str) -> str:
    """One paragraph of the report's Markdown as HTML: escaped, ``*emphasis*`` as <em>."""
    return re.sub(r"\*([^*\n]+)\*", r"<em>\1</em>", html.escape(markdown, quote=False))


def files(result: Sensitivity) -> dict[str, bytes | str]:
    """Every file of the report, by name (a subset of :data:`FILES`), figures first."""
    pictures = figures(result)
    out: dict[str, bytes | str] = dict(pictures)
    data = result.data
    title = f"Sensitivity of model {data['model']} (reward {data['reward']})"
    md = [f"# {title}", "", "## Summary", "", data["summary"], ""]
    body = [f"<h1>{html.escape(title)}</h1>", "<h2>Summary</h2>",
            f"<p>{inline_html(data['summary'])}</p>"]
    figure_of = {"Local sensitivity: transition probabilities": "tornado.png",
                 "Switching points": "switching.png", "Uncertainty": "samples.png"}
    for heading, text, headers, rows in sections(data):
        md += [f"## {heading}", "", text, ""]
        body += [f"<h2>{html.escape(heading)}</h2>", f"<p>{inline_html(text)}</p>"]
        picture = figure_of.get(heading)
        if picture in pictures:
            md += [f"![{heading}]({picture})", ""]
            encoded = base64.b64encode(pictures[picture]).decode()
            body.append(f'<img alt="{html.escape(heading)}" src="data:image/png;base64,{encoded}">')
        if headers:
            t_md, t_html = _table(headers, rows)
            md += [t_md, ""]
            body.append(t_html)
    style = ("body{font-family:sans-serif;max-width:1100px;margin:auto}"
             "table{border-collapse:collapse;font-size:13px}"
             "td,th{border:1px solid #ccc;padding:2px 6px}img{max-width:100%}")
    page = (f'<!DOCTYPE html><html><head><meta charset="utf-8"><title>{html.escape(title)}'
            f"</title><style>{style}</style></head><body>" + "\n".join(body) + "</body></html>")
    out.update({"report.md": "\n".join(md), "report.html": page, "report.json": dumps(data)})
    return out
