"""The reward of a round: a sum of terms over the next state's factor levels, per reward set.

``R[a, s'] = sum_f level_f[s'_f] + sum_g set.action_g[a, s'_g] + set.table[a, s']``:

* a per-level term of a factor f (the paper's emotion and confusion components) is the same in
  every reward set;
* a per-action term of a factor g (the paper's relevance component) gives each action its own
  reward per level, in one reward set;
* an explicit table ``R(a, s')`` of a reward set, from the model file or a CSV file.

The terms are added in that order (per-level terms in the file's order, then per-action, then
the table), which keeps the paper's sum ``emotion + confusion + relevance`` bit for bit.

In a model file (``[rewards]``)::

    stop_reward = 0.0
    default = "R1"                                   # the set used when none is named
    emotion = {Neg = -3.0, Neu = 1.0, Pos = 2.0}     # per-level: a factor = {level = number}
    [rewards.relevance.R1]                           # per-action: [rewards.<factor>.<set>]
    moderate = {NR = -2.0, IR = 0.75, RR = 2.0}      # an action (or the forced one) ...
    other = {NR = -2.0, IR = 0.3, RR = 0.75}         # ... or every action not listed
    [rewards.engagement]                             # both for one factor: the levels in
    Low = -2.0                                       # its table (TOML cannot extend an
    Mid = 1.0                                        # inline table), its sets below it
    High = 3.0
    [rewards.engagement.standard]
    other = {Low = 0.0, Mid = 0.0, High = 0.5}
    [rewards.table.R3]                               # explicit: an action or other = one
    other = [0.0, 1.0, ...]                          # number per state, in state order
    [rewards.table]
    R4 = "r4.csv"                                    # or a CSV file action,next_state,reward

The reward sets are the sets these tables name (one set ``reward`` when none does).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType

import numpy as np

from .fields import Fields, kind
from .space import Space

RESERVED = ("stop_reward", "default", "table")
ONLY_SET = "reward"


@dataclass(frozen=True, eq=False)
class RewardTerms:
    """The terms of every reward set (see the module docstring); arrays are read-only.

    Attributes
    ----------
    per_level : mapping factor -> ndarray, shape (n_levels,)
    per_action : mapping set -> (mapping factor -> ndarray, shape (n_actions + 1, n_levels))
        The forced action last.
    tables : mapping set -> ndarray, shape (n_actions + 1, S)
    sets : tuple of str
        The reward sets, in the file's order.
    """

    per_level: Mapping[str, np.ndarray]
    per_action: Mapping[str, Mapping[str, np.ndarray]]
    tables: Mapping[str, np.ndarray]
    sets: tuple[str, ...]

    def components(self, space: Space, reward_set: str, n_rows: int) -> dict[str, np.ndarray]:
        """Each term of ``reward_set`` as an (n_actions + 1, S) table, by component name:
        the factor for a per-level term, ``<set>_<factor>`` per action, ``<set>_table``."""
        levels = space.levels
        out: dict[str, np.ndarray] = {}
        for factor, values in self.per_level.items():
            out[factor] = np.broadcast_to(values[levels[:, space.factor(factor)]],
                                          (n_rows, space.n_states))
        for factor, values in self.per_action.get(reward_set, {}).items():
            out[f"{reward_set}_{factor}"] = values[:, levels[:, space.factor(factor)]]
        if reward_set in self.tables:
            out[f"{reward_set}_table"] = self.tables[reward_set]
        return out

    def table(self, space: Space, reward_set: str, n_rows: int) -> np.ndarray:
        """``R[a, s']`` of ``reward_set``, shape (n_actions + 1, S): the sum of its terms."""
        total = np.zeros((n_rows, space.n_states))
        for term in self.components(space, reward_set, n_rows).values():
            total = total + term
        return total

    def component_names(self) -> list[str]:
        """Every component name of every set."""
        names = list(self.per_level)
        for reward_set in self.sets:
            names += [f"{reward_set}_{f}" for f in self.per_action.get(reward_set, {})]
            names += [f"{reward_set}_table"] if reward_set in self.tables else []
        return names

    def replaced(self, per_level=None, per_action=None, tables=None) -> RewardTerms:
        """These terms with some replaced (read-only again)."""
        def frozen(mapping):
            for value in mapping.values():
                if isinstance(value, np.ndarray):
                    value.setflags(write=False)
            return MappingProxyType(dict(mapping))
        return RewardTerms(
            per_level=frozen(per_level) if per_level is not None else self.per_level,
            per_action=MappingProxyType({s: frozen(t) for s, t in per_action.items()})
            if per_action is not None else self.per_action,
            tables=frozen(tables) if tables is not None else self.tables, sets=self.sets)


def read_rewards(f: Fields, section: dict, space: Space, everyone: tuple[str, ...]) -> dict:
    """``[rewards]``: the PwdModel fields ``reward_terms``, ``default_reward`` and
    ``stop_reward``; ``everyone`` lists every action, the forced one last."""
    f.only(section, {*RESERVED, *(x.name for x in space.factors)}, "rewards")
    terms = read_terms(f, {k: v for k, v in section.items() if k not in ("stop_reward",
                                                                        "default")},
                       space, everyone, "rewards")
    sets = terms.sets
    stop_reward = f.required_number(section, "stop_reward", "rewards.stop_reward")
    if "default" in section or len(sets) > 1:
        default = f.string(section, "default", "rewards.default")
        if default not in sets:
            f.fail("rewards.default", f"names no reward set (the model has {', '.join(sets)})")
    else:
        default = sets[0]
    return {"reward_terms": terms, "default_reward": default, "stop_reward": stop_reward}


def read_terms(f: Fields, section: dict, space: Space, everyone: tuple[str, ...],
               at: str) -> RewardTerms:
    """The reward terms of a section (``[rewards]`` less its stop reward and default, or a
    trigger kind's own); ``at`` is its entry in the file."""
    factors = {x.name: x for x in space.factors}
    f.only(section, {"table", *factors}, at)
    per_level: dict[str, np.ndarray] = {}
    per_action: dict[str, dict[str, np.ndarray]] = {}
    for name, value in section.items():
        if name == "table":
            continue
        entry = f"{at}.{name}"
        if not isinstance(value, dict) or not value:
            f.fail(entry, f"must be a table {{level = number}} or of reward sets, not "
                   f"{kind(value) if value != {} else 'an empty table'}")
        levels = factors[name].levels
        numbers = {k: v for k, v in value.items() if not isinstance(v, dict)}
        if numbers:
            unknown = sorted(set(numbers) - set(levels))
            if unknown:
                f.fail(f"{entry}.{unknown[0]}", f"factor {name!r} has no level {unknown[0]!r} "
                       f"(it has {', '.join(levels)}; a reward set is a table)")
            per_level[name] = f.labelled(numbers, levels, entry)
        for set_name, by_action in value.items():
            if set_name in numbers:
                continue
            where = f"{entry}.{set_name}"
            per_action.setdefault(set_name, {})[name] = _per_action(
                f, by_action, where, everyone,
                lambda table, e, levels=levels: f.labelled(table, levels, e))
    tables = {}
    for set_name, value in f.table(section, "table", f"{at}.table", required=False).items():
        where = f"{at}.table.{set_name}"
        if isinstance(value, str):
            tables[set_name] = _csv(f, value, where, space, everyone)
        else:
            tables[set_name] = _per_action(f, value, where, everyone,
                                           lambda row, e: _row(f, row, space, e))
    sets = tuple(dict.fromkeys([*per_action, *tables])) or (ONLY_SET,)
    terms = RewardTerms(per_level=MappingProxyType(per_level),
                        per_action=MappingProxyType({s: MappingProxyType(t)
                                                     for s, t in per_action.items()}),
                        tables=MappingProxyType(tables), sets=sets)
    for array in [*per_level.values(), *tables.values(),
                  *(a for t in per_action.values() for a in t.values())]:
        array.setflags(write=False)
    return terms


def _per_action(f: Fields, by_action, entry: str, everyone: tuple[str, ...], read) -> np.ndarray:
    """One row per action (``other`` covers the actions not named), read by ``read``."""
    if not isinstance(by_action, dict):
        f.fail(entry, f"must be a table of actions, not {kind(by_action)}")
    f.only(by_action, {*everyone, "other"}, entry)
    rows = []
    for action in everyone:
        key = action if action in by_action else "other"
        if key not in by_action:
            f.fail(f"{entry}.{action}", "missing (and no 'other' entry covers it)")
        value = by_action[key]
        rows.append(read(value, f"{entry}.{key}"))
    return np.array(rows)


def _row(f: Fields, values, space: Space, entry: str) -> np.ndarray:
    if not isinstance(values, list):
        f.fail(entry, f"must be an array of {space.n_states} numbers (one per state, in "
               f"space order), not {kind(values)}")
    if len(values) != space.n_states:
        f.fail(entry, f"has {len(values)} numbers, expected {space.n_states} (one per state)")
    return np.array([f.number(v, f"{entry}[{i}]") for i, v in enumerate(values)])


def _csv(f: Fields, name: str, entry: str, space: Space, everyone: tuple[str, ...]) -> np.ndarray:
    """An explicit table from ``action,next_state,reward`` lines (relative to the model file;
    an absent pair is 0, a repeated one a fault)."""
    path, rows = f.csv_lines(name, entry)
    where = f"{entry} ({path})"
    if not rows or [c.strip() for c in rows[0]] != ["action", "next_state", "reward"]:
        f.fail(f"{where} line 1", "the header must be action,next_state,reward")
    table = np.zeros((len(everyone), space.n_states))
    seen = np.zeros(table.shape, dtype=bool)
    for number, line in enumerate(rows[1:], start=2):
        if not line or all(not c.strip() for c in line):
            continue
        at = f"{where} line {number}"
        if len(line) != 3:
            f.fail(at, f"has {len(line)} fields, expected 3")
        action, state, value = (c.strip() for c in line)
        if action not in everyone:
            f.fail(at, f"unknown action {action!r}")
        try:
            s = space.index(state)
        except ValueError as exc:
            f.fail(at, str(exc))
        try:
            reward = float(value)
        except ValueError:
            f.fail(at, f"reward {value!r} is not a number")
        if not np.isfinite(reward):
            f.fail(at, f"reward must be finite, not {value}")
        a = everyone.index(action)
        if seen[a, s]:
            f.fail(at, f"repeats the entry {action},{state}")
        seen[a, s] = True
        table[a, s] = reward
    return table
