"""A readable rule: a binary decision tree over the tests of :mod:`rtplan.explain.cells`, an
action at each leaf, and what the robot does beside its prompts (the kind it offers with the
choice, the kind it opens with, where the model lets it choose).

A rule is written in the rule language as a decision (``[{when = ..., do = ...}, ...,
{do = ...}]``, the first entry that holds wins), one entry per leaf, its condition the tests
on the way there; and as an indented tree for people to read. As a strategy it is the kernel
rows it takes in every round (:meth:`Rule.rows`), which :mod:`rtplan.strategies.files`
writes as a strategy file.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .cells import Cells, Test


@dataclass(frozen=True)
class Leaf:
    """Take ``action`` (an action index of the model)."""

    action: int


@dataclass(frozen=True)
class Split:
    """If ``test`` (an index into the search's tests) holds, ``then``, else ``otherwise``."""

    test: int
    then: Node
    otherwise: Node


Node = Leaf | Split


def depth(node: Node) -> int:
    """The tests on the longest way from the root to a leaf."""
    return 0 if isinstance(node, Leaf) else 1 + max(depth(node.then), depth(node.otherwise))


def leaves(node: Node) -> int:
    return 1 if isinstance(node, Leaf) else leaves(node.then) + leaves(node.otherwise)


def simplified(node: Node) -> Node:
    """The same rule with every split whose two sides take one action made a leaf."""
    if isinstance(node, Leaf):
        return node
    then, otherwise = simplified(node.then), simplified(node.otherwise)
    if isinstance(then, Leaf) and then == otherwise:
        return then
    return Split(node.test, then, otherwise)


@dataclass(frozen=True, eq=False)
class Rule:
    """A tree over ``tests`` and the choices beside it.

    Attributes
    ----------
    tree : Node
    tests : list of Test
    offer : int or None
        The kind the robot offers with the forced choice (an index into ``model.offers``),
        where it chooses; None: the model's only one.
    first : int or None
        The kind the robot opens with, where it chooses.
    """

    tree: Node
    tests: list[Test]
    offer: int | None = None
    first: int | None = None

    def per_cell(self, cells: Cells) -> np.ndarray:
        """The action of every cell."""
        out = np.empty(cells.n_states, dtype=np.int64)

        def fill(node: Node, where: np.ndarray) -> None:
            if isinstance(node, Leaf):
                out[where] = node.action
                return
            holds = self.tests[node.test].holds
            fill(node.then, where & holds)
            fill(node.otherwise, where & ~holds)

        fill(self.tree, np.ones(cells.n_states, dtype=bool))
        return out

    def rows(self, cells: Cells) -> np.ndarray:
        """The kernel row the rule takes in every round and state, shape (horizon, n_states):
        its action in deciding states, its offer in the forced choice, and in the opening the
        row its actions in the kinds' start states (round 1, run 0) and its first kind make."""
        return rule_rows(cells, self.per_cell(cells)[None], self.offer, self.first)[0]

    def uses(self) -> set[str]:
        """The features its tests read."""
        found: set[str] = set()

        def walk(node: Node) -> None:
            if isinstance(node, Split):
                found.add(self.tests[node.test].feature)
                walk(node.then)
                walk(node.otherwise)

        walk(self.tree)
        return found

    def decision(self, actions: tuple[str, ...]) -> list[dict[str, str]]:
        """The rule in the rule language: one ``{when, do}`` per leaf, the last without
        ``when``."""
        entries: list[dict[str, str]] = []

        def walk(node: Node, path: list[str]) -> None:
            if isinstance(node, Leaf):
                entries.append({"when": " and ".join(path) or "true",
                                "do": actions[node.action]})
                return
            test = self.tests[node.test]
            walk(node.then, [*path, test.text])
            walk(node.otherwise, [*path, test.negation])

        walk(self.tree, [])
        del entries[-1]["when"]
        return entries

    def text(self, actions: tuple[str, ...]) -> list[str]:
        """The tree as indented lines (``if ...:`` / ``else:``)."""
        lines: list[str] = []

        def walk(node: Node, indent: str) -> None:
            if isinstance(node, Leaf):
                lines.append(f"{indent}{actions[node.action]}")
                return
            lines.append(f"{indent}if {self.tests[node.test].text}:")
            walk(node.then, indent + "    ")
            lines.append(f"{indent}else:")
            walk(node.otherwise, indent + "    ")

        walk(self.tree, "")
        return lines


def rule_rows(cells: Cells, per_cell: np.ndarray, offer: int | None = None,
              first: int | None = None) -> np.ndarray:
    """Kernel rows, shape (B, horizon, n_states), of B rules given as an action per cell
    (shape (B, n_cells)): see :meth:`Rule.rows`."""
    aug = cells.aug
    mdp, K = aug.mdp, aug.choice_after
    acts = cells.cell_actions(per_cell)                              # (B, T, n)
    x = np.broadcast_to(np.arange(aug.n_states), acts.shape)
    rows = np.where(acts >= 0, aug.action_rows[x, np.maximum(acts, 0)],
                    mdp.row_start[:-1][None, None, :])
    if offer is not None:
        forced = (aug.pwd >= 0) & (aug.k == K)
        rows[:, :, forced] += offer
    opening = aug.opening
    if opening is not None:
        at_start = per_cell[:, cells.cell_of[0, opening.starts]]
        firsts = None if opening.drawn else np.full(len(per_cell), first or 0)
        local = opening.rows_for(at_start, firsts)
        rows[:, :, opening.state] = mdp.row_start[opening.state] + local[:, None]
    return rows
