"""The PwD model: plain, validated, immutable data read from a TOML model file.

A model file (``models/*.toml``) has the sections

``[model]``        ``name``, optional ``description``;
``[space]``        ``states`` (the 18 PwD states, by name or index form; this order is the model's
                   state order), ``initial``, ``actions`` (the learnable robot actions) and
                   ``forced_action`` (the choice offered after ``choice_after`` bad moments);
``[transitions]``  exactly one of ``family`` + ``[transitions.knobs]`` (a parametric family, see
                   :mod:`rtplan.family`), ``[transitions.table.<action>]`` (one row of 18
                   probabilities per state, in ``space.states`` order) or ``csv`` (a long CSV file
                   ``action,state,next_state,prob``, relative to the model file; absent pairs are 0);
``[choice]``       ``stop``, ``continue``, ``change`` (constant), or ``[choice.per_state]`` with
                   one such inline table per state;
``[rewards]``      ``emotion`` {Neg, Neu, Pos}, ``confusion`` {No, Yes}, ``stop_reward``,
                   ``default`` (a reward-set name) and ``[rewards.relevance.<set>]``: per action
                   (learnable or forced) or ``other``, the inline table {NR, IR, RR};
``[episode]``      ``max_rounds``, ``max_triggers``, ``choice_after``, ``gamma``.

Nothing is filled in or renormalised: every fault is a :class:`~rtplan.errors.ModelError`
naming the file, the entry and what is wrong.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field
from enum import IntEnum
from pathlib import Path
from types import MappingProxyType
from typing import Mapping

import numpy as np

from .errors import ModelError
from .space import CANONICAL, RESET, PwdState

ROW_SUM_TOLERANCE = 1e-9


class ChoiceOutcome(IntEnum):
    """What the PwD answers when offered the choice; the columns of ``PwdModel.choice``."""

    STOP = 0
    CONTINUE = 1
    CHANGE = 2


@dataclass(frozen=True)
class EpisodeSettings:
    max_rounds: int = 50     # robot actions per session; afterwards the session is truncated
    max_triggers: int = 15   # memory triggers per session; changing past the last ends it
    choice_after: int = 2    # bad moments in a row after which the choice is forced
    gamma: float = 0.95      # discount factor


@dataclass(frozen=True)
class PwdModel:
    """A validated PwD model.

    Attributes
    ----------
    states : tuple of PwdState
        The 18 PwD states in the model's order; every array below is indexed in this order.
    initial : int
        Index of the initial PwD state.
    actions : tuple of str
        The learnable robot actions, indices ``0 .. n_actions-1``; the forced action
        ``forced_action`` has index ``n_actions`` wherever actions are indexed.
    transitions : ndarray, shape (n_actions, 18, 18)
        ``transitions[a, s, s'] = P(s' | s, a)``.
    choice : ndarray, shape (18, 3)
        ``choice[s, o]``: probability of outcome ``o`` (:class:`ChoiceOutcome`) when the choice
        is offered in state ``s``.
    emotion_reward, confusion_reward : ndarray, shapes (3,) and (2,)
        Reward components of the next state's emotion (Neg, Neu, Pos) and confusion (No, Yes).
    relevance_reward : mapping str -> ndarray, shape (n_actions + 1, 3)
        Per reward set, the response-relevance component (NR, IR, RR) of each action,
        the forced action last.
    """

    name: str
    source: str
    description: str
    states: tuple[PwdState, ...]
    initial: int
    actions: tuple[str, ...]
    forced_action: str
    transitions: np.ndarray
    choice: np.ndarray
    emotion_reward: np.ndarray
    confusion_reward: np.ndarray
    relevance_reward: Mapping[str, np.ndarray]
    default_reward: str
    stop_reward: float
    episode: EpisodeSettings
    family: str | None = None                              # parametric family, if any
    knobs: Mapping[str, float] = field(default_factory=dict)  # its knob values

    @property
    def n_states(self) -> int:
        return len(self.states)

    @property
    def n_actions(self) -> int:
        return len(self.actions)

    @property
    def state_names(self) -> list[str]:
        return [s.name for s in self.states]

    @property
    def reset(self) -> int:
        """Index of NR-Neu-No, where a change of memory trigger puts the PwD."""
        return self.states.index(RESET)

    def masks(self) -> dict[str, np.ndarray]:
        """Boolean masks over the PwD states: ``bad``, ``negative``, ``confused``, ``relevant``."""
        emo = np.array([s.emo for s in self.states])
        conf = np.array([s.conf for s in self.states])
        rel = np.array([s.rel for s in self.states])
        return {"bad": (emo == -1) | (conf == 1), "negative": emo == -1,
                "confused": conf == 1, "relevant": rel == 2}

    def reward_table(self, reward_set: str | None = None) -> np.ndarray:
        """``R[a, s'] = emotion(s') + confusion(s') + relevance(a, s')``, shape (n_actions+1, 18),
        the forced action last."""
        name = self.default_reward if reward_set is None else reward_set
        if name not in self.relevance_reward:
            raise ModelError(self.source, "rewards.relevance",
                             f"no reward set {name!r} (the model has "
                             f"{', '.join(sorted(self.relevance_reward))})")
        rel = np.array([s.rel for s in self.states])
        emo = np.array([s.emo for s in self.states])
        conf = np.array([s.conf for s in self.states])
        state_part = self.emotion_reward[emo + 1] + self.confusion_reward[conf]
        return state_part[None, :] + self.relevance_reward[name][:, rel]


# ----------------------------------------------------------------------------------------------
# Loading

def bundled_models() -> dict[str, Path]:
    """The model files that ship with rtplan, by name: installed beside the package
    (``rtplan/models``), or the checkout's ``models/`` folder in a source tree."""
    here = Path(__file__).resolve().parent
    for folder in (here / "models", here.parent / "models"):
        if folder.is_dir():
            return {p.stem: p for p in sorted(folder.glob("*.toml"))}
    return {}


