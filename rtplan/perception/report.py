"""What noisy perception costs: the exact value of strategies that act on what the robot
perceives, and proven bounds on the best such strategy (:func:`perception_report`)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ..mdp.beliefs import BeliefBounds, belief_bounds
from ..mdp.pomdp import FinitePOMDP, evaluate_controller
from ..model import PwdModel
from ..model.perception import Perception
from ..pwd.evaluate import Evaluation, evaluate
from .product import PerceivedSession, perceived_session


@dataclass(frozen=True)
class Scored:
    """One strategy's exact numbers: seen exactly (``perfect``: the model as it is) and acting
    on perceptions (``perceived``: the product chain)."""

    name: str
    perfect: Evaluation
    perceived: Evaluation


@dataclass(frozen=True)
class PerceptionReport:
    """What :func:`perception_report` found.

    Attributes
    ----------
    session : PerceivedSession or None
        The compiled session (None where only the numbers are kept).
    optimum : float
        The value of the best strategy when the robot sees the state exactly.
    scored : tuple of Scored
        The optimum applied to perceptions (``naive``), and every strategy asked for.
    bounds : BeliefBounds or None
        Bounds on the best strategy acting on perceptions (None where not asked).
    controller : dict
        The bounds' controller evaluated exactly on its product chain (``value``,
        ``p_stop``, ``expected_rounds``): its value is the lower bound.
    """

    session: PerceivedSession | None
    optimum: float
    scored: tuple[Scored, ...]
    bounds: BeliefBounds | None
    controller: dict[str, float] | None


def score(session: PerceivedSession, name: str, rows: np.ndarray) -> Scored:
    """A strategy on the model's states (chosen rows of ``session.seen``) scored exactly,
    seen exactly and acting on perceptions."""
    return Scored(name=name, perfect=evaluate(session.seen, rows),
                  perceived=evaluate(session.product, session.product_rows(rows)))


def observed_pomdp(session: PerceivedSession) -> FinitePOMDP:
    """The product chain as a POMDP whose observation is the model's state (o, k, m)."""
    return FinitePOMDP(session.product.finite, session.observation)


def perception_report(model: PwdModel, perception: Perception | None = None,
                      reward_set: str | None = None,
                      strategies: dict[str, Callable] | None = None, bounds: bool = True,
                      gap: float = 0.01, time_limit: float = 10.0,
                      progress: Callable[[float, float], None] | None = None
                      ) -> PerceptionReport:
    """The exact cost of noisy perception, and bounds on the best strategy acting on perceptions.

    Rewards follow the true state; the run of bad moments, the forced choice and the strategy
    follow the perceived one. Each strategy is scored exactly on the product chain of true and
    perceived states. The best strategy that acts on perceptions is bracketed: a finite-state
    controller, evaluated exactly, from below; the sawtooth over the fast informed bound from
    above, for every such strategy.

    Parameters
    ----------
    model : PwdModel
    perception : Perception, optional
        How the robot perceives the PwD (default: the model's ``[perception]``).
    reward_set : str, optional
        Default: the model's.
    strategies : dict of str to callable, optional
        More strategies to score beside the naive one (the optimum of perfect perception), by
        name: each a function of the compiled model giving its chosen rows.
    bounds : bool
        Bound the best strategy too (False: score the strategies only).
    gap : float
        Refine the bounds until upper - lower <= ``gap`` times the upper bound's size ...
    time_limit : float
        ... or for this many seconds; both bounds hold either way.
    progress : callable, optional
        Called with (seconds spent, the gap now) as the refinement goes.

    Returns
    -------
    PerceptionReport
        Each strategy's numbers with perfect and with noisy perception, and the bounds with
        the controller that attains the lower one.
    """
    session = perceived_session(model, perception, reward_set)
    seen = session.seen
    optimum = seen.finite.optimum()
    scored = [score(session, "naive", optimum.policy)]
    for name, rows_of in (strategies or {}).items():
        scored.append(score(session, name, rows_of(seen)))
    found = controller = None
    if bounds:
        pomdp = observed_pomdp(session)
        positions = optimum.policy - seen.mdp.row_start[:-1]
        found = belief_bounds(pomdp, positions, gap=gap, time_limit=time_limit,
                              progress=progress)
        product = session.product
        totals = evaluate_controller(pomdp, found.controller, {
            "p_stop": product.stop_step,
            "expected_rounds": (~product.terminal[product.mdp.row_state]).astype(float)})
        controller = totals
    return PerceptionReport(session=session, optimum=float(optimum.values[0, seen.mdp.initial]),
                            scored=tuple(scored), bounds=found, controller=controller)
