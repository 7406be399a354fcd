"""``rtplan pareto``: the exact front between a session quantity (x: P(stop), a session total)
and the optimal value (y), with known strategies marked on it.

Its vertices are deterministic (time-dependent) strategies, found by
:func:`rtplan.mdp.constrained.pareto_front`; its edges are their mixtures. Every point is an
exact evaluation.
"""

from __future__ import annotations

import re
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field

import numpy as np

from ..mdp.constrained import pareto_front
from ..mdp.errors import OptionError, PropertyError
from ..mdp.horizon import Scalarised
from ..mdp.props.ast import Query
from ..model import PwdModel
from ..pwd.forms import EpisodicModel, compile_episodic
from ..strategies.rows import strategy_rows
from .safety import constraint_cost

FILES = ("pareto.png", "pareto.csv", "pareto.json")


@dataclass(frozen=True, eq=False)
class Front:
    """The front's vertices (cost ascending) and the marked strategies' (x, y)."""

    aug: EpisodicModel
    x: Query
    vertices: list[Scalarised]
    markers: dict[str, tuple[float, float]] = field(default_factory=dict)


def parse_x(text: str) -> Query:
    """The x objective: a property without its ``=?`` (``P [F "stopped"]``) or with it."""
    from ..mdp.props.parse import parse_property
    written = re.sub(r'^\s*(P|R(\{"[^"]*"\})?)\s*\[', r"\1=? [", text, count=1)
    try:
        return parse_property(written)
    except PropertyError as exc:
        raise OptionError("x", text, f"column {exc.column}: {exc.reason}") from None


def front(model: PwdModel, reward_set: str | None, x_text: str,
          marked: Mapping[str, Callable[[EpisodicModel], np.ndarray]] | None = None,
          progress=None) -> Front:
    """The exact Pareto front between a session quantity and the value.

    Its vertices are deterministic strategies, its edges their mixtures; every vertex is
    found (:func:`rtplan.mdp.constrained.pareto_front`).

    Parameters
    ----------
    model : PwdModel
    reward_set : str or None
        The reward set the value is of (default: the model's).
    x_text : str
        The quantity on the x axis: ``'P [F "stopped"]'`` or a session total such as
        ``'R{"bad"} [C<=50]'``.
    marked : mapping of str to callable, optional
        Strategies to mark beside the clinician rule and always-easy, by name: each a function
        of the compiled model giving an action per PwD state, or per PwD state and k.
    progress : callable, optional
        As :func:`rtplan.mdp.constrained.pareto_front` takes it.

    Returns
    -------
    Front
        The vertices (x, value and strategy of each) and the marked points.
    """
    query = parse_x(x_text)
    aug = compile_episodic(model, reward_set)
    cost = constraint_cost(aug, query, option="x", bounded=False)
    mdp = aug.mdp
    from ..pwd.batch import scalarised_solver
    vertices = pareto_front(aug.finite, mdp.reward, cost, progress=progress,
                            best=scalarised_solver(aug, mdp.reward, cost, mdp.gamma))
    markers = {"unconstrained optimum": (vertices[-1].cost, vertices[-1].reward)}

    def mark(name: str, per_state) -> None:
        rows = strategy_rows(aug, per_state)
        h = aug.finite
        markers[name] = (float(h.evaluate(rows, cost, 1.0)[0, mdp.initial]),
                         float(h.evaluate(rows, mdp.reward)[0, mdp.initial]))

    if model.clinician is not None:
        mark("clinician rule", model.clinician)
    simple = "easy" if "easy" in model.actions else model.actions[0]
    mark(f"always {simple}", [simple] * model.n_states)
    for name, strategy in (marked or {}).items():
        mark(name, strategy(aug))
    return Front(aug=aug, x=query, vertices=vertices, markers=markers)


def data(f: Front) -> dict:
    """What pareto.json holds: the vertices (x, y and, per PwD state at the k it is reached
    with, the action the first time a session can be there) and the markers."""
    aug = f.aug
    names = aug.mdp.action_names

    at_k = aug.decision_k

    def first_round(v: Scalarised) -> dict[str, str]:
        first = aug.finite.first_reached_rows(v.rows)
        return {st.name: names[aug.mdp.row_action[first[aug.state(s, int(at_k[s]))]]]
                for s, st in enumerate(aug.model.states)
                if first[aug.state(s, int(at_k[s]))] >= 0}

    return {"model": aug.model.name, "reward": aug.reward_set, "x": f.x.text,
            "y": f"value ({aug.reward_set}, discounted)",
            "vertices": [{"vertex": i, "x": v.cost, "y": v.reward,
                          "first_round": first_round(v)} for i, v in enumerate(f.vertices)],
            "markers": {name: {"x": x, "y": y} for name, (x, y) in f.markers.items()}}


def files(f: Front) -> dict[str, bytes | str]:
    """The front as a figure, a CSV of its vertices and JSON."""
    from ..output.jsonout import dumps
    d = data(f)
    csv = ["vertex,x,y"] + [f"{v['vertex']},{v['x']!r},{v['y']!r}" for v in d["vertices"]]
    return {"pareto.png": figure(f), "pareto.csv": "\n".join(csv) + "\n",
            "pareto.json": dumps(d)}


def figure(f: Front) -> bytes:
    """The front (vertices joined by their mixtures) with the marked strategies: the whole
    picture, and the front close up."""
    from ..output.figures import png, pyplot
    plt = pyplot()
    fig, axes = plt.subplots(1, 2, figsize=(13, 5.2), layout="constrained")
    xs = np.array([v.cost for v in f.vertices])
    ys = np.array([v.reward for v in f.vertices])
    styles = {"unconstrained optimum": ("*", "tab:red", 14), "clinician rule": ("s", "black", 8),
              "always easy": ("^", "tab:orange", 9), "revised QL pi*'": ("D", "tab:green", 8)}
    for ax, zoom in zip(axes, (False, True), strict=True):
        ax.plot(xs, ys, "-", color="tab:blue", lw=2, label="front (mixtures of neighbours)")
        ax.plot(xs, ys, "o", color="tab:blue", ms=3, label="vertices (deterministic strategies)")
        for name, (x, y) in f.markers.items():
            marker, color, size = styles.get(name, ("x", "gray", 8))
            ax.plot([x], [y], marker, color=color, ms=size, ls="none", label=name, zorder=5)
        if zoom:
            pad_x = 0.08 * max(xs.max() - xs.min(), 1e-9)
            pad_y = 0.08 * max(ys.max() - ys.min(), 1e-9)
            ax.set_xlim(xs.min() - pad_x, xs.max() + pad_x)
            ax.set_ylim(ys.min() - pad_y, ys.max() + pad_y)
        ax.set_title("the front, close up" if zoom else "the front and known strategies")
        ax.set_xlabel(f"{f.x.text.replace('=?', '')}  (within the session)")
        ax.set_ylabel(f"value, reward {f.aug.reward_set} (discounted)")
        ax.grid(alpha=0.3)
    fig.suptitle(f"Exact front: {f.aug.model.name}, {len(f.vertices)} vertices")
    fig.legend(*axes[0].get_legend_handles_labels(), loc="outside lower center", ncol=3,
               fontsize=9, frameon=False)
    return png(fig)
