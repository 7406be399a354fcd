"""Reading a model file: find it (:func:`resolve_model`), parse it, validate it section by
section into a :class:`~rtplan.model.pwd_model.PwdModel` (:func:`load_model`).

A model file (``models/*.toml``) has the sections

``[model]``        ``name``, optional ``description``;
``[space]``        the factors and states, the initial state, the state after a change of
                   trigger, the learnable actions and the forced action (:mod:`.shape`);
``[rules]``        the bad and good moments, other named conditions and the clinician rule
                   (:mod:`.shape`, :mod:`.rules`);
``[transitions]``  see :mod:`rtplan.model.transitions`;
``[choice]``       ``stop``, ``continue``, ``change`` (constant), or ``[choice.per_state]`` with
                   one such inline table per state;
``[rewards]``      the reward terms and sets (:mod:`rtplan.model.rewards`);
``[episode]``      ``max_rounds``, ``max_triggers``, ``choice_after``, ``gamma``;
``[perception]``   optional: how the robot perceives the PwD (:mod:`.perception`).

Nothing is filled in or renormalised: every fault is a :class:`~rtplan.mdp.errors.ModelError`
naming the file, the entry and what is wrong.
"""

from __future__ import annotations

from pathlib import Path
from types import MappingProxyType

import numpy as np

from ..mdp.errors import ModelError
from ..mdp.io.text import parse_toml, read_text
from .fields import Fields
from .kind_reader import kind_rewards, read_kinds
from .kinds import OPENING_PREFIX, Kinds
from .perception import read_perception
from .pwd_model import CHOICE_OUTCOMES, EpisodeSettings, Posterior, PwdModel
from .rewards import read_rewards
from .shape import read_rules, read_space
from .space import NAME, Space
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
    f.only(data, {"model", "space", "rules", "transitions", "kinds", "choice", "rewards",
                  "episode", "posterior", "perception"}, "")
    meta = f.table(data, "model", "model")
    f.only(meta, {"name", "description"}, "model")
    name = f.string(meta, "name", "model.name")
    description = f.string(meta, "description", "model.description", default="")
    shape = read_space(f, f.table(data, "space", "space"))
    space, actions = shape["space"], shape["actions"]
    kinds: Kinds | None = None
    extra: dict[str, dict] = {}
    if "kinds" in data:
        if "transitions" in data:
            f.fail("transitions", "a model with [kinds] gives each kind its own transitions "
                   "([kinds.<kind>.transitions]), not [transitions]")
        kinds, space, transitions, extra = read_kinds(
            f, f.table(data, "kinds", "kinds"), space, actions, shape["change_to"])
        clash = [a for a in (*actions, shape["forced_action"]) if a.startswith(OPENING_PREFIX)]
        if kinds.opening is not None and clash:
            f.fail("space.actions", f"action {clash[0]!r}: names starting {OPENING_PREFIX!r} "
                   "are the choices of the session's opening (kinds.first = "
                   f"\"{kinds.opening}\")")
        S = kinds.base.n_states
        shape.update(space=space, initial=kinds.first * S + shape["initial"],
                     change_to=int(kinds.change_to[kinds.first]))
        family, knobs = None, dict[str, float]()
    rules = read_rules(f, f.table(data, "rules", "rules") if "rules" in data else None,
                       space, actions, shape.pop("paper_defaults"))
    if kinds is None:
        transitions, family, knobs = read_transitions(
            f, f.table(data, "transitions", "transitions"), space, actions)
    choice = read_choice(f, f.table(data, "choice", "choice"), space)
    everyone = (*actions, shape["forced_action"])
    rewards = read_rewards(f, f.table(data, "rewards", "rewards"), space, everyone)
    if kinds is not None and extra:
        terms = rewards["reward_terms"]
        added = kind_rewards(f, extra, kinds, space, everyone, terms.sets)
        rewards["reward_terms"] = terms.replaced(tables={
            name: terms.tables[name] + added[name] if name in terms.tables else added[name]
            for name in terms.sets})
    _check_structure_names(f, rewards["reward_terms"], rules["good_measure"])
    episode = read_episode(f, f.table(data, "episode", "episode"))
    if kinds is not None and kinds.robot_chooses and episode.max_triggers < 2:
        f.fail("kinds.next", "the robot chooses the next kind, but the episode never changes "
               f"trigger (episode.max_triggers = {episode.max_triggers})")
    posterior = read_posterior(f, f.table(data, "posterior", "posterior"), space, actions) \
        if "posterior" in data else None
    perception = read_perception(f, f.table(data, "perception", "perception"),
                                 kinds.base if kinds is not None else space) \
        if "perception" in data else None
    for array in (transitions, choice):
        array.setflags(write=False)
    return PwdModel(
        name=name, source=str(f.path), description=description, transitions=transitions,
        choice=choice, episode=episode, family=family, knobs=MappingProxyType(knobs),
        posterior=posterior, kinds=kinds, perception=perception, **shape, **rules, **rewards)


def _check_structure_names(f: Fields, terms, good_measure: str) -> None:
    """Reward sets and components become reward structures of one namespace, beside the
    measures ``rounds``, ``bad`` and the good-moment count."""
    seen = {"rounds": "a measure", "bad": "a measure", good_measure: "a measure"}
    for name in terms.sets:
        if not NAME.match(name):
            f.fail("rewards", f"the reward set name {name!r} is not a word of letters, digits "
                   "and _ starting with a letter (it names a reward structure in PRISM and "
                   "Storm properties)")
    for name in (*terms.sets, *terms.component_names()):
        if name in seen:
            f.fail("rewards", f"the reward structure name {name!r} is taken twice (by "
                   f"{seen[name]}); rename a reward set")
        seen[name] = "a reward set or component"


def read_posterior(f: Fields, table: dict, space: Space, actions) -> Posterior:
    """``[posterior]`` (written by ``rtplan fit``): the prior's name and strength, the counts
    of transitions per action and state, and the counts of choice outcomes per state."""
    f.only(table, {"prior", "prior_strength", "counts", "choice_counts"}, "posterior")
    prior = f.string(table, "prior", "posterior.prior")
    strength = f.number(table.get("prior_strength"), "posterior.prior_strength") \
        if "prior_strength" in table else f.fail("posterior.prior_strength", "missing key")
    if strength < 0:
        f.fail("posterior.prior_strength", f"must be at least 0, not {strength}")
    names = space.names
    counts = np.zeros((len(actions), len(names), len(names)))
    by_action = f.table(table, "counts", "posterior.counts")
    f.only(by_action, set(actions), "posterior.counts")
    for a, action in enumerate(actions):
        rows = f.table(by_action, action, f"posterior.counts.{action}")
        f.only(rows, set(names), f"posterior.counts.{action}")
        for s, name in enumerate(names):
            entry = f"posterior.counts.{action}.{name}"
            if name not in rows:
                f.fail(entry, "missing row")
            counts[a, s] = _counts(f, rows[name], len(names), entry)
    choice = np.zeros((len(names), len(CHOICE_OUTCOMES)))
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


def read_choice(f: Fields, section: dict, space: Space) -> np.ndarray:
    """``[choice]``: the outcome probabilities (stop, continue, change), shape (S, 3)."""
    states = space.states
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
