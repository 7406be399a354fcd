"""What a study may vary, and how a point's values make its model and its settings.

A parameter is named by a dotted path, most of them the model file's own entries:

==================================  ===========================================================
``model``                           a model file or bundled name (values: strings)
``reward``                          the reward set (values: strings)
``knobs.<knob>``                    a knob of the model's parametric family
``choice.<stop|continue|change>``   that outcome's probability in every state; the outcome
                                    the study names in ``study.choice_rest`` (default
                                    ``continue``) takes what the others leave
``rewards.emotion.<Neg|Neu|Pos>``   a reward component, as in the model file
``rewards.confusion.<No|Yes>``
``rewards.stop_reward``
``rewards.relevance.<set>.<action>.<NR|IR|RR>``
                                    one action's relevance reward in a reward set (an action
                                    of the model, or its forced action)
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
from types import MappingProxyType
from typing import Any

import numpy as np

from ..model import CHOICE_OUTCOMES, EpisodeSettings, PwdModel
from ..model.family import FAMILIES, with_knobs
from ..model.pwd_model import CONFUSION_LABELS, EMOTION_LABELS, RELEVANCE_LABELS, ROW_SUM_TOLERANCE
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
    if head == "knobs" and len(parts) == 2:
        return None
    if head == "choice" and len(parts) == 2:
        return None if parts[1] in CHOICE_OUTCOMES else \
            f"no choice outcome {parts[1]!r} (use {', '.join(CHOICE_OUTCOMES)})"
    if head == "rewards":
        labels = {"emotion": EMOTION_LABELS, "confusion": CONFUSION_LABELS}
        if len(parts) == 3 and parts[1] in labels:
            return None if parts[2] in labels[parts[1]] else \
                f"no level {parts[2]!r} (use {', '.join(labels[parts[1]])})"
        if len(parts) == 2 and parts[1] == "stop_reward":
            return None
        if len(parts) == 5 and parts[1] == "relevance":
            return None if parts[4] in RELEVANCE_LABELS else \
                f"no relevance level {parts[4]!r} (use {', '.join(RELEVANCE_LABELS)})"
        return ("a reward parameter is rewards.emotion.<level>, rewards.confusion.<level>, "
                "rewards.stop_reward or rewards.relevance.<set>.<action>.<level>")
    if head == "episode" and len(parts) == 2:
        return None if parts[1] in EPISODE_SETTINGS else \
            f"no episode setting {parts[1]!r} (use {', '.join(EPISODE_SETTINGS)})"
    if head == "ql" and len(parts) == 2:
        return None if parts[1] in QL_SETTINGS else \
            f"no Q-learning setting {parts[1]!r} (use {', '.join(QL_SETTINGS)})"
    return ("not a parameter (use model, reward, knobs.<knob>, choice.<outcome>, "
            "rewards.<...>, episode.<setting> or ql.<setting>)")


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
            if model.family is None:
                return name, f"model {model.name!r} has no parametric family, so no knobs"
            if parts[1] not in FAMILIES[model.family].KNOBS:
                return name, f"family {model.family!r} has no knob {parts[1]!r}"
        if parts[0] == "rewards" and parts[1] == "relevance":
            if parts[2] not in model.relevance_reward:
                return name, (f"model {model.name!r} has no reward set {parts[2]!r} (it has "
                              f"{', '.join(model.relevance_reward)})")
            if parts[3] not in (*model.actions, model.forced_action):
                return name, f"model {model.name!r} has no action {parts[3]!r}"
    return None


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


def _row(row: np.ndarray) -> str:
    return "(" + ", ".join(f"{o}={p:.6g}" for o, p in zip(CHOICE_OUTCOMES, row, strict=True)) + ")"


def _rewards(model: PwdModel, values: dict[str, float]) -> dict[str, Any]:
    emotion, confusion = model.emotion_reward.copy(), model.confusion_reward.copy()
    relevance = {name: table.copy() for name, table in model.relevance_reward.items()}
    stop = model.stop_reward
    actions = (*model.actions, model.forced_action)
    for name, v in values.items():
        parts = name.split(".")
        if parts[1] == "emotion":
            emotion[EMOTION_LABELS.index(parts[2])] = v
        elif parts[1] == "confusion":
            confusion[CONFUSION_LABELS.index(parts[2])] = v
        elif parts[1] == "stop_reward":
            stop = v
        else:
            relevance[parts[2]][actions.index(parts[3]), RELEVANCE_LABELS.index(parts[4])] = v
    for array in (emotion, confusion, *relevance.values()):
        array.setflags(write=False)
    return {"emotion_reward": emotion, "confusion_reward": confusion, "stop_reward": stop,
            "relevance_reward": MappingProxyType(relevance)}


def ql_settings(base: ProtocolSettings, values: Mapping[str, Any]) -> ProtocolSettings:
    """The protocol settings of a point (``ql.*`` values over ``base``)."""
    given = {k.split(".", 1)[1]: v for k, v in values.items() if k.startswith("ql.")}
    return dataclasses.replace(base, **given) if given else base
