"""Reading a model file: find it (:func:`resolve_model`), parse it, validate it section by
section into a :class:`~rtplan.model.pwd_model.PwdModel` (:func:`load_model`).

A model file (``models/*.toml``) has the sections

``[model]``        ``name``, optional ``description``;
``[space]``        ``states`` (the 18 PwD states, by name or index form; this order is the model's
                   state order), ``initial``, ``actions`` (the learnable robot actions) and
                   ``forced_action`` (the choice offered after ``choice_after`` bad moments);
``[transitions]``  see :mod:`rtplan.model.transitions`;
``[choice]``       ``stop``, ``continue``, ``change`` (constant), or ``[choice.per_state]`` with
                   one such inline table per state;
``[rewards]``      ``emotion`` {Neg, Neu, Pos}, ``confusion`` {No, Yes}, ``stop_reward``,
                   ``default`` (a reward-set name) and ``[rewards.relevance.<set>]``: per action
                   (learnable or forced) or ``other``, the inline table {NR, IR, RR};
``[episode]``      ``max_rounds``, ``max_triggers``, ``choice_after``, ``gamma``.

Nothing is filled in or renormalised: every fault is a :class:`~rtplan.mdp.errors.ModelError`
naming the file, the entry and what is wrong.
"""

from __future__ import annotations

from pathlib import Path
from types import MappingProxyType

import numpy as np

from ..mdp.errors import ModelError
from ..mdp.io.text import parse_toml, read_text
from .fields import Fields, kind
from .pwd_model import (
    CHOICE_OUTCOMES,
    CONFUSION_LABELS,
    EMOTION_LABELS,
    RELEVANCE_LABELS,
    EpisodeSettings,
    Posterior,
    PwdModel,
)
from .space import CANONICAL, PwdState
from .transitions import read_transitions

BUNDLED = Path(__file__).resolve().parent / "bundled"


def bundled_models() -> dict[str, Path]:
    """The model files that ship with rtplan (package data), by name."""
    return {p.stem: p for p in sorted(BUNDLED.glob("*.toml"))}


def resolve_model(spec: str | Path) -> Path:
    """The file ``spec`` names: a path, or the name of a bundled model.

    A :class:`~pathlib.Path`, or a string written as a path (it has a folder part, or ends in
    ``.toml``), is that path. A bare name is a model file of that name in the current folder
    if one exists, and the bundled model of that name otherwise (a folder of that name does
    not hide it).

    Raises
    ------
    ModelError
        If the value is empty or names neither.
    """
    if isinstance(spec, Path):          # a Path is a path, whatever it looks like
        return spec
    text = str(spec)
    if not text.strip():
        raise ModelError(repr(text), "", "is empty (give a model file or a bundled model's "
                         "name)")
    path = Path(text)
    written_as_path = path.suffix == ".toml" or len(path.parts) > 1 or text.startswith(".")
    if written_as_path or path.is_file():
        return path
    found = bundled_models()
    if text in found:
        return found[text]
    raise ModelError(text, "", "is neither a model file nor the name of a bundled model "
                     f"(bundled: {', '.join(found) or 'none'})")


def load_model(spec: str | Path = "yuan2021") -> PwdModel:
    """Read and validate a model file.

    Parameters
    ----------
    spec : str or Path
        A path, or the name of a bundled model (:func:`resolve_model`).

    Returns
    -------
    PwdModel

    Raises
    ------
    ModelError
        At the first fault, naming the file, the entry and what is wrong.
    """
    path = resolve_model(spec)
    text = read_text(path)
    hint = ("; it looks like a DRN file, which `rtplan check --drn` reads"
            if text.lstrip().startswith(("@type", "// ")) and "@model" in text else "")
    return read_model(Fields(path), parse_toml(path, text, hint))


def read_model(f: Fields, data: dict) -> PwdModel:
    """The model from the parsed TOML of a whole file."""
    f.only(data, {"model", "space", "transitions", "choice", "rewards", "episode", "posterior"},
           "")
    meta = f.table(data, "model", "model")
    f.only(meta, {"name", "description"}, "model")
    name = f.string(meta, "name", "model.name")
    description = f.string(meta, "description", "model.description", default="")
    states, initial, actions, forced = read_space(f, f.table(data, "space", "space"))
    transitions, family, knobs = read_transitions(
        f, f.table(data, "transitions", "transitions"), states, actions)
    choice = read_choice(f, f.table(data, "choice", "choice"), states)
    rewards = read_rewards(f, f.table(data, "rewards", "rewards"), (*actions, forced))
    episode = read_episode(f, f.table(data, "episode", "episode"))
    posterior = read_posterior(f, f.table(data, "posterior", "posterior"), states, actions) \
        if "posterior" in data else None
    for array in (transitions, choice, rewards["emotion_reward"], rewards["confusion_reward"],
                  *rewards["relevance_reward"].values()):
        array.setflags(write=False)
    return PwdModel(
        name=name, source=str(f.path), description=description,
        states=states, initial=initial, actions=actions, forced_action=forced,
        transitions=transitions, choice=choice, episode=episode, family=family,
        knobs=MappingProxyType(knobs), posterior=posterior, **rewards)


