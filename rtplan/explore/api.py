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
    """The explorer's API over one base model: what a page shows and every answer it asks for.

    Every request carries its whole edit set, so the explorer holds no state beyond the base
    model: two pages, each with its own edits, never see each other's model.

    Parameters
    ----------
    model : PwdModel
        The base model every edit set applies to.
    """

    def __init__(self, model: PwdModel):
        self.model = model
        self.controls = _controls(model)
        self._by_name = {c.name: c for c in self.controls}
        # a model without a family is edited in its tables, entry by entry
        self.tables = not knobs_of(model)

    # -- what a page shows -----------------------------------------------------------------
    def describe(self) -> dict:
        """What a page shows before any edit.

        Returns
        -------
        dict
            The model's name and source, its states and actions, the forced action,
            ``choice_after``, the actions' colours, every control (name, label, group, range,
            step, value), and for a model without a parametric family its transition tables.
        """
        model = self.model
        from .figure import COLOURS
        return {"model": model.name, "source": model.source, "states": model.state_names,
                "actions": list(model.actions), "forced_action": model.forced_action,
                "choice_after": model.episode.choice_after, "colours": list(COLOURS),
                "controls": [c.__dict__ for c in self.controls],
                "transitions": model.transitions.tolist() if self.tables else None}

    def edited(self, body: Any) -> PwdModel:
        """The base model with the request's edits applied.

        Parameters
        ----------
        body : dict
            The request: ``{"edits": {parameter: number, ...}}`` (every key optional).

        Returns
        -------
        PwdModel

        Raises
        ------
        RequestError
            Naming the field of ``body`` that is wrong and what is wrong with it.
        """
        from ..sweep.params import PointError, point_model
        if not isinstance(body, dict):
            raise RequestError("body", "must be a JSON object")
        edits = body.get("edits", {})
        if not isinstance(edits, dict):
            raise RequestError("edits", "must be an object {parameter: number}")
        values: dict[str, float | int] = {}
        for name, value in edits.items():
            control = self._by_name.get(name) or self._entry(name)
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

    def _entry(self, name: str) -> Control | None:
        """A transition table's entry as a control (models without a family), or None."""
        from ..sweep.params import check_names
        if not self.tables or not name.startswith("transitions.") or \
                len(name.split(".")) != 4 or check_names(self.model, [name]) is not None:
            return None
        _, action, state, after = name.split(".")
        names = self.model.state_names
        value = self.model.transitions[self.model.actions.index(action), names.index(state),
                                       names.index(after)]
        return Control(name, f"P({after} | {state}, {action})", "transitions", 0.0, 1.0,
                       0.01, float(value))

    # -- the answers -----------------------------------------------------------------------
    def solve(self, body: Any) -> dict:
        """The exact optimum of the edited model, its numbers and its strategy map.

        Parameters
        ----------
        body : dict
            The request: ``{"edits": {parameter: number, ...}}`` (every key optional);
            with ``"constraint": p`` (a probability), the optimum under P(stop) <= p.

        Returns
        -------
        dict
            The evaluation's numbers (value, p_stop, expected rounds, ...), ``strategy`` (as
            :func:`strategy_map`), ``mixture`` (under a constraint: the two strategies' weights,
            the value and P(stop) of the mixture; else None), ``method`` and ``seconds``.

        Raises
        ------
        RequestError
            Naming the field of ``body`` that is wrong and what is wrong with it.
        """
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
        """One simulated session under the edited model's optimum.

        Parameters
        ----------
        body : dict
            The request: ``{"edits": {parameter: number, ...}}`` (every key optional);
            ``"seed": n`` (default 0) seeds the session.

        Returns
        -------
        dict
            ``seed`` and ``steps``: the rows ``rtplan simulate --sessions 1 --seed n`` logs, round
            by round (step, trigger, state, k, action, outcome, next state, reward).

        Raises
        ------
        RequestError
            Naming the field of ``body`` that is wrong and what is wrong with it.
        """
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

    def strategy_file(self, body: Any) -> str:
        """The edited model's optimal strategy as a strategy file.

        Parameters
        ----------
        body : dict
            The request: ``{"edits": {parameter: number, ...}}`` (every key optional).

        Returns
        -------
        str
            JSON, time-dependent: what ``rtplan solve --exact --policy-out`` writes and ``check
            --policy`` reads.

        Raises
        ------
        RequestError
            Naming the field of ``body`` that is wrong and what is wrong with it.
        """
        from ..output.jsonout import dumps
        from ..pwd.forms import compile_episodic
        from ..strategies.files import strategy_data
        aug = compile_episodic(self.edited(body))
        return dumps(strategy_data(aug, aug.finite.optimum().policy))

    def drn(self, body: Any) -> str:
        """The edited model's episodic form as Storm's DRN.

        Parameters
        ----------
        body : dict
            The request: ``{"edits": {parameter: number, ...}}`` (every key optional).

        Returns
        -------
        str
            What ``rtplan export --format drn`` writes for the edited model.

        Raises
        ------
        RequestError
            Naming the field of ``body`` that is wrong and what is wrong with it.
        """
        from ..mdp.io.drn import write_drn
        from ..pwd.exported import explicit_model
        model = self.edited(body)
        return write_drn(explicit_model(model, "episodic"),
                         header=f"written by rtplan explore from {model.source} (edited)")

    def map_png(self, body: Any) -> bytes:
        """The optimal strategy's map as a picture.

        Parameters
        ----------
        body : dict
            The request: ``{"edits": {parameter: number, ...}}`` (every key optional).

        Returns
        -------
        bytes
            A PNG.

        Raises
        ------
        RequestError
            Naming the field of ``body`` that is wrong and what is wrong with it.
        """
        from ..pwd.forms import compile_episodic
        from .figure import map_png
        model = self.edited(body)
        aug = compile_episodic(model)
        return map_png(strategy_map(aug, aug.finite.optimum().policy), model.state_names,
                       list(model.actions),
                       f"{model.name}: the optimal strategy in round 1 (first trigger)")

    # -- the background answers (seconds): run by the server as cancellable jobs ----------
    def tab(self, body: Any) -> str:
        """The page a background request comes from.

        Parameters
        ----------
        body : dict
            The request, with ``"tab"``: the page's own random id.

        Returns
        -------
        str
            The id.

        Raises
        ------
        RequestError
            Unless the id is 1 to 64 letters, digits and ``-``.
        """
        tab = body.get("tab") if isinstance(body, dict) else None
        if not isinstance(tab, str) or not 1 <= len(tab) <= 64 or not all(
                c.isascii() and (c.isalnum() or c == "-") for c in tab):
            raise RequestError("tab", "must be the page's id (1 to 64 letters, digits, -)")
        return tab

    def model_file(self, body: Any) -> str:
        """The edited model as a model file.

        Parameters
        ----------
        body : dict
            The request: ``{"edits": {parameter: number, ...}}`` (every key optional).

        Returns
        -------
        str
            TOML with explicit tables: ``rtplan solve --model FILE`` reads it back to the same
            numbers.

        Raises
        ------
        RequestError
            Naming the field of ``body`` that is wrong and what is wrong with it.
        """
        from ..model import to_explicit_toml
        return to_explicit_toml(self.edited(body), "rtplan explore",
                                f"{self.model.source}, edited on the page")


