"""The explorer's JSON API as plain functions over one base model: the controls a page shows,
and for a set of edits the exact optimum, its strategy map, a simulated session and the
edited model as a model file. The server (:mod:`rtplan.explore.server`) only routes to them.

An *edit set* maps a parameter, named as a study names it (:mod:`rtplan.sweep.params`:
``knobs.rel_easy``, ``choice.stop``, ``rewards.emotion.Pos``, ``episode.gamma``,
``episode.max_rounds``), to a number. Every request carries the whole set, so the server keeps
no state: two tabs, each with its own set, never see each other's model. A fault in a request
is a :class:`RequestError` naming the field and what is wrong (the server answers it with a
400 and that JSON); nothing else a request holds can raise.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..mdp.errors import ModelError
from ..model import PwdModel
from ..model.family import knobs_of

MAX_ROUNDS = 200
MAX_SEED = 2**63 - 1


class RequestError(Exception):
    """A request the API cannot answer: ``field`` (a JSON path) and ``fault``."""

    def __init__(self, field: str, fault: str):
        super().__init__(f"{field}: {fault}")
        self.field, self.fault = field, fault

    def as_dict(self) -> dict:
        return {"error": {"field": self.field, "fault": self.fault}}


@dataclass(frozen=True)
class Control:
    """One number a page lets a person move: its parameter, label, range and value."""

    name: str
    label: str
    group: str
    low: float
    high: float
    step: float
    value: float
    integer: bool = False


class Explorer:
    """The API over ``model`` (see the module docstring)."""

    def __init__(self, model: PwdModel):
        self.model = model
        self.controls = _controls(model)
        self._by_name = {c.name: c for c in self.controls}

    # -- what a page shows -----------------------------------------------------------------
    def describe(self) -> dict:
        """The model's name, states, actions and controls."""
        model = self.model
        return {"model": model.name, "source": model.source, "states": model.state_names,
                "actions": list(model.actions), "forced_action": model.forced_action,
                "choice_after": model.episode.choice_after,
                "controls": [c.__dict__ for c in self.controls]}

    def edited(self, body: Any) -> PwdModel:
        """The base model with the request's ``edits`` applied."""
        from ..sweep.params import PointError, point_model
        if not isinstance(body, dict):
            raise RequestError("body", "must be a JSON object")
        edits = body.get("edits", {})
        if not isinstance(edits, dict):
            raise RequestError("edits", "must be an object {parameter: number}")
        values: dict[str, float | int] = {}
        for name, value in edits.items():
            control = self._by_name.get(name)
            if control is None:
                raise RequestError(f"edits.{name}", "not a control of this model")
            if isinstance(value, bool) or not isinstance(value, int | float) \
                    or not math.isfinite(value):
                raise RequestError(f"edits.{name}", "must be a finite number")
            if control.integer:
                if value != int(value):
                    raise RequestError(f"edits.{name}", "must be a whole number")
                value = int(value)
            if not control.low <= value <= control.high:
                raise RequestError(f"edits.{name}", f"must be within [{control.low:g}, "
                                   f"{control.high:g}]")
            values[name] = value
        try:
            return point_model(self.model, values, "continue")
        except (PointError, ModelError, ValueError) as exc:
            raise RequestError("edits", str(exc)) from None

    # -- the answers -----------------------------------------------------------------------
    def solve(self, body: Any) -> dict:
        """The exact optimum of the edited model (under ``constraint``: P(stop) <= that
        bound, if given), its numbers and its strategy map."""
        began = time.perf_counter()
        model = self.edited(body)
        bound = body.get("constraint")
        if bound is not None and (isinstance(bound, bool) or not isinstance(bound, int | float)
                                  or not 0 <= bound <= 1):
            raise RequestError("constraint", "must be a probability in [0, 1], or null")
        from ..pwd.evaluate import evaluate
        from ..pwd.forms import compile_episodic
        aug = compile_episodic(model)
        if bound is None:
            rows = aug.finite.optimum().policy
            mixture = None
        else:
            from ..checking.safety import constrained_optimum
            found = constrained_optimum(model, None, f'P<={float(bound)!r} [F "stopped"]')
            result = found.result
            if not result.feasible:
                raise RequestError("constraint", f"no strategy keeps P(stop) <= {bound:g} "
                                   f"(the least is {result.min_cost:.6g})")
            rows = result.strategies[0].rows
            mixture = {"weights": list(result.weights), "value": result.value,
                       "p_stop": result.cost}
        ev = evaluate(aug, rows)
        answer = {"model": model.name, "reward": aug.reward_set, **ev.as_dict(),
                  "strategy": strategy_map(aug, rows), "mixture": mixture,
                  "method": "backward induction (exact)" if bound is None else
                  "Lagrangian search over backward inductions (exact)"}
        if mixture is not None:        # the optimum's own numbers: a mixture of two strategies
            answer.update(value=mixture["value"], p_stop=mixture["p_stop"])
        answer["seconds"] = time.perf_counter() - began
        return answer

    def session(self, body: Any) -> dict:
        """One session under the edited model's optimum with ``seed``, round by round: the
        rows ``rtplan simulate --sessions 1 --seed S`` logs."""
        model = self.edited(body)
        seed = body.get("seed", 0)
        if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed <= MAX_SEED:
            raise RequestError("seed", f"must be a whole number in [0, {MAX_SEED}]")
        from ..data.simulated import as_log
        from ..model import CHOICE_OUTCOMES
        from ..pwd.forms import compile_episodic
        from ..pwd.simulate import record
        from ..strategies.named import kernel_strategy
        aug = compile_episodic(model)
        log = as_log(aug, record(aug, kernel_strategy(aug, "optimal"), 1, seed))
        names, actions = model.state_names, [*model.actions, model.forced_action]
        steps = [{"step": int(log.step[i]), "trigger": int(log.trigger[i]),
                  "state": names[log.state[i]], "k": int(log.k[i]),
                  "action": actions[log.action[i]],
                  "outcome": CHOICE_OUTCOMES[log.outcome[i]] if log.outcome[i] >= 0 else None,
                  "next_state": names[log.next_state[i]] if log.next_state[i] >= 0 else None,
                  "reward": float(log.reward[i])} for i in range(log.step.size)]
        return {"seed": seed, "steps": steps}

    def model_file(self, body: Any) -> str:
        """The edited model as a model file (explicit tables: ``rtplan solve --model FILE``
        reads it back to the same numbers)."""
        from ..model import to_explicit_toml
        return to_explicit_toml(self.edited(body))


