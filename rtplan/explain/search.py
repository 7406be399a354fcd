r"""The best rule of each depth, by branch and bound with exact evaluation, and the greedy fit
it is compared with.

A rule of depth d is a binary tree of at most d tests (:mod:`rtplan.explain.cells`) with an
action at each leaf. Its value is exact: its rows in every round (:meth:`Rule.rows`) evaluated
by the engine's backward pass (:meth:`~rtplan.mdp.horizon.FiniteHorizon.optimum_within` with
every choice fixed).

**Branch and bound.** A *partial* rule is a tree whose nodes are still open or fixed: a
leaf's action fixes the action in every cell the leaf covers, an open node fixes nothing. The
optimum of the model with the fixed cells' actions imposed and every other choice free (the
round-by-round optimum, also in the forced choice and the opening) is at least the value of
every rule that completes the partial one. So is, for an open node of region R that may still
hold a subtree of depth k, ``B(R, k)`` (:meth:`Search.subtree_bound`): the largest over such
subtrees of the smallest single-leaf bound ``U(R_leaf, a_leaf)`` of their leaves (``U(R, a)``:
the optimum with only R fixed to a), computed for k <= 1. A partial rule's bound is the least
of these; one no more than the best rule found (the *incumbent*) is cut. The open nodes are
filled in preorder; at each, the leaves (one bound per action, one batch) and the splits
(every test not yet on the path that splits the cells a session can reach there) are tried
best bound first. The search starts from the greedy fit's rule (leaves improved one at a time)
and from the best rule of the depth below grown by its best split. A search that ends has
**proven** its rule the best of its depth over the tests considered: every rule of that depth
is either tried or cut by a bound at most the incumbent's value + ``tol`` (``tol`` = 1e-9 of
the value's size). A search stopped by its time limit reports the largest bound still open:
no rule of that depth does better than it.

**Under a constraint** ``V_C <= c`` (e.g. ``P(stop) <= p``) a rule counts only if it meets the
constraint, and the bound is the Lagrangian one, ``max (V_R - lam V_C) + lam c`` over what is
free, with the multiplier lam of the constrained optimum of the model (any lam >= 0 gives an
upper bound).

**Greedy fit** (dtControl's approach): a tree grown top-down to the optimal strategy's actions
in the cells a session reaches, each split the test of least weighted Gini impurity (the
weights: how likely a session is in the cell under the optimum).
"""

from __future__ import annotations

import itertools
import time
from dataclasses import dataclass

import numpy as np

from .cells import Cells, Test
from .rule import Leaf, Node, Rule, Split, depth, rule_rows, simplified

TOL = 1e-9


@dataclass(frozen=True)
class Objective:
    """What a rule is scored by: the kernel's reward (discounted), and optionally a cost
    (per kernel row, undiscounted) that must stay within ``budget``, with the multiplier
    ``lam`` of the constrained optimum for the bounds."""

    cost: np.ndarray | None = None
    budget: float = np.inf
    lam: float = 0.0


@dataclass(frozen=True, eq=False)
class Found:
    """The best rule of one depth a search found.

    Attributes
    ----------
    depth : int
        The size searched: rules of at most this many tests on a path.
    rule : Rule
    value : float
        Its exact value (discounted, from the start).
    cost : float
        Its exact ``V_C`` (NaN without a constraint).
    proven : bool
        Whether no rule of this depth over the tests considered does better (the search
        ended).
    bound : float
        No rule of this depth does better than this (``value`` when proven).
    bounds : int
        Partial rules bounded (each one backward induction).
    seconds : float
    method : str
    """

    depth: int
    rule: Rule
    value: float
    cost: float
    proven: bool
    bound: float
    bounds: int
    seconds: float
    method: str