def resolve_model(spec: str | Path) -> Path:
    """A ``--model`` value: a path to a model file, or the name of a bundled model."""
    path = Path(spec)
    if path.suffix == ".toml" or path.exists():
        return path
    found = bundled_models()
    if str(spec) in found:
        return found[str(spec)]
    raise ModelError("--model", "", f"{spec!r} is neither a file nor a bundled model "
                     f"(bundled: {', '.join(found) or 'none'})")


def load_model(spec: str | Path = "yuan2021") -> PwdModel:
    """Read and validate a model file (a path, or the name of a bundled model)."""
    path = resolve_model(spec)
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise ModelError(path, "", f"cannot read the file ({exc.__class__.__name__}: "
                         f"{getattr(exc, 'strerror', None) or exc})") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ModelError(path, "", f"not valid TOML ({exc})") from None
    return _Reader(path).model(data)


class _Reader:
    """Turns parsed TOML into a PwdModel, raising ModelError(file, entry, fault) on any fault."""

    def __init__(self, path: Path):
        self.path = path

    def fail(self, entry: str, fault: str):
        raise ModelError(self.path, entry, fault)

    # -- typed access ------------------------------------------------------------------------
    def table(self, parent: dict, key: str, entry: str, required: bool = True) -> dict | None:
        if key not in parent:
            if required:
                self.fail(entry, "missing section" if "." not in entry else "missing table")
            return None
        value = parent[key]
        if not isinstance(value, dict):
            self.fail(entry, f"must be a table, not {_kind(value)}")
        return value

    def only(self, table: dict, allowed: set[str], entry: str) -> None:
        unknown = sorted(set(table) - allowed)
        if unknown:
            self.fail(f"{entry}.{unknown[0]}" if entry else unknown[0],
                      f"unknown key (expected one of: {', '.join(sorted(allowed))})")

    def string(self, table: dict, key: str, entry: str, default: str | None = None) -> str:
        if key not in table:
            if default is not None:
                return default
            self.fail(entry, "missing key")
        value = table[key]
        if not isinstance(value, str):
            self.fail(entry, f"must be a string, not {_kind(value)}")
        return value

    def number(self, value, entry: str) -> float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            self.fail(entry, f"must be a number, not {_kind(value)}")
        if not math.isfinite(value):
            self.fail(entry, f"must be finite, not {value}")
        return float(value)

    def integer(self, table: dict, key: str, entry: str, minimum: int) -> int:
        if key not in table:
            self.fail(entry, "missing key")
        value = table[key]
        if isinstance(value, bool) or not isinstance(value, int):
            self.fail(entry, f"must be an integer, not {_kind(value)}")
        if value < minimum:
            self.fail(entry, f"must be at least {minimum}, not {value}")
        return value

    def probability_row(self, values, width: int, entry: str) -> np.ndarray:
        if not isinstance(values, list):
            self.fail(entry, f"must be an array of {width} probabilities, not {_kind(values)}")
        if len(values) != width:
            self.fail(entry, f"has {len(values)} entries, expected {width}")
        row = np.array([self.number(v, f"{entry}[{i}]") for i, v in enumerate(values)])
        self.check_distribution(row, entry)
        return row

    def check_distribution(self, row: np.ndarray, entry: str) -> None:
        negative = np.flatnonzero(row < 0)
        if negative.size:
            self.fail(entry, f"probability {row[negative[0]]!r} is negative")
        total = float(row.sum())
        if abs(total - 1.0) > ROW_SUM_TOLERANCE:
            self.fail(entry, f"probabilities sum to {total!r}, not 1 (tolerance "
                      f"{ROW_SUM_TOLERANCE:g}; rtplan does not renormalise)")

    # -- sections ----------------------------------------------------------------------------
    def model(self, data: dict) -> PwdModel:
        self.only(data, {"model", "space", "transitions", "choice", "rewards", "episode"}, "")
        meta = self.table(data, "model", "model")
        self.only(meta, {"name", "description"}, "model")
        name = self.string(meta, "name", "model.name")
        description = self.string(meta, "description", "model.description", default="")

        states, initial, actions, forced = self.space(self.table(data, "space", "space"))
        index = {s.name: i for i, s in enumerate(states)}
        transitions, family, knobs = self.transitions(
            self.table(data, "transitions", "transitions"), states, index, actions)
        choice = self.choice(self.table(data, "choice", "choice"), states, index)
        rewards = self.rewards(self.table(data, "rewards", "rewards"), actions, forced)
        episode = self.episode(self.table(data, "episode", "episode"))

        for array in (transitions, choice, rewards[0], rewards[1], *rewards[2].values()):
            array.setflags(write=False)
        return PwdModel(
            name=name, source=str(self.path), description=description, states=states,
            initial=initial, actions=actions, forced_action=forced, transitions=transitions,
            choice=choice, emotion_reward=rewards[0], confusion_reward=rewards[1],
            relevance_reward=MappingProxyType(rewards[2]), default_reward=rewards[3],
            stop_reward=rewards[4], episode=episode, family=family,
            knobs=MappingProxyType(knobs))

    def space(self, space: dict):
        self.only(space, {"states", "initial", "actions", "forced_action"}, "space")
        raw = space.get("states")
        if raw is None:
            self.fail("space.states", "missing key")
        if not isinstance(raw, list):
            self.fail("space.states", f"must be an array of states, not {_kind(raw)}")
        states: list[PwdState] = []
        for i, value in enumerate(raw):
            try:
                state = PwdState.parse(value)
            except ValueError as exc:
                self.fail(f"space.states[{i}]", str(exc))
            if state in states:
                self.fail(f"space.states[{i}]", f"state {state.name} is listed twice")
            states.append(state)
        missing = [s.name for s in CANONICAL if s not in states]
        if missing:
            self.fail("space.states", f"must list all 18 PwD states; missing {', '.join(missing)}")
        try:
            initial = states.index(PwdState.parse(self.string(space, "initial", "space.initial")))
        except ValueError as exc:
            self.fail("space.initial", str(exc))

        raw_actions = space.get("actions")
        if not isinstance(raw_actions, list) or not raw_actions:
            self.fail("space.actions", "missing key" if raw_actions is None
                      else "must be a non-empty array of action names")
        forced = self.string(space, "forced_action", "space.forced_action")
        actions: list[str] = []
        for i, a in enumerate(raw_actions):
            if not isinstance(a, str) or not a.isidentifier():
                self.fail(f"space.actions[{i}]", f"{a!r} is not an action name (a word like 'easy')")
            if a in actions or a == forced or a == "other":
                self.fail(f"space.actions[{i}]", f"action name {a!r} is "
                          + ("listed twice" if a in actions else "reserved"))
            actions.append(a)
        if not forced.isidentifier():
            self.fail("space.forced_action", f"{forced!r} is not an action name")
        return tuple(states), initial, tuple(actions), forced

    def transitions(self, section: dict, states, index, actions):
        from .family import FAMILIES  # the families need the space; imported here to stay acyclic

        n = len(states)
        modes = [k for k in ("family", "table", "csv") if k in section]
        if len(modes) != 1:
            self.fail("transitions", "needs exactly one of 'family' (parametric), 'table' "
                      f"(explicit rows) or 'csv' (a long CSV file); found {modes or 'none'}")
        mode = modes[0]
        if mode == "family":
            self.only(section, {"family", "knobs"}, "transitions")
            family_name = self.string(section, "family", "transitions.family")
            if family_name not in FAMILIES:
                self.fail("transitions.family", f"unknown family {family_name!r} "
                          f"(known: {', '.join(FAMILIES)})")
            family = FAMILIES[family_name]
            knob_table = self.table(section, "knobs", "transitions.knobs")
            self.only(knob_table, set(family.KNOBS), "transitions.knobs")
            knobs = {}
            for knob in family.KNOBS:
                if knob not in knob_table:
                    self.fail(f"transitions.knobs.{knob}", "missing knob")
                knobs[knob] = self.number(knob_table[knob], f"transitions.knobs.{knob}")
            if sorted(actions) != sorted(family.ACTIONS):
                self.fail("space.actions", f"family {family_name!r} defines the actions "
                          f"{', '.join(family.ACTIONS)}; the model lists {', '.join(actions)}")
            try:
                tables = family.tables(knobs, states, actions)
            except ValueError as exc:
                self.fail("transitions.knobs", str(exc))
            for a, action in enumerate(actions):
                for s, state in enumerate(states):
                    entry = f"transitions (family {family_name}) {action} {state.name}"
                    if not np.all(np.isfinite(tables[a, s])):
                        self.fail(entry, "the knobs give a non-finite probability")
                    self.check_distribution(tables[a, s], entry)
            return tables, family_name, knobs

        if mode == "table":
            self.only(section, {"table"}, "transitions")
            table = self.table(section, "table", "transitions.table")
            self.only(table, set(actions), "transitions.table")
            tables = np.zeros((len(actions), n, n))
            for a, action in enumerate(actions):
                rows = self.table(table, action, f"transitions.table.{action}")
                self.only(rows, set(index), f"transitions.table.{action}")
                for s, state in enumerate(states):
                    entry = f"transitions.table.{action}.{state.name}"
                    if state.name not in rows:
                        self.fail(entry, "missing row")
                    tables[a, s] = self.probability_row(rows[state.name], n, entry)
            return tables, None, {}

        self.only(section, {"csv"}, "transitions")
        return self.transitions_csv(self.string(section, "csv", "transitions.csv"),
                                    states, index, actions), None, {}

    def transitions_csv(self, relative: str, states, index, actions) -> np.ndarray:
        import csv          # here: most model files have no CSV, and start-up counts
        path = (self.path.parent / relative)
        n = len(states)
        try:
            with path.open(newline="", encoding="utf-8-sig") as handle:   # spreadsheets add a BOM
                lines = list(csv.reader(handle))
        except (OSError, UnicodeDecodeError) as exc:
            self.fail("transitions.csv", f"cannot read {str(path)!r} "
                      f"({getattr(exc, 'strerror', None) or exc})")
        where = f"transitions.csv ({path})"
        if not lines or [c.strip() for c in lines[0]] != ["action", "state", "next_state", "prob"]:
            self.fail(f"{where} line 1", "the header must be action,state,next_state,prob")
        action_index = {a: i for i, a in enumerate(actions)}
        tables = np.zeros((len(actions), n, n))
        seen = np.zeros((len(actions), n, n), dtype=bool)
        for number, line in enumerate(lines[1:], start=2):
            if not line or all(not c.strip() for c in line):
                continue
            entry = f"{where} line {number}"
            if len(line) != 4:
                self.fail(entry, f"has {len(line)} fields, expected 4")
            action, state, nxt, prob = (c.strip() for c in line)
            if action not in action_index:
                self.fail(entry, f"unknown action {action!r}")
            ids = []
            for label in (state, nxt):
                try:
                    ids.append(index[PwdState.parse(label).name])
                except ValueError as exc:
                    self.fail(entry, str(exc))
            try:
                value = float(prob)
            except ValueError:
                self.fail(entry, f"prob {prob!r} is not a number")
            if not math.isfinite(value):
                self.fail(entry, f"prob must be finite, not {prob}")
            a, s, t = action_index[action], ids[0], ids[1]
            if seen[a, s, t]:
                self.fail(entry, f"repeats the entry {action},{states[s].name},{states[t].name}")
            seen[a, s, t] = True
            tables[a, s, t] = value
        for a, action in enumerate(actions):
            for s, state in enumerate(states):
                if not seen[a, s].any():
                    self.fail(f"{where} {action} {state.name}", "missing row (no entries)")
                self.check_distribution(tables[a, s], f"{where} {action} {state.name}")
        return tables

    def choice(self, section: dict, states, index) -> np.ndarray:
        outcomes = [o.name.lower() for o in ChoiceOutcome]

        def outcome_row(table: dict, entry: str) -> np.ndarray:
            self.only(table, set(outcomes), entry)
            for o in outcomes:
                if o not in table:
                    self.fail(f"{entry}.{o}", "missing key")
            row = np.array([self.number(table[o], f"{entry}.{o}") for o in outcomes])
            self.check_distribution(row, entry)
            return row

        if "per_state" in section:
            self.only(section, {"per_state"}, "choice")
            per_state = self.table(section, "per_state", "choice.per_state")
            self.only(per_state, set(index), "choice.per_state")
            rows = []
            for state in states:
                entry = f"choice.per_state.{state.name}"
                rows.append(outcome_row(self.table(per_state, state.name, entry), entry))
            return np.array(rows)
        row = outcome_row(section, "choice")
        return np.tile(row, (len(states), 1))

    def rewards(self, section: dict, actions, forced):
        self.only(section, {"emotion", "confusion", "stop_reward", "default", "relevance"},
                  "rewards")

        def components(key: str, labels: tuple[str, ...]) -> np.ndarray:
            table = self.table(section, key, f"rewards.{key}")
            self.only(table, set(labels), f"rewards.{key}")
            out = []
            for label in labels:
                if label not in table:
                    self.fail(f"rewards.{key}.{label}", "missing key")
                out.append(self.number(table[label], f"rewards.{key}.{label}"))
            return np.array(out)

        emotion = components("emotion", ("Neg", "Neu", "Pos"))
        confusion = components("confusion", ("No", "Yes"))
        if "stop_reward" not in section:
            self.fail("rewards.stop_reward", "missing key")
        stop_reward = self.number(section["stop_reward"], "rewards.stop_reward")
        sets = self.table(section, "relevance", "rewards.relevance")
        if not sets:
            self.fail("rewards.relevance", "defines no reward set")
        everyone = (*actions, forced)
        relevance = {}
        for set_name, per_action in sets.items():
            entry = f"rewards.relevance.{set_name}"
            if not isinstance(per_action, dict):
                self.fail(entry, f"must be a table, not {_kind(per_action)}")
            self.only(per_action, {*everyone, "other"}, entry)
            rows = []
            for action in everyone:
                key = action if action in per_action else "other"
                if key not in per_action:
                    self.fail(f"{entry}.{action}", "missing (and no 'other' entry covers it)")
                table = per_action[key]
                if not isinstance(table, dict):
                    self.fail(f"{entry}.{key}", f"must be a table {{NR, IR, RR}}, not {_kind(table)}")
                self.only(table, {"NR", "IR", "RR"}, f"{entry}.{key}")
                row = []
                for label in ("NR", "IR", "RR"):
                    if label not in table:
                        self.fail(f"{entry}.{key}.{label}", "missing key")
                    row.append(self.number(table[label], f"{entry}.{key}.{label}"))
                rows.append(row)
            relevance[set_name] = np.array(rows)
        default = self.string(section, "default", "rewards.default")
        if default not in relevance:
            self.fail("rewards.default", f"names no reward set (the model has "
                      f"{', '.join(relevance)})")
        return emotion, confusion, relevance, default, stop_reward

    def episode(self, section: dict) -> EpisodeSettings:
        self.only(section, {"max_rounds", "max_triggers", "choice_after", "gamma"}, "episode")
        if "gamma" not in section:
            self.fail("episode.gamma", "missing key")
        gamma = self.number(section["gamma"], "episode.gamma")
        if not 0.0 < gamma <= 1.0:
            self.fail("episode.gamma", f"must lie in (0, 1], not {gamma!r}")
        return EpisodeSettings(
            max_rounds=self.integer(section, "max_rounds", "episode.max_rounds", 1),
            max_triggers=self.integer(section, "max_triggers", "episode.max_triggers", 1),
            choice_after=self.integer(section, "choice_after", "episode.choice_after", 1),
            gamma=gamma)


