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
    """The exact cost of noisy perception for the optimum and the ``strategies`` (name ->
    function of the compiled model giving its chosen rows), and bounds on the best strategy
    acting on perceptions, refined to ``gap`` (relative) or ``time_limit`` seconds."""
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