def read_posterior(f: Fields, table: dict, states, actions) -> Posterior:
    """``[posterior]`` (written by ``rtplan fit``): the prior's name and strength, the counts
    of transitions per action and state, and the counts of choice outcomes per state."""
    f.only(table, {"prior", "prior_strength", "counts", "choice_counts"}, "posterior")
    prior = f.string(table, "prior", "posterior.prior")
    strength = f.number(table.get("prior_strength"), "posterior.prior_strength") \
        if "prior_strength" in table else f.fail("posterior.prior_strength", "missing key")
    if strength < 0:
        f.fail("posterior.prior_strength", f"must be at least 0, not {strength}")
    names = [s.name for s in states]
    counts = np.zeros((len(actions), len(states), len(states)))
    by_action = f.table(table, "counts", "posterior.counts")
    f.only(by_action, set(actions), "posterior.counts")
    for a, action in enumerate(actions):
        rows = f.table(by_action, action, f"posterior.counts.{action}")
        f.only(rows, set(names), f"posterior.counts.{action}")
        for s, name in enumerate(names):
            entry = f"posterior.counts.{action}.{name}"
            if name not in rows:
                f.fail(entry, "missing row")
            counts[a, s] = _counts(f, rows[name], len(states), entry)
    choice = np.zeros((len(states), len(CHOICE_OUTCOMES)))
    by_state = f.table(table, "choice_counts", "posterior.choice_counts")
    f.only(by_state, set(names), "posterior.choice_counts")
    for s, name in enumerate(names):
        entry = f"posterior.choice_counts.{name}"
        row = f.table(by_state, name, entry)
        f.only(row, set(CHOICE_OUTCOMES), entry)
        choice[s] = _counts(f, [row.get(o, 0) for o in CHOICE_OUTCOMES], len(CHOICE_OUTCOMES),
                            entry)
    for array in (counts, choice):
        array.setflags(write=False)
    return Posterior(prior=prior, prior_strength=strength, counts=counts, choice_counts=choice)


def _counts(f: Fields, values, size: int, entry: str) -> np.ndarray:
    if not isinstance(values, list) or len(values) != size:
        f.fail(entry, f"must be a list of {size} counts")
    out = np.array([f.number(v, entry) for v in values])
    if (out < 0).any() or (out != np.round(out)).any():
        f.fail(entry, "counts are whole numbers of at least 0")
    return out


def _state(f: Fields, value, entry: str) -> PwdState:
    try:
        return PwdState.parse(value)
    except ValueError as exc:
        f.fail(entry, str(exc))


def read_space(f: Fields, space: dict) -> tuple[tuple[PwdState, ...], int, tuple[str, ...], str]:
    """``[space]``: the states in the model's order, the initial state's index, the learnable
    actions and the forced action."""
    f.only(space, {"states", "initial", "actions", "forced_action"}, "space")
    raw = space.get("states")
    if raw is None:
        f.fail("space.states", "missing key")
    if not isinstance(raw, list):
        f.fail("space.states", f"must be an array of states, not {kind(raw)}")
    states: list[PwdState] = []
    for i, value in enumerate(raw):
        state = _state(f, value, f"space.states[{i}]")
        if state in states:
            f.fail(f"space.states[{i}]", f"state {state.name} is listed twice")
        states.append(state)
    missing = [s.name for s in CANONICAL if s not in states]
    if missing:
        f.fail("space.states", f"must list all 18 PwD states; missing {', '.join(missing)}")
    if "initial" not in space:
        f.fail("space.initial", "missing key")
    initial = states.index(_state(f, space["initial"], "space.initial"))

    raw_actions = space.get("actions")
    if not isinstance(raw_actions, list) or not raw_actions:
        f.fail("space.actions", "missing key" if raw_actions is None
               else "must be a non-empty array of action names")
    forced = f.string(space, "forced_action", "space.forced_action")
    if not forced.isidentifier():
        f.fail("space.forced_action", f"{forced!r} is not an action name")
    actions: list[str] = []
    for i, a in enumerate(raw_actions):
        if not isinstance(a, str) or not a.isidentifier():
            f.fail(f"space.actions[{i}]", f"{a!r} is not an action name (a word like 'easy')")
        if a in actions or a == forced or a == "other":
            f.fail(f"space.actions[{i}]", f"action name {a!r} is "
                   + ("listed twice" if a in actions else "reserved"))
        actions.append(a)
    return tuple(states), initial, tuple(actions), forced


