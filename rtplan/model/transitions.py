"""The ``[transitions]`` section of a model file, in its three forms.

* ``family`` + ``[transitions.knobs]``: a parametric family (:mod:`rtplan.model.family`);
* ``[transitions.table.<action>]``: one row of S probabilities per state, in ``space.states``
  order;
* ``csv``: a long CSV file ``action,state,next_state,prob`` (relative to the model file;
  absent pairs are 0).
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np

from .family import FAMILIES
from .fields import Fields
from .space import Space

Tables = tuple[np.ndarray, str | None, dict[str, float]]   # P[a, s, s'], family, knobs


def read_transitions(f: Fields, section: dict, space: Space,
                     actions: tuple[str, ...], at: str = "transitions") -> Tables:
    """The tables ``P[a, s, s']``, and the family and knobs they come from (if any); ``at``
    is the section's entry in the file (``transitions``, or a trigger kind's)."""
    modes = [k for k in ("family", "table", "csv") if k in section]
    if len(modes) != 1:
        f.fail(at, "needs exactly one of 'family' (parametric), 'table' "
               f"(explicit rows) or 'csv' (a long CSV file); found {modes or 'none'}")
    if modes[0] == "family":
        return _family(f, section, space, actions, at)
    if modes[0] == "table":
        return _table(f, section, space.states, actions, at), None, {}
    f.only(section, {"csv"}, at)
    return _csv(f, f.string(section, "csv", f"{at}.csv"), space, actions, at), None, {}


def _family(f: Fields, section: dict, space: Space, actions, at: str) -> Tables:
    f.only(section, {"family", "knobs"}, at)
    name = f.string(section, "family", f"{at}.family")
    if name not in FAMILIES:
        f.fail(f"{at}.family", f"unknown family {name!r} (known: {', '.join(FAMILIES)})")
    family = FAMILIES[name]
    table = f.table(section, "knobs", f"{at}.knobs")
    f.only(table, set(family.KNOBS), f"{at}.knobs")
    knobs = {}
    for knob in family.KNOBS:
        if knob in table:
            knobs[knob] = f.number(table[knob], f"{at}.knobs.{knob}")
        elif knob in family.DEFAULTS:       # documented in the family: its earlier form
            knobs[knob] = family.DEFAULTS[knob]
        else:
            f.fail(f"{at}.knobs.{knob}", "missing knob")
    if sorted(actions) != sorted(family.ACTIONS):
        f.fail("space.actions", f"family {name!r} defines the actions "
               f"{', '.join(family.ACTIONS)}; the model lists {', '.join(actions)}")
    if not space.is_paper:
        f.fail(f"{at}.family", f"family {name!r} is defined on the paper's space "
               "(relevance x emotion x confusion, all 18 states); give explicit or CSV "
               "transitions for another space")
    try:
        tables = family.tables(knobs, space, actions)
    except ValueError as exc:
        f.fail(f"{at}.knobs", str(exc))
    for a, action in enumerate(actions):
        for s, state in enumerate(space.states):
            entry = f"{at} (family {name}) {action} {state.name}"
            if not np.all(np.isfinite(tables[a, s])):
                f.fail(entry, "the knobs give a non-finite probability")
            f.check_distribution(tables[a, s], entry)
    return tables, name, knobs


def _table(f: Fields, section: dict, states, actions, at: str) -> np.ndarray:
    f.only(section, {"table"}, at)
    table = f.table(section, "table", f"{at}.table")
    f.only(table, set(actions), f"{at}.table")
    n = len(states)
    tables = np.zeros((len(actions), n, n))
    for a, action in enumerate(actions):
        rows = f.table(table, action, f"{at}.table.{action}")
        f.only(rows, {s.name for s in states}, f"{at}.table.{action}")
        for s, state in enumerate(states):
            entry = f"{at}.table.{action}.{state.name}"
            if state.name not in rows:
                f.fail(entry, "missing row")
            tables[a, s] = f.probability_row(rows[state.name], n, entry)
    return tables


def _csv(f: Fields, relative: str, space: Space, actions, at: str) -> np.ndarray:
    path, lines = f.csv_lines(relative, f"{at}.csv")
    where = f"{at}.csv ({path})"
    if not lines or [c.strip() for c in lines[0]] != ["action", "state", "next_state", "prob"]:
        f.fail(f"{where} line 1", "the header must be action,state,next_state,prob")
    states = space.states
    action_index = {a: i for i, a in enumerate(actions)}
    n = len(states)
    tables = np.zeros((len(actions), n, n))
    seen = np.zeros(tables.shape, dtype=bool)
    for number, line in enumerate(lines[1:], start=2):
        if not line or all(not c.strip() for c in line):
            continue
        entry = f"{where} line {number}"
        a, s, t, value = _csv_entry(f, line, entry, action_index, space)
        if seen[a, s, t]:
            f.fail(entry, f"repeats the entry {actions[a]},{states[s].name},{states[t].name}")
        seen[a, s, t] = True
        tables[a, s, t] = value
    for a, action in enumerate(actions):
        for s, state in enumerate(states):
            if not seen[a, s].any():
                f.fail(f"{where} {action} {state.name}", "missing row (no entries)")
            f.check_distribution(tables[a, s], f"{where} {action} {state.name}")
    return tables


def _csv_entry(f: Fields, line: list[str], entry: str, action_index: Mapping[str, int],
               space: Space) -> tuple[int, int, int, float]:
    """(action, state, next state, probability) of one CSV line."""
    if len(line) != 4:
        f.fail(entry, f"has {len(line)} fields, expected 4")
    action, state, nxt, prob = (c.strip() for c in line)
    if action not in action_index:
        f.fail(entry, f"unknown action {action!r}")
    ids = []
    for label in (state, nxt):
        try:
            ids.append(space.index(label))
        except ValueError as exc:
            f.fail(entry, str(exc))
    try:
        value = float(prob)
    except ValueError:
        f.fail(entry, f"prob {prob!r} is not a number")
    if not math.isfinite(value):
        f.fail(entry, f"prob must be finite, not {prob}")
    return action_index[action], ids[0], ids[1], value
