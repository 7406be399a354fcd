"""A rule as a tree figure (PNG): tests in boxes, actions at the leaves, "yes" to the left."""

from __future__ import annotations

from .rule import Leaf, Node, Rule, depth, leaves


def tree_png(rule: Rule, actions: tuple[str, ...], title: str) -> bytes:
    """The figure's PNG bytes (matplotlib, imported here)."""
    import io

    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    width, height = leaves(rule.tree), depth(rule.tree) + 1
    fig, ax = plt.subplots(figsize=(max(4.0, 2.2 * width), 1.0 + 1.3 * height), dpi=110)
    ax.set_axis_off()
    next_leaf = [0.0]

    def place(node: Node, level: int) -> float:
        """Draw ``node`` and its subtree; returns its x (leaves left to right)."""
        y = -level
        if isinstance(node, Leaf):
            x = next_leaf[0]
            next_leaf[0] += 1
            ax.text(x, y, actions[node.action], ha="center", va="center", fontsize=11,
                    bbox={"boxstyle": "round,pad=0.4", "fc": "#e3f0e3", "ec": "#3a7d3a"})
            return x
        xs = [place(node.then, level + 1), place(node.otherwise, level + 1)]
        x = sum(xs) / 2
        for child_x, label in zip(xs, ("yes", "no"), strict=True):
            ax.annotate("", xy=(child_x, y - 1 + 0.18), xytext=(x, y - 0.18),
                        arrowprops={"arrowstyle": "->", "color": "#555555"})
            ax.text((x + child_x) / 2, y - 0.5, label, ha="center", va="center", fontsize=9,
                    color="#555555", bbox={"fc": "white", "ec": "none", "pad": 0.5})
        ax.text(x, y, rule.tests[node.test].text + "?", ha="center", va="center", fontsize=11,
                bbox={"boxstyle": "round,pad=0.4", "fc": "#e8eef8", "ec": "#3a5a9d"})
        return x

    place(rule.tree, 0)
    ax.set_xlim(-0.7, width - 0.3)
    ax.set_ylim(-height + 0.5, 0.6)
    ax.set_title(title, fontsize=10)
    fig.tight_layout()
    out = io.BytesIO()
    fig.savefig(out, format="png")
    plt.close(fig)
    return out.getvalue()
