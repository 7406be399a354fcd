"""The strategy map as a PNG (what the page draws): a row per PwD state, a column per run k
of bad moments, each cell the action of the first round (first trigger) in its action's
colour, marked * where the action changes later in the session. The colours are the page's
too (:data:`COLOURS`, sent with the model's description)."""

from __future__ import annotations

COLOURS = ("#4e79a7", "#f28e2b", "#59a14f", "#e15759", "#b07aa1", "#76b7b2", "#edc948",
           "#9c755f", "#bab0ac", "#ff9da7")


def map_png(strategy: dict, states: list[str], actions: list[str], title: str) -> bytes:
    """The map of :func:`rtplan.explore.api.strategy_map`'s ``strategy`` as PNG bytes."""
    from matplotlib.colors import to_rgba
    from matplotlib.patches import Patch

    from ..output.figures import png, pyplot
    plt = pyplot()
    first, changes = strategy["first_round"], strategy["changes"]
    offers = strategy.get("offers")
    K = len(next(iter(first.values()))) if first else 0
    columns = K + (offers is not None)
    fig, ax = plt.subplots(figsize=(2.0 + 1.6 * columns, 1.2 + 0.3 * len(states)))
    for row, state in enumerate(states):
        for k, action in enumerate(first[state]):
            colour = COLOURS[actions.index(action) % len(COLOURS)]
            ax.add_patch(plt.Rectangle((k, row), 1, 1, facecolor=to_rgba(colour, 0.35),
                                       edgecolor="white"))
            later = changes[f"{state}/{k}"]
            ax.text(k + 0.5, row + 0.5, action + (" *" if later else ""), ha="center",
                    va="center", fontsize=8)
        if offers is not None:
            ax.add_patch(plt.Rectangle((K, row), 1, 1, facecolor="#f0f0f0", edgecolor="white"))
            ax.text(K + 0.5, row + 0.5, offers[state], ha="center", va="center", fontsize=8)
    ax.set_xlim(0, columns)
    ax.set_ylim(len(states), 0)
    ax.set_xticks([k + 0.5 for k in range(columns)],
                  [f"k = {k}" for k in range(K)] + ([f"k = {K}: offers"] if offers else []))
    ax.set_yticks([r + 0.5 for r in range(len(states))], states, fontsize=8)
    ax.xaxis.tick_top()
    ax.tick_params(length=0)
    for side in ax.spines.values():
        side.set_visible(False)
    used = [a for a in actions if any(a in acts for acts in first.values())]
    ax.legend(handles=[Patch(facecolor=to_rgba(COLOURS[actions.index(a) % len(COLOURS)], 0.35),
                             label=a) for a in used],
              loc="upper left", bbox_to_anchor=(1.02, 1.0), fontsize=8, frameon=False)
    note = "(* the action changes later in the session"
    if strategy.get("first"):
        note += f"; the robot starts with a {strategy['first']} trigger"
    ax.set_title(f"{title}\n{note})", fontsize=9, pad=18)
    return png(fig)