def read_choice(f: Fields, section: dict, states: tuple[PwdState, ...]) -> np.ndarray:
    """``[choice]``: the outcome probabilities (stop, continue, change), shape (18, 3)."""
    def outcome_row(table: dict, entry: str) -> np.ndarray:
        row = f.labelled(table, CHOICE_OUTCOMES, entry)
        f.check_distribution(row, entry)
        return row

    if "per_state" not in section:
        return np.tile(outcome_row(section, "choice"), (len(states), 1))
    f.only(section, {"per_state"}, "choice")
    per_state = f.table(section, "per_state", "choice.per_state")
    f.only(per_state, {s.name for s in states}, "choice.per_state")
    return np.array([outcome_row(f.table(per_state, s.name, f"choice.per_state.{s.name}"),
                                 f"choice.per_state.{s.name}") for s in states])


def read_rewards(f: Fields, section: dict, everyone: tuple[str, ...]) -> dict:
    """``[rewards]``, as the PwdModel fields emotion_reward, confusion_reward,
    relevance_reward, default_reward and stop_reward; ``everyone`` lists every action, the
    forced one last."""
    f.only(section, {"emotion", "confusion", "stop_reward", "default", "relevance"}, "rewards")
    emotion = f.labelled(f.table(section, "emotion", "rewards.emotion"), EMOTION_LABELS,
                         "rewards.emotion")
    confusion = f.labelled(f.table(section, "confusion", "rewards.confusion"),
                           CONFUSION_LABELS, "rewards.confusion")
    stop_reward = f.required_number(section, "stop_reward", "rewards.stop_reward")
    sets = f.table(section, "relevance", "rewards.relevance")
    if not sets:
        f.fail("rewards.relevance", "defines no reward set")
    relevance = {name: _relevance_set(f, per_action, f"rewards.relevance.{name}", everyone)
                 for name, per_action in sets.items()}
    default = f.string(section, "default", "rewards.default")
    if default not in relevance:
        f.fail("rewards.default", f"names no reward set (the model has {', '.join(relevance)})")
    return {"emotion_reward": emotion, "confusion_reward": confusion,
            "relevance_reward": MappingProxyType(relevance), "default_reward": default,
            "stop_reward": stop_reward}


def _relevance_set(f: Fields, per_action, entry: str, everyone: tuple[str, ...]) -> np.ndarray:
    """One reward set: the (NR, IR, RR) components of every action, shape (len(everyone), 3)."""
    if not isinstance(per_action, dict):
        f.fail(entry, f"must be a table, not {kind(per_action)}")
    f.only(per_action, {*everyone, "other"}, entry)
    rows = []
    for action in everyone:
        key = action if action in per_action else "other"
        if key not in per_action:
            f.fail(f"{entry}.{action}", "missing (and no 'other' entry covers it)")
        table = per_action[key]
        if not isinstance(table, dict):
            f.fail(f"{entry}.{key}", f"must be a table {{NR, IR, RR}}, not {kind(table)}")
        rows.append(f.labelled(table, RELEVANCE_LABELS, f"{entry}.{key}"))
    return np.array(rows)


def read_episode(f: Fields, section: dict) -> EpisodeSettings:
    """``[episode]``."""
    f.only(section, {"max_rounds", "max_triggers", "choice_after", "gamma"}, "episode")
    gamma = f.required_number(section, "gamma", "episode.gamma")
    if not 0.0 < gamma <= 1.0:
        f.fail("episode.gamma", f"must lie in (0, 1], not {gamma!r}")
    return EpisodeSettings(
        max_rounds=f.integer(section, "max_rounds", "episode.max_rounds", 1),
        max_triggers=f.integer(section, "max_triggers", "episode.max_triggers", 1),
        choice_after=f.integer(section, "choice_after", "episode.choice_after", 1),
        gamma=gamma)
