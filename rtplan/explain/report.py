"""``rtplan explain``: the best rule of each size, its exact numbers and loss, and the smallest
within a stated loss (:mod:`rtplan.explain.search` finds them).

The loss of a rule is the optimum's value minus the rule's, and its *share* that loss over the
range between the worst strategy's value and the best one's (a share stays meaningful when
values are negative); "within ``loss``" is a share of at most ``loss``. Under a constraint the
optimum is the constrained one (which may mix two strategies) and a rule must meet the
constraint itself.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from ..mdp.errors import OptionError
from ..model import PwdModel
from ..pwd.evaluate import Evaluation, evaluate
from ..pwd.forms import EpisodicModel, compile_episodic
from .cells import Cells, Test, candidate_tests
from .rule import Rule, depth, leaves
from .search import Found, Objective, Search

MAX_DEPTH = 6          # 2^6 leaves: far past what a person carries into a session


@dataclass(frozen=True, eq=False)
class Sized:
    """One size's answer: the search's result, the rule's exact numbers and its loss, and the
    greedy fit of the same depth."""

    found: Found
    evaluation: Evaluation
    loss: float
    share: float
    greedy_value: float


@dataclass(frozen=True, eq=False)
class Explanation:
    """Every size searched, the reference values and which size is the answer."""

    aug: EpisodicModel
    cells: Cells
    tests: list[Test]
    optimum: float
    worst: float
    constraint: str | None
    loss: float
    sizes: list[Sized] = field(default_factory=list)

    @property
    def smallest(self) -> Sized | None:
        """The first size within the loss, if any."""
        return next((s for s in self.sizes if s.share <= self.loss), None)


def explain(model: PwdModel, reward_set: str | None = None, loss: float = 0.01,
            max_depth: int = 4, constraint: str | None = None,
            features: tuple[str, ...] | None = None, round_step: int = 10,
            time_limit: float = 10.0, all_depths: bool = False,
            progress: Callable[[str], None] | None = None) -> Explanation:
    """The best rule of depth 0, 1, ... up to the first within ``loss`` (every depth up to
    ``max_depth`` with ``all_depths``), each search stopped after ``time_limit`` seconds.

    Parameters
    ----------
    model : PwdModel
    reward_set : str, optional
    loss : float
        The share of the range (worst to best) a rule may lose, >= 0.
    max_depth : int
        The deepest rule searched (0 .. :data:`MAX_DEPTH`).
    constraint : str, optional
        A bound the rule must meet, as ``solve --constraint`` takes it.
    features, round_step
        The tests considered (:func:`rtplan.explain.cells.candidate_tests`).
    time_limit : float
        Seconds per depth; a search stopped by it reports its remaining bound.
    all_depths : bool
        Search every depth up to ``max_depth``, not only up to the first within the loss.
    progress : callable, optional
        Called with a line of text ("depth 2") as each depth starts.

    Returns
    -------
    Explanation
        Every depth searched (its rule, exact numbers, loss, whether it is proven the best
        of its depth or its remaining gap, and the greedy fit's value) and the reference
        values; :attr:`Explanation.smallest` is the answer.

    Raises
    ------
    OptionError
        For a loss, depth or time limit out of its domain, or a constraint that does not
        parse.
    """
    if not np.isfinite(loss) or loss < 0:
        raise OptionError("loss", loss, "must be a share >= 0 (0.01 is 1 %)")
    if not 0 <= max_depth <= MAX_DEPTH:
        raise OptionError("max_depth", max_depth, f"must be 0 .. {MAX_DEPTH} (a rule of depth "
                          f"d has up to 2^d leaves)")
    if not time_limit > 0:
        raise OptionError("time_limit", time_limit, "must be a number of seconds > 0")
    aug = compile_episodic(model, reward_set)
    cells = Cells.of(aug)
    tests = candidate_tests(cells, features, round_step)
    best, worst = reference_values(aug)
    objective, optimum = _objective(model, reward_set, aug, constraint, best)
    search = Search(cells, tests, objective)
    target, weight = _optimal_cells(cells)
    out = Explanation(aug=aug, cells=cells, tests=tests, optimum=optimum, worst=worst,
                      constraint=constraint, loss=loss)
    previous: list = []
    for d in range(max_depth + 1):
        if progress is not None:
            progress(f"depth {d}")
        greedy = search.greedy(target, weight, d)
        start = [search.improved(greedy), *[search.improved(search.grown(t, d))
                                            for t in previous]]
        found = search.best_of_depth(d, start, time_limit)
        evaluation = evaluate(aug, found.rule.rows(cells))
        lost = optimum - found.value
        out.sizes.append(Sized(found=found, evaluation=evaluation, loss=lost,
                               share=loss_share(lost, optimum, worst),
                               greedy_value=search.score(greedy)[0]))
        previous = [found.rule.tree]
        if not all_depths and out.sizes[-1].share <= loss:
            break
    return out


def reference_values(aug: EpisodicModel) -> tuple[float, float]:
    """The values of the best and the worst strategy from the start: what a loss is measured
    against."""
    start = aug.mdp.initial
    return (float(aug.finite.optimum().values[0, start]),
            float(aug.finite.optimum(minimise=True).values[0, start]))


def loss_share(lost: float, optimum: float, worst: float) -> float:
    """``lost`` as a share of the range from the worst strategy to the best (0 if none)."""
    return lost / (optimum - worst) if optimum > worst else 0.0


def _objective(model: PwdModel, reward_set: str | None, aug: EpisodicModel,
               constraint: str | None, best: float) -> tuple[Objective, float]:
    """What rules are scored by, and the optimum they are measured against (``best``, the
    unconstrained one, without a constraint)."""
    if constraint is None:
        return Objective(), best
    from ..checking.safety import constrained_optimum, constraint_cost
    found = constrained_optimum(model, reward_set, constraint)
    result = found.result
    if not result.feasible:
        raise OptionError("constraint", constraint, f"no strategy meets it (the least cost "
                          f"is {result.min_cost:.6g})")
    assert found.constraint.threshold is not None
    cost = constraint_cost(aug, found.constraint)
    return Objective(cost=cost, budget=float(found.constraint.threshold),
                     lam=float(result.multiplier)), float(result.value)


def _optimal_cells(cells: Cells) -> tuple[np.ndarray, np.ndarray]:
    """The optimum's action in every cell a session reaches (-1 elsewhere), and how likely a
    session under it is there: what the greedy fit is grown to."""
    aug = cells.aug
    solution = aug.finite.optimum()
    acts = aug.mdp.row_action[solution.policy]
    d = aug.finite.distributions(solution.policy)[:aug.horizon]
    here = (cells.cell_of >= 0) & aug.live
    target = np.full(cells.n_states, -1)
    weight = np.zeros(cells.n_states)
    target[cells.cell_of[here]] = acts[here]
    weight[cells.cell_of[here]] = d[here]
    return target, weight


def exact_tree(cells: Cells) -> Rule:
    """The optimal strategy itself as a tree: its action in every cell a session reaches,
    over every axis-aligned test (:func:`candidate_tests` with ``every_threshold``), grown
    greedily until each leaf takes one action there (each cell counting once, as dtControl
    counts a controller's rows); the smaller of the trees by Gini impurity and by entropy."""
    tests = candidate_tests(cells, every_threshold=True)
    search = Search(cells, tests)
    target, _ = _optimal_cells(cells)
    weight = (target >= 0).astype(float)
    grown = [search.greedy(target, weight, None, impurity) for impurity in ("gini", "entropy")]
    return Rule(min(grown, key=leaves), tests)


def size_data(size: Sized, actions: tuple[str, ...]) -> dict:
    """One size as JSON data."""
    found, rule = size.found, size.found.rule
    return {"depth": found.depth, "leaves": leaves(rule.tree), "rule_depth": depth(rule.tree),
            "rule": rule.decision(actions), "text": rule.text(actions),
            **size.evaluation.as_dict(), "loss": size.loss, "loss_share": size.share,
            "meets_constraint": bool(np.isfinite(found.value)),
            "proven": found.proven, "bound": found.bound, "gap": found.bound - found.value,
            "bounds_computed": found.bounds, "seconds": found.seconds, "method": found.method,
            "greedy_value": size.greedy_value}


__all__ = ["Explanation", "Rule", "Sized", "explain", "size_data"]