def strategy_map(aug, rows: np.ndarray) -> dict:
    """The strategy as a page draws it: the action in every PwD state and run k in round 1
    (first trigger), and for each the rounds at which it changes (first trigger); where the
    robot chooses the trigger kind, the kind it offers with the choice in each PwD state
    (round 1, first trigger: ``offers``) and the kind it starts with (``first``), as the
    strategy file says them."""
    from ..strategies.files import strategy_data
    model, mdp, K = aug.model, aug.mdp, aug.choice_after
    names = mdp.action_names
    states = model.state_names
    cells = np.array([[aug.state(s, k) for k in range(K)] for s in range(len(states))])
    acts = mdp.row_action[rows[:, cells]]                     # (T, S, K) action ids
    first = {state: [names[a] for a in acts[0, s]] for s, state in enumerate(states)}
    t_at, s_at, k_at = np.nonzero(acts[1:] != acts[:-1])      # a change into round t + 2
    changes: dict[str, list[list]] = {f"{state}/{k}": [] for state in states for k in range(K)}
    for t, s, k in zip(t_at, s_at, k_at, strict=True):
        changes[f"{states[s]}/{k}"].append([int(t) + 2, names[acts[t + 1, s, k]]])
    offers = first_kind = None
    if len(model.offers) > 1 or (aug.opening is not None and not aug.opening.drawn):
        data = strategy_data(aug, rows)
        if "offers" in data:
            offers = {state: by_m["1"] for state, by_m in data["offers"][0].items()}
        first_kind = data.get("first")
    return {"first_round": first, "changes": changes, "offers": offers, "first": first_kind}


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


RULE_LOSS = 0.01          # the readable rule: within 1 % of the optimum (as explain's default)
RULE_DEPTH = 3            # up to 8 leaves
RULE_SECONDS = 2.0        # per depth searched: the page's rule is the best found by then


def pareto_of(model: PwdModel) -> dict:
    """The Pareto front P(stop) against the value, and the strategies marked on it
    (:func:`rtplan.checking.pareto.front`)."""
    from ..checking.pareto import data, front
    f = front(model, None, 'P [F "stopped"]')
    d = data(f)
    return {"x": d["x"], "y": d["y"], "markers": d["markers"],
            "vertices": [{"x": v["x"], "y": v["y"]} for v in d["vertices"]],
            "method": "the exact front: Lagrangian search over backward inductions"}


def rule_of(model: PwdModel) -> dict:
    """The smallest readable rule within :data:`RULE_LOSS` of the optimum, up to depth
    :data:`RULE_DEPTH` (:func:`rtplan.explain.report.explain`, :data:`RULE_SECONDS` a
    depth); the deepest searched where none is within it."""
    from ..explain.report import explain
    found = explain(model, None, RULE_LOSS, RULE_DEPTH, time_limit=RULE_SECONDS)
    size = found.smallest or found.sizes[-1]
    rule = size.found
    return {"within": found.smallest is not None, "loss_allowed": RULE_LOSS,
            "depth": rule.depth, "value": rule.value, "optimum": found.optimum,
            "share": size.share, "p_stop": size.evaluation.p_stop, "proven": rule.proven,
            "bound": rule.bound, "text": rule.rule.text(model.actions)}
