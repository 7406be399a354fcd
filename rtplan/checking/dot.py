"""The Markov chain a strategy induces, as a Graphviz (DOT) picture a clinician can read.

On the stationary form: the states (PwD state, k) the strategy reaches from the start, and
``stopped``. On the episodic form: the first ``rounds`` rounds, one column of states per round
(what happens later is left out). Each state shows its PwD state in words and k; bad moments
are shaded, ``stopped`` and ``ended`` marked; each edge carries the action taken and its
probability. Edges below ``prune`` are left out (the title says so).
"""

from __future__ import annotations

import numpy as np

from ..mdp.explicit import NO_LABEL
from ..pwd.forms import CompiledModel, EpisodicModel

COLOURS = {"bad": "#f4b6b6", "stopped": "#bdbdbd", "ended": "#b6d4f4", "live": "#ffffff"}


def _quote(text: str) -> str:
    return '"' + text.replace("\\", "\\\\").replace('"', '\\"') + '"'


def _taken(mdp, rows: np.ndarray, x: int) -> list[tuple[int, float]]:
    """The rows state ``x`` takes and their probabilities: its chosen row, or (``rows`` a
    weight per row, a randomised strategy) every row of positive weight."""
    if rows.dtype.kind != "f":
        return [(int(rows[x]), 1.0)]
    return [(r, float(rows[r])) for r in range(mdp.row_start[x], mdp.row_start[x + 1])
            if rows[r] > 0]


def chain_dot(aug: CompiledModel, rows: np.ndarray, prune: float = 0.05,
              rounds: int = 3) -> str:
    """DOT text of the chain of ``rows``: the chosen kernel row per state (stationary, or
    per round and state for the episodic form), or a weight per kernel row (a randomised
    strategy; an edge then carries its action's weight times its probability)."""
    mdp = aug.mdp
    episodic = isinstance(aug, EpisodicModel)
    depth = min(rounds, aug.horizon) if isinstance(aug, EpisodicModel) else mdp.n_states
    bad = mdp.labels["bad"]
    names = aug.model.state_names
    nodes: dict[tuple[int, int], str] = {}
    edges: list[str] = []

    def node(t: int, x: int) -> str:
        key = (t if episodic else 0, x)
        if key not in nodes:
            if aug.pwd[x] < 0:
                kind = "stopped" if x == aug.stopped else "ended"
                label, colour = kind, COLOURS[kind]
            else:
                label = f"{names[aug.pwd[x]]}\\nk={aug.k[x]}" + (
                    f", m={aug.m[x]}" if episodic and aug.model.episode.max_triggers > 1 else "")
                colour = COLOURS["bad" if bad[x] else "live"]
            ident = f"n{len(nodes)}"
            nodes[key] = ident
            shape = "box" if aug.pwd[x] >= 0 else "ellipse"
            edges.insert(0, f'  {ident} [label="{label}", shape={shape}, style=filled, '
                            f'fillcolor="{colour}"];')
        return nodes[key]

    frontier, seen = {mdp.initial: 1.0}, set()
    for t in range(depth):
        nxt: dict[int, float] = {}
        for x, mass in frontier.items():
            if (t if episodic else 0, x) in seen:
                continue
            seen.add((t if episodic else 0, x))
            if aug.pwd[x] < 0:
                node(t, x)
                continue
            source = node(t, x)
            for row, weight in _taken(mdp, rows[t] if rows.ndim == 2 else rows, x):
                action = mdp.action_names[mdp.row_action[row]] if mdp.row_action[row] >= 0 \
                    else NO_LABEL
                for j in range(mdp.indptr[row], mdp.indptr[row + 1]):
                    p, y = weight * float(mdp.data[j]), int(mdp.indices[j])
                    if p < prune:
                        continue
                    target = node(t + 1, y)
                    edges.append(f'  {source} -> {target} [label="{action} {p:.2f}"];')
                    nxt[y] = nxt.get(y, 0.0) + mass * p
        frontier = nxt
        if not episodic and not frontier:
            break
    title = (f"{aug.model.name}, reward {aug.reward_set}, {aug.form} form"
             + (f", first {depth} rounds" if episodic else "")
             + f"; edges below {prune:g} left out")
    head = ["digraph chain {", "  rankdir=LR;", '  node [fontname="Helvetica", fontsize=10];',
            '  edge [fontname="Helvetica", fontsize=9];', f"  label={_quote(title)};",
            "  labelloc=t;"]
    return "\n".join(head + edges + ["}"]) + "\n"


def render(dot_text: str, fmt: str) -> bytes:
    """The picture, through Graphviz's ``dot`` (svg or png)."""
    import shutil
    import subprocess

    from ..mdp.errors import OptionError
    program = shutil.which("dot")
    if program is None:
        raise OptionError("output", f"*.{fmt}", "rendering needs Graphviz's dot (apt install "
                          "graphviz, or write a .dot file)")
    done = subprocess.run([program, f"-T{fmt}"], input=dot_text.encode(), capture_output=True,
                          check=False)
    if done.returncode != 0:
        raise OptionError("output", f"*.{fmt}", f"dot failed: {done.stderr.decode()[:200]}")
    return done.stdout
