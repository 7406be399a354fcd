"""The value of perception: over a range of one factor's accuracy, the naive deployment and
the bounded optimum against perfect perception (:func:`value_of_perception`)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np

from ..mdp.errors import OptionError
from ..model import PwdModel
from ..model.perception import Perception, accuracy_matrix, exact_perception, per_factor
from .report import PerceptionReport, perception_report

SHARES = (0.01, 0.05)       # "within 1 % / 5 % of perfect perception"


@dataclass(frozen=True)
class SweepPoint:
    """One accuracy's numbers (signed differences from perfect perception: noise need not
    cost, since it can skip a forced choice): its report without the compiled session (a
    sweep keeps the numbers, not every product chain)."""

    accuracy: float
    report: PerceptionReport

    @property
    def naive(self) -> float:
        return self.report.scored[0].perceived.value

    @property
    def lower(self) -> float:
        assert self.report.bounds is not None
        return self.report.bounds.lower

    @property
    def upper(self) -> float:
        assert self.report.bounds is not None
        return self.report.bounds.upper


@dataclass(frozen=True)
class PerceptionSweep:
    """:func:`value_of_perception`'s answer: the points in accuracy order, the value of
    perfect perception, and per share the smallest accuracy of the grid from which on the
    naive deployment (and, proven by both bounds, the best strategy) stays within that share
    of it (None: at no accuracy of the grid)."""

    factor: str
    points: tuple[SweepPoint, ...]
    perfect: float
    naive_within: dict[float, float | None]
    best_within: dict[float, float | None]


def parse_sweep(text: str, names: tuple[str, ...]) -> tuple[str, np.ndarray]:
    """``FACTOR=LO:HI[:N]`` as the factor and its N accuracies (default 6), evenly spaced.
    Raises OptionError naming the fault."""
    name, eq, rest = text.partition("=")
    parts = rest.split(":")
    try:
        if not eq or name.strip() not in names or len(parts) not in (2, 3):
            raise ValueError
        lo, hi = float(parts[0]), float(parts[1])
        n = int(parts[2]) if len(parts) == 3 else 6
    except ValueError:
        raise OptionError("sweep", text, f"give FACTOR=LO:HI or FACTOR=LO:HI:N with a factor "
                          f"of the model ({', '.join(names)})") from None
    if not 0.0 <= lo < hi <= 1.0 or n < 2:
        raise OptionError("sweep", text, "needs 0 <= LO < HI <= 1 and N >= 2")
    return name.strip(), np.linspace(lo, hi, n)


def _within(accuracies: np.ndarray, ok: np.ndarray) -> float | None:
    """The smallest accuracy from which on every point is ok."""
    if not ok[-1]:
        return None
    bad = np.flatnonzero(~ok)
    return float(accuracies[bad[-1] + 1] if bad.size else accuracies[0])


def value_of_perception(model: PwdModel, factor: str, accuracies: np.ndarray,
                        base: Perception | None = None, reward_set: str | None = None,
                        gap: float = 0.01, time_limit: float = 10.0,
                        progress: Callable[[], None] | None = None) -> PerceptionSweep:
    """The value of perception: for each accuracy of one factor, the naive deployment scored
    exactly and the best strategy bounded.

    Parameters
    ----------
    model : PwdModel
    factor : str
        The factor whose classifier's accuracy varies.
    accuracies : ndarray
        The accuracies, each in [0, 1].
    base : Perception, optional
        The other factors' perception (default: the model's).
    reward_set : str, optional
        Default: the model's.
    gap : float
        As :func:`~rtplan.perception.report.perception_report` takes it, per accuracy.
    time_limit : float
        Seconds per accuracy.
    progress : callable, optional
        Called after each accuracy.

    Returns
    -------
    PerceptionSweep
        The naive deployment's numbers and the bounds on the best strategy at each accuracy.
    """
    space = model.factor_space
    given = base or model.perception or exact_perception(space)
    if not given.factors:
        raise OptionError("sweep", factor, "the model's perception is a matrix over states "
                          "([perception.states]), not per factor")
    levels = len(space.factors[space.factor(factor)].levels)
    points = []
    for a in accuracies:
        perception = per_factor(space, {**given.factors, factor: accuracy_matrix(levels, a)})
        report = perception_report(model, perception, reward_set, gap=gap,
                                   time_limit=time_limit)
        points.append(SweepPoint(accuracy=float(a), report=replace(report, session=None)))
        if progress is not None:
            progress()
    perfect = points[0].report.optimum
    acc = np.array([p.accuracy for p in points])
    naive = np.array([p.naive for p in points])
    lower = np.array([p.lower for p in points])
    upper = np.array([p.upper for p in points])
    scale = abs(perfect)
    return PerceptionSweep(
        factor=factor, points=tuple(points), perfect=perfect,
        naive_within={s: _within(acc, np.abs(naive - perfect) <= s * scale) for s in SHARES},
        best_within={s: _within(acc, (np.abs(lower - perfect) <= s * scale)
                                & (np.abs(upper - perfect) <= s * scale)) for s in SHARES})


def sweep_png(sweep: PerceptionSweep, title: str) -> bytes:
    """The sweep as a figure: value against accuracy (perfect perception, the naive
    deployment, the best strategy's bounds as a band), and P(stop) below."""
    from ..output.figures import png, pyplot
    plt = pyplot()
    acc = np.array([p.accuracy for p in sweep.points])
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(7, 6.5), sharex=True,
                                      gridspec_kw={"height_ratios": [2, 1]})
    top.axhline(sweep.perfect, color="0.3", linestyle="--", label="perfect perception")
    top.fill_between(acc, [p.lower for p in sweep.points], [p.upper for p in sweep.points],
                     color="tab:blue", alpha=0.25, label="best strategy (proven bounds)")
    top.plot(acc, [p.lower for p in sweep.points], color="tab:blue", marker="o",
             label="best found (a controller)")
    top.plot(acc, [p.naive for p in sweep.points], color="tab:red", marker="s",
             label="naive: perfect perception's optimum")
    top.set_ylabel("value (expected discounted return)")
    top.legend(loc="best", fontsize=8)
    top.set_title(title, fontsize=10)
    bottom.plot(acc, [p.report.scored[0].perceived.p_stop for p in sweep.points],
                color="tab:red", marker="s", label="naive")
    bottom.plot(acc, [p.report.controller["p_stop"] for p in sweep.points
                      if p.report.controller is not None], color="tab:blue", marker="o",
                label="best found")
    bottom.axhline(sweep.points[0].report.scored[0].perfect.p_stop, color="0.3",
                   linestyle="--", label="perfect perception")
    bottom.set_ylabel("P(stop)")
    bottom.set_xlabel(f"accuracy of {sweep.factor}")
    bottom.legend(loc="best", fontsize=8)
    fig.tight_layout()
    return png(fig)