def strategy_map(aug, rows: np.ndarray) -> dict:
    """The strategy as a page draws it: the action in every PwD state and run k in round 1
    (first trigger), and for each the rounds at which it changes (first trigger)."""
    model, mdp, K = aug.model, aug.mdp, aug.choice_after
    names = mdp.action_names
    first: dict[str, list[str]] = {}
    changes: dict[str, list[list]] = {}
    for s, state in enumerate(model.state_names):
        first[state] = []
        for k in range(K):
            x = aug.state(s, k)
            acts = [names[mdp.row_action[rows[t, x]]] for t in range(aug.horizon)]
            first[state].append(acts[0])
            changes[f"{state}/{k}"] = [[t + 1, a] for t, a in enumerate(acts)
                                       if t > 0 and a != acts[t - 1]]
    return {"first_round": first, "changes": changes}


def _controls(model: PwdModel) -> tuple[Control, ...]:
    """Gamma and the number of rounds, the choice probabilities (where every state has the
    same), the per-level reward terms and the stop reward, and the knobs of the model's
    family, in that order (the page's)."""
    episode = model.episode
    out = [Control("episode.gamma", "discount gamma", "session", 0.5, 1.0, 0.01,
                   float(episode.gamma)),
           Control("episode.max_rounds", "rounds in a session", "session", 1, MAX_ROUNDS, 1,
                   episode.max_rounds, integer=True)]
    choice = model.choice
    if np.allclose(choice, choice[0]):
        from ..model import CHOICE_OUTCOMES
        out += [Control(f"choice.{o}", f"P({o}) at the choice", "choice", 0.0, 1.0, 0.01,
                        float(choice[0, i])) for i, o in enumerate(CHOICE_OUTCOMES)
                if o != "continue"]
    for factor, terms in model.reward_terms.per_level.items():
        levels = model.space.factors[model.space.factor(factor)].levels
        out += [Control(f"rewards.{factor}.{level}", f"reward of {factor} = {level}", "rewards",
                        float(v) - 10.0, float(v) + 10.0, 0.1, float(v))
                for level, v in zip(levels, terms, strict=True)]
    out.append(Control("rewards.stop_reward", "reward of a stop", "rewards",
                       model.stop_reward - 20.0, model.stop_reward + 20.0, 0.5,
                       float(model.stop_reward)))
    out += [Control(f"knobs.{name}", name, "knobs (the model's family)", round(v - 3.0, 4),
                    round(v + 3.0, 4), 0.01, v) for name, (_, _, _, v) in knobs_of(model).items()]
    return tuple(out)
