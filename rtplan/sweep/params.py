"""What a study may vary, and how a point's values make its model and its settings.

A parameter is named by a dotted path, most of them the model file's own entries:

==================================  ===========================================================
``model``                           a model file or bundled name (values: strings)
``reward``                          the reward set (values: strings)
``knobs.<knob>``                    a knob of the model's parametric family
``knobs.<kind>.<knob>``             a knob of a trigger kind's family
``choice.<stop|continue|change>``   that outcome's probability in every state; the outcome
                                    the study names in ``study.choice_rest`` (default
                                    ``continue``) takes what the others leave
``rewards.<factor>.<level>``        a per-level reward term, as in the model file
                                    (``rewards.emotion.Neg``)
``rewards.stop_reward``
``rewards.<factor>.<set>.<action>.<level>``
                                    one action's per-level term in a reward set (an action
                                    of the model, or its forced action):
                                    ``rewards.relevance.R1.easy.RR``
``rewards.table.<set>.<action>.<state>``
                                    one entry of a reward set's explicit table
``transitions.<action>.<state>.<next>``
                                    P(next | state, action), one entry of the transition
                                    tables (each row must still sum to 1)
``episode.<setting>``               ``gamma``, ``max_rounds``, ``max_triggers``, ``choice_after``
``ql.<setting>``                    a Q-learning protocol setting (``alpha``, ``epsilon``,
                                    ``epochs``, ...) for ``compare-ql``
==================================  ===========================================================

A point whose values leave the model's domain (a family's unordered cuts, choice
probabilities that do not sum to 1) is not an error of the study: :func:`point_model` raises
:class:`PointError` and the sweep records the point with its error.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any

import numpy as np

from ..model import CHOICE_OUTCOMES, EpisodeSettings, PwdModel
from ..model.family import knobs_of, with_knobs
from ..model.pwd_model import ROW_SUM_TOLERANCE
from ..ql.protocol import ProtocolSettings

CATEGORICAL = ("model", "reward")
EPISODE_SETTINGS = tuple(f.name for f in dataclasses.fields(EpisodeSettings))
QL_SETTINGS = tuple(f.name for f in dataclasses.fields(ProtocolSettings))


class PointError(Exception):
    """A point's values make no model (the sweep records the message in the point's row)."""


def kind_of(name: str) -> str | None:
    """The fault in a parameter name, or None for a name this module knows. What the name
    refers to inside a model (a knob, an action) is checked by :func:`check_names`."""
    parts = name.split(".")
    head = parts[0]
    if name in CATEGORICAL:
        return None
    if head == "knobs" and len(parts) in (2, 3):
        return None
    if head == "choice" and len(parts) == 2:
        return None if parts[1] in CHOICE_OUTCOMES else \
            f"no choice outcome {parts[1]!r} (use {', '.join(CHOICE_OUTCOMES)})"
    if head == "rewards":
        if (len(parts) == 2 and parts[1] == "stop_reward") or len(parts) in (3, 5):
            return None
        return ("a reward parameter is rewards.<factor>.<level>, rewards.stop_reward, "
                "rewards.<factor>.<set>.<action>.<level> or rewards.table.<set>.<action>.<state>")
    if head == "transitions":
        return None if len(parts) == 4 else \
            "a transition parameter is transitions.<action>.<state>.<next>"
    if head == "episode" and len(parts) == 2:
        return None if parts[1] in EPISODE_SETTINGS else \
            f"no episode setting {parts[1]!r} (use {', '.join(EPISODE_SETTINGS)})"
    if head == "ql" and len(parts) == 2:
        return None if parts[1] in QL_SETTINGS else \
            f"no Q-learning setting {parts[1]!r} (use {', '.join(QL_SETTINGS)})"
    return ("not a parameter (use model, reward, knobs.<knob>, choice.<outcome>, "
            "rewards.<...>, transitions.<action>.<state>.<next>, episode.<setting> or "
            "ql.<setting>)")


def is_integer(name: str) -> bool:
    """Whether the parameter takes integers (the episode's sizes, the protocol's counts)."""
    head, _, setting = name.partition(".")
    settings = {"episode": EpisodeSettings, "ql": ProtocolSettings}.get(head)
    if settings is None:
        return False
    default = getattr(settings(), setting)      # the settings' own types say it
    return isinstance(default, int) and not isinstance(default, bool)


def check_names(model: PwdModel, names: list[str]) -> tuple[str, str] | None:
    """The first (name, fault) among ``names`` that ``model`` cannot take, or None."""
    for name in names:
        parts = name.split(".")
        if parts[0] == "knobs":
            known = knobs_of(model)
            if not known:
                return name, f"model {model.name!r} has no parametric family, so no knobs"
            if name.split(".", 1)[1] not in known:
                return name, (f"model {model.name!r} has no knob {name.split('.', 1)[1]!r}"
                              + (" (a trigger kind's knob is knobs.<kind>.<knob>)"
                                 if model.kinds is not None else
                                 f" (family {model.family!r})"))
        if parts[0] == "rewards" and parts[1] != "stop_reward":
            fault = _reward_fault(model, parts[1:])
            if fault:
                return name, f"model {model.name!r} {fault}"
        if parts[0] == "transitions":
            fault = _transition_fault(model, parts[1:])
            if fault:
                return name, f"model {model.name!r} {fault}"
    return None


def _transition_fault(model: PwdModel, parts: list[str]) -> str | None:
    """What ``model`` lacks for ``transitions.<action>.<state>.<next>``, or None."""
    if parts[0] not in model.actions:
        return f"has no learnable action {parts[0]!r}"
    for state in parts[1:]:
        if state not in model.state_names:
            return f"has no state {state!r}"
    return None


def _reward_fault(model: PwdModel, parts: list[str]) -> str | None:
    """What ``model`` lacks for the reward parameter ``rewards.<parts>``, or None."""
    terms, space = model.reward_terms, model.space
    if parts[0] == "table":
        if parts[1] not in terms.tables:
            return (f"has no explicit reward table {parts[1]!r}"
                    + (f" (it has {', '.join(terms.tables)})" if terms.tables else ""))
        fault = None
        try:
            space.index(parts[3])
        except ValueError:
            fault = f"has no state {parts[3]!r}"
        return _action_fault(model, parts[2]) or fault
    try:
        levels = space.factors[space.factor(parts[0])].levels
    except KeyError:
        return f"has no factor {parts[0]!r} (it has {', '.join(f.name for f in space.factors)})"
    if len(parts) == 2:
        if parts[0] not in terms.per_level:
            return f"has no per-level reward term of {parts[0]!r}"
    else:
        by_set = terms.per_action.get(parts[1], {})
        if parts[0] not in by_set:
            return f"has no per-action reward term of {parts[0]!r} in a reward set {parts[1]!r}"
        fault = _action_fault(model, parts[2])
        if fault:
            return fault
    level = parts[-1]
    return None if level in levels else \
        f"has no level {level!r} of {parts[0]!r} (it has {', '.join(levels)})"


def _action_fault(model: PwdModel, action: str) -> str | None:
    return None if action in (*model.actions, model.forced_action) else \
        f"has no action {action!r}"


def point_model(base: PwdModel, values: Mapping[str, Any], choice_rest: str) -> PwdModel:
    """``base`` with a point's model parameters applied (knobs, choice, rewards, episode).

    Raises
    ------
    PointError
        Where the values leave the model's domain.
    """
    knobs = {k.split(".", 1)[1]: float(v) for k, v in values.items() if k.startswith("knobs.")}
    model = base
    if knobs:
        try:
            model = with_knobs(model, knobs)
        except ValueError as exc:
            raise PointError(str(exc)) from None
        if not np.all(np.isfinite(model.transitions)):
            raise PointError("the knobs give transition probabilities that are not finite")
    changes: dict[str, Any] = {}
    entries = {k: float(v) for k, v in values.items() if k.startswith("transitions.")}
    if entries:
        changes["transitions"] = _transitions(model, entries)
    choice = {k.split(".", 1)[1]: float(v) for k, v in values.items() if k.startswith("choice.")}
    if choice:
        changes["choice"] = _choice(model, choice, choice_rest)
    rewards = {k: float(v) for k, v in values.items() if k.startswith("rewards.")}
    if rewards:
        changes.update(_rewards(model, rewards))
    episode = {k.split(".", 1)[1]: v for k, v in values.items() if k.startswith("episode.")}
    if episode:
        changes["episode"] = dataclasses.replace(model.episode, **episode)
    return dataclasses.replace(model, **changes) if changes else model


def _choice(model: PwdModel, given: dict[str, float], rest: str) -> np.ndarray:
    table = model.choice.copy()
    for outcome, p in given.items():
        table[:, CHOICE_OUTCOMES.index(outcome)] = p
    if rest not in given:
        others = [CHOICE_OUTCOMES.index(o) for o in CHOICE_OUTCOMES if o != rest]
        table[:, CHOICE_OUTCOMES.index(rest)] = 1.0 - table[:, others].sum(axis=1)
    if np.any(table < 0):
        raise PointError(f"choice probabilities {_row(table[np.any(table < 0, axis=1)][0])} "
                         "include a negative one")
    total = table.sum(axis=1)
    if np.any(np.abs(total - 1.0) > ROW_SUM_TOLERANCE):
        raise PointError(f"choice probabilities {_row(table[np.argmax(np.abs(total - 1))])} "
                         "do not sum to 1")
    table.setflags(write=False)
    return table


def _transitions(model: PwdModel, entries: dict[str, float]) -> np.ndarray:
    """The transition tables with ``entries`` set; each row they touch must still be a
    distribution (nothing is renormalised)."""
    table = model.transitions.copy()
    names = model.state_names
    touched = set()
    for name, p in entries.items():
        _, action, state, after = name.split(".")
        if not 0.0 <= p <= 1.0:
            raise PointError(f"{name} = {p:g} is not a probability")
        a, s = model.actions.index(action), names.index(state)
        table[a, s, names.index(after)] = p
        touched.add((a, s))
    for a, s in sorted(touched):
        total = table[a, s].sum()
        if abs(total - 1.0) > ROW_SUM_TOLERANCE:
            raise PointError(f"the row transitions.{model.actions[a]}.{names[s]} sums to "
                             f"{total:.6g}, not 1")
    table.setflags(write=False)
    return table


def _row(row: np.ndarray) -> str:
    return "(" + ", ".join(f"{o}={p:.6g}" for o, p in zip(CHOICE_OUTCOMES, row, strict=True)) + ")"


def _rewards(model: PwdModel, values: dict[str, float]) -> dict[str, Any]:
    terms, space = model.reward_terms, model.space
    per_level = {f: v.copy() for f, v in terms.per_level.items()}
    per_action = {s: {f: v.copy() for f, v in t.items()} for s, t in terms.per_action.items()}
    tables = {s: v.copy() for s, v in terms.tables.items()}
    stop = model.stop_reward
    actions = (*model.actions, model.forced_action)

    def level(factor: str, name: str) -> int:
        return space.factors[space.factor(factor)].levels.index(name)

    for name, v in values.items():
        parts = name.split(".")[1:]
        if parts == ["stop_reward"]:
            stop = v
        elif parts[0] == "table":
            tables[parts[1]][actions.index(parts[2]), space.index(parts[3])] = v
        elif len(parts) == 2:
            per_level[parts[0]][level(parts[0], parts[1])] = v
        else:
            per_action[parts[1]][parts[0]][actions.index(parts[2]), level(parts[0], parts[3])] = v
    return {"reward_terms": terms.replaced(per_level, per_action, tables), "stop_reward": stop}


def ql_settings(base: ProtocolSettings, values: Mapping[str, Any]) -> ProtocolSettings:
    """The protocol settings of a point (``ql.*`` values over ``base``)."""
    given = {k.split(".", 1)[1]: v for k, v in values.items() if k.startswith("ql.")}
    return dataclasses.replace(base, **given) if given else base