@dataclass
class _Incumbent:
    """The best rule found so far, and when a bound or value beats it: by more than ``TOL`` of
    its size (so that rules equal up to rounding are not searched for twice). Under a
    constraint no rule found may meet it yet: the value is then -inf, beaten by any finite
    bound (-inf plus a share of its size would be NaN, which nothing beats)."""

    value: float
    tree: Node

    def beaten_by(self, bound):
        if not np.isfinite(self.value):
            return np.asarray(bound) > self.value
        return bound > self.value + TOL * max(1.0, abs(self.value))


class _TimeUp(Exception):
    """The time limit, carrying the largest bound still open on the way out."""

    def __init__(self, bound: float):
        self.bound = bound


class Search:
    """Exact values and bounds of rules over ``tests`` on ``cells`` (see the module
    docstring)."""

    def __init__(self, cells: Cells, tests: list[Test], objective: Objective = Objective()):
        self.cells, self.tests, self.objective = cells, tests, objective
        aug = cells.aug
        model = aug.model
        self.n_actions = model.n_actions
        opening = aug.opening
        offers = range(len(model.offers)) if len(model.offers) > 1 else [None]
        firsts = range(opening.starts.size) if opening is not None and not opening.drawn \
            else [None]
        self.variants: list[tuple[int | None, int | None]] = list(itertools.product(offers,
                                                                                    firsts))
        self.bounds = 0
        self.reached = cells.reached
        self._leaf: dict[frozenset, np.ndarray] = {}
        self.deadline = np.inf          # of the search under way
        self.free_bound = float(self.upper_bounds(np.full((1, cells.n_states), -1))[0])
        self._subtree: dict[tuple[frozenset, int], float] = {}

    # -- the two numbers of the engine ----------------------------------------------------
    def upper_bounds(self, per_cell: np.ndarray) -> np.ndarray:
        """The bound of each partial rule (an action per cell, -1 where open), shape (B,)."""
        aug, obj = self.cells.aug, self.objective
        acts = self.cells.cell_actions(per_cell)
        x = np.broadcast_to(np.arange(aug.n_states), acts.shape)
        fixed = np.where(acts >= 0, aug.action_rows[x, np.maximum(acts, 0)], -1)
        self.bounds += len(per_cell)
        out = aug.finite.optimum_within(fixed, obj.cost, obj.lam)
        if obj.cost is None:
            return out[:, 0]
        return out[:, 0] - obj.lam * (out[:, 1] - obj.budget)

    def exact(self, per_cell: np.ndarray) -> tuple[np.ndarray, np.ndarray, list]:
        """Of each complete rule (an action per cell), shape (B,): its best value over the
        choices beside the tree (-inf where none meets the constraint), its cost and that
        choice."""
        aug, obj = self.cells.aug, self.objective
        B, V = len(per_cell), len(self.variants)
        rows = np.concatenate([rule_rows(self.cells, per_cell, offer, first)
                               for offer, first in self.variants])
        self.bounds += len(rows)
        out = aug.finite.optimum_within(rows, obj.cost).reshape(V, B, 2)
        meets = out[:, :, 1] <= obj.budget + TOL * max(1.0, abs(obj.budget)) \
            if obj.cost is not None else np.ones(out.shape[:2], dtype=bool)
        value = np.where(meets, out[:, :, 0], -np.inf)
        pick = value.argmax(axis=0)
        cols = np.arange(B)
        return value[pick, cols], out[pick, cols, 1], [self.variants[v] for v in pick]

    def rule(self, tree: Node, variant: tuple[int | None, int | None] = (None, None)) -> Rule:
        return Rule(simplified(tree), self.tests, *variant)

    def score(self, tree: Node) -> tuple[float, float, Rule]:
        """A tree's exact value and cost, and the rule with its best choices beside it."""
        per_cell = Rule(tree, self.tests).per_cell(self.cells)
        value, cost, variant = self.exact(per_cell[None])
        return float(value[0]), float(cost[0]), self.rule(tree, variant[0])

    # -- the search ------------------------------------------------------------------------
    def leaf_bounds(self, key: frozenset, region: np.ndarray) -> np.ndarray:
        """U(R, a) per action a: the bound with only the cells of ``region`` fixed to a (the
        region named by its tests ``key``, a set of (test, holds); cached)."""
        if key not in self._leaf:
            if time.perf_counter() > self.deadline:
                raise _TimeUp(np.inf)
            leaves = np.full((self.n_actions, self.cells.n_states), -1)
            leaves[:, region] = np.arange(self.n_actions)[:, None]
            self._leaf[key] = self.upper_bounds(leaves)
        return self._leaf[key]

    def subtree_bound(self, key: frozenset, region: np.ndarray, left: int) -> float:
        """B(R, d): a bound on every rule whose subtree in ``region`` has depth at most
        ``left``: the largest over such subtrees of the smallest U(R_leaf, a_leaf) of their
        leaves, ``B(R, 0) = max_a U(R, a)``, ``B(R, 1) = max(B(R, 0), max_g min(B(R & g, 0),
        B(R & ~g, 0)))`` (the two sides are independent, so the max-min is exact); deeper,
        +inf (the caller's own bound holds: its tables would cost more than they cut)."""
        if left > 1:
            return np.inf
        memo = (key, left)
        if memo not in self._subtree:
            best = float(self.leaf_bounds(key, region).max())
            if left > 0:
                for g, then, otherwise in self._splits(key, region):
                    low = self.subtree_bound(key | {(g, True)}, then, left - 1)
                    if low > best:
                        low = min(low, self.subtree_bound(key | {(g, False)}, otherwise,
                                                          left - 1))
                        best = max(best, low)
            self._subtree[memo] = best
        return self._subtree[memo]

    def _splits(self, key: frozenset, region: np.ndarray):
        """The tests that split the cells a session reaches in ``region``, not yet on the way
        there: (test, its side, the other side)."""
        used = {g for g, _ in key}
        on = self.reached & region
        for g, test in enumerate(self.tests):
            if g not in used and (on & test.holds).any() and (on & ~test.holds).any():
                yield g, region & test.holds, region & ~test.holds

    def best_of_depth(self, d: int, start: list[Node], time_limit: float = np.inf) -> Found:
        """The best rule of depth ``d``, starting from the best of the trees ``start``."""
        began = time.perf_counter()
        deadline = self.deadline = began + time_limit
        counted = self.bounds
        # a leaf among the starts: some rule to report, however early the search stops
        scored = [(self.score(tree)[0], tree) for tree in [*start, Leaf(0)]]
        incumbent = _Incumbent(*max(scored, key=lambda vt: vt[0]))
        n = self.cells.n_states

        def visit(assign: np.ndarray, slots: list, decided: list, fixed: float) -> None:
            """Fill the last open slot; ``fixed`` bounds every completion of ``assign``."""
            if time.perf_counter() > deadline:
                raise _TimeUp(fixed)
            try:
                fill(assign, slots, decided, fixed)
            except _TimeUp as stop:
                raise _TimeUp(min(stop.bound, fixed)) from None

        def fill(assign: np.ndarray, slots: list, decided: list, fixed: float) -> None:
            key, region, left = slots[-1]
            rest = slots[:-1]
            still_open = min([self.subtree_bound(*slot) for slot in rest], default=np.inf)
            cap = min(fixed, still_open)
            options: list[tuple[float, int, int]] = []
            cheap = np.minimum(self.leaf_bounds(key, region), cap)
            hopeful = np.flatnonzero(incumbent.beaten_by(cheap))
            leaves = np.repeat(assign[None], hopeful.size, axis=0)
            leaves[:, region] = hopeful[:, None]
            if hopeful.size and not rest:
                values, _, _ = self.exact(leaves)
                for a, value in zip(hopeful, values, strict=True):
                    if incumbent.beaten_by(value):
                        incumbent.value = float(value)
                        incumbent.tree = _build([*decided, ("leaf", int(a))])
            elif hopeful.size:
                joint = np.minimum(self.upper_bounds(leaves), cap)
                options += [(float(b), 0, int(a)) for a, b in zip(hopeful, joint, strict=True)]
            if left > 0:
                for g, then, otherwise in self._splits(key, region):
                    bound = min(cap, self.subtree_bound(key | {(g, True)}, then, left - 1))
                    if incumbent.beaten_by(bound):
                        bound = min(bound, self.subtree_bound(key | {(g, False)}, otherwise,
                                                              left - 1))
                        options.append((bound, 1, g))
            options.sort(key=lambda o: (-o[0], o[1]))
            for i, (bound, split, what) in enumerate(options):
                if not incumbent.beaten_by(bound):
                    break
                try:
                    if not split:
                        held = assign.copy()
                        held[region] = what
                        visit(held, rest, [*decided, ("leaf", what)], bound)
                    else:
                        holds = self.tests[what].holds
                        visit(assign, [*rest, (key | {(what, False)}, region & ~holds, left - 1),
                                       (key | {(what, True)}, region & holds, left - 1)],
                              [*decided, ("split", what)], bound)
                except _TimeUp as stop:
                    remaining = [b for b, _, _ in options[i + 1:] if incumbent.beaten_by(b)]
                    raise _TimeUp(max([stop.bound, *remaining])) from None

        root: tuple[frozenset, np.ndarray, int] = (frozenset(), np.ones(n, dtype=bool), d)
        proven = True
        try:
            bound = min(self.free_bound, self.subtree_bound(*root))
            if incumbent.beaten_by(bound):
                visit(np.full(n, -1), [root], [], bound)
        except _TimeUp as stop:
            proven, bound = False, max(min(stop.bound, self.free_bound), incumbent.value)
        finally:
            self.deadline = np.inf
        value, cost, rule = self.score(incumbent.tree)
        return Found(depth=d, rule=rule, value=value, cost=cost, proven=proven,
                     bound=value if proven else bound, bounds=self.bounds - counted,
                     seconds=time.perf_counter() - began,
                     method="branch and bound, exact evaluation" + (
                         "" if proven else " (stopped at the time limit)"))

    # -- the greedy fit and its improvement --------------------------------------------------
    def greedy(self, target: np.ndarray, weight: np.ndarray, d: int | None,
               impurity: str = "gini") -> Node:
        """A tree grown top-down to ``target`` (an action per cell, -1 where it does not
        matter) with ``weight`` per cell, each split of least weighted impurity (``gini`` or
        ``entropy``), to depth ``d`` (None: until every leaf takes one action on the cells
        that matter)."""
        measure = _IMPURITY[impurity]
        A = self.n_actions
        matter = target >= 0

        def grow(region: np.ndarray, left: int | None, used: frozenset) -> Node:
            here = region & matter
            totals = np.bincount(target[here], weights=weight[here], minlength=A)
            majority = int(totals.argmax()) if here.any() else 0
            if left == 0 or np.count_nonzero(totals) <= 1:
                return Leaf(majority)
            best, best_g = measure(totals), None
            for g, test in enumerate(self.tests):
                if g in used:
                    continue
                on, off = here & test.holds, here & ~test.holds
                if not on.any() or not off.any():
                    continue
                score = measure(np.bincount(target[on], weights=weight[on], minlength=A)) + \
                    measure(np.bincount(target[off], weights=weight[off], minlength=A))
                if score < best - 1e-12:
                    best, best_g = score, g
            if best_g is None:
                return Leaf(majority)
            holds = self.tests[best_g].holds
            nxt = None if left is None else left - 1
            return Split(best_g, grow(region & holds, nxt, used | {best_g}),
                         grow(region & ~holds, nxt, used | {best_g}))

        return simplified(grow(np.ones(self.cells.n_states, bool), d, frozenset()))

    def grown(self, tree: Node, d: int) -> Node:
        """``tree`` grown one leaf at a time, each time by the split (a test and an action on
        each side) of largest exact value, while that raises the value and the depth stays
        within ``d``: a start for the search of depth ``d`` from the best rule below it."""
        value = self.score(tree)[0]
        A = self.n_actions
        pairs = np.array([(a, b) for a in range(A) for b in range(A) if a != b])
        while True:
            base = Rule(tree, self.tests).per_cell(self.cells)
            best: tuple[float, Node | None] = (value + TOL * max(1.0, abs(value)), None)
            for path, region in _leaf_regions(tree, self.tests, self.cells.n_states):
                if len(path) >= d:
                    continue
                for g, then, otherwise in self._splits(frozenset(), region):
                    cand = np.repeat(base[None], len(pairs), axis=0)
                    cand[:, then] = pairs[:, :1]
                    cand[:, otherwise] = pairs[:, 1:]
                    values, _, _ = self.exact(cand)
                    i = int(values.argmax())
                    if values[i] > best[0]:
                        a, b = pairs[i]
                        best = (float(values[i]),
                                _replace(tree, path, Split(g, Leaf(int(a)), Leaf(int(b)))))
            if best[1] is None:
                return tree
            value, tree = best[0], best[1]

    def improved(self, tree: Node) -> Node:
        """``tree`` with its leaves' actions changed one at a time while that raises its exact
        value (the tests kept)."""
        value = self.score(tree)[0]
        while True:
            gained = False
            for path in _leaf_paths(tree):
                trees = [_replace(tree, path, Leaf(a)) for a in range(self.n_actions)]
                cells = np.stack([Rule(t, self.tests).per_cell(self.cells) for t in trees])
                values, _, _ = self.exact(cells)
                a = int(values.argmax())
                if values[a] > value + TOL * max(1.0, abs(value)):
                    tree, value, gained = trees[a], float(values[a]), True
            if not gained:
                return tree