def _kind(value) -> str:
    return {bool: "a boolean", int: "an integer", float: "a number", str: "a string",
            list: "an array", dict: "a table"}.get(type(value), type(value).__name__)


# ----------------------------------------------------------------------------------------------
# Writing the explicit form

def to_explicit_toml(model: PwdModel) -> str:
    """The model as an explicit-form model file: loads back to identical tables (floats are
    written with ``repr``, which round-trips exactly)."""
    q = _toml_string
    lines = ["# Explicit form of model " + q(model.name) + ", written by `rtplan model explicit`",
             f"# from {model.source}" + (f" (family {model.family})" if model.family else "") + ".",
             "", "[model]", f"name = {q(model.name)}", f"description = {q(model.description)}",
             "", "[space]",
             "states = [" + ", ".join(q(s.name) for s in model.states) + "]",
             f"initial = {q(model.states[model.initial].name)}",
             "actions = [" + ", ".join(q(a) for a in model.actions) + "]",
             f"forced_action = {q(model.forced_action)}", ""]
    for a, action in enumerate(model.actions):
        lines.append(f"[transitions.table.{action}]")
        for s, state in enumerate(model.states):
            lines.append(f"{q(state.name)} = [" + ", ".join(repr(float(p)) for p in
                                                          model.transitions[a, s]) + "]")
        lines.append("")
    outcomes = [o.name.lower() for o in ChoiceOutcome]
    lines.append("[choice.per_state]")
    for s, state in enumerate(model.states):
        lines.append(f"{q(state.name)} = {{" + ", ".join(
            f"{o} = {float(model.choice[s, i])!r}" for i, o in enumerate(outcomes)) + "}")
    lines += ["", "[rewards]",
              "emotion = {" + ", ".join(f"{k} = {float(v)!r}" for k, v in
                                        zip(("Neg", "Neu", "Pos"), model.emotion_reward)) + "}",
              "confusion = {" + ", ".join(f"{k} = {float(v)!r}" for k, v in
                                          zip(("No", "Yes"), model.confusion_reward)) + "}",
              f"stop_reward = {model.stop_reward!r}", f"default = {q(model.default_reward)}", ""]
    for set_name, table in model.relevance_reward.items():
        lines.append(f"[rewards.relevance.{q(set_name)}]")
        for action, row in zip((*model.actions, model.forced_action), table):
            lines.append(f"{action} = {{" + ", ".join(
                f"{k} = {float(v)!r}" for k, v in zip(("NR", "IR", "RR"), row)) + "}")
        lines.append("")
    ep = model.episode
    lines += ["[episode]", f"max_rounds = {ep.max_rounds}", f"max_triggers = {ep.max_triggers}",
              f"choice_after = {ep.choice_after}", f"gamma = {ep.gamma!r}", ""]
    return "\n".join(lines)


def _toml_string(text: str) -> str:
    escaped = text.replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n")
    return f'"{escaped}"'