def _gini(totals: np.ndarray) -> float:
    """The weighted Gini impurity of a node: its weight times 1 - sum p_i^2."""
    w = totals.sum()
    return float(w - (totals ** 2).sum() / w) if w > 0 else 0.0


def _entropy(totals: np.ndarray) -> float:
    """The weighted entropy of a node: its weight times -sum p_i log2 p_i."""
    w = totals.sum()
    p = totals[totals > 0] / w if w > 0 else totals[:0]
    return float(-w * (p * np.log2(p)).sum())


_IMPURITY = {"gini": _gini, "entropy": _entropy}


def _build(decided: list) -> Node:
    """The tree of decisions made in preorder."""
    it = iter(decided)

    def node() -> Node:
        kind, what = next(it)
        return Leaf(what) if kind == "leaf" else Split(what, node(), node())

    return node()


def _leaf_regions(node: Node, tests: list[Test], n: int) -> list[tuple[tuple, np.ndarray]]:
    """Each leaf's path (0: then, 1: otherwise) and the cells it covers."""
    out: list[tuple[tuple, np.ndarray]] = []

    def walk(node: Node, path: tuple, where: np.ndarray) -> None:
        if isinstance(node, Leaf):
            out.append((path, where))
            return
        holds = tests[node.test].holds
        walk(node.then, (*path, 0), where & holds)
        walk(node.otherwise, (*path, 1), where & ~holds)

    walk(node, (), np.ones(n, dtype=bool))
    return out


def _leaf_paths(node: Node, path: tuple = ()) -> list[tuple]:
    if isinstance(node, Leaf):
        return [path]
    return _leaf_paths(node.then, (*path, 0)) + _leaf_paths(node.otherwise, (*path, 1))


def _replace(node: Node, path: tuple, new: Node) -> Node:
    if not path:
        return new
    assert isinstance(node, Split)
    if path[0] == 0:
        return Split(node.test, _replace(node.then, path[1:], new), node.otherwise)
    return Split(node.test, node.then, _replace(node.otherwise, path[1:], new))


__all__ = ["Found", "Objective", "Search", "depth"]
