"""The shape of a model: the ``[space]`` and ``[rules]`` sections of a model file.

``[space]``::

    factors = {engagement = ["Low", "Mid", "High"], fatigue = ["Rested", "Tired"]}
    states = ["Low-Rested", ...]   # optional: a subset of the product, in the model's order
    initial = "Mid-Rested"
    change_to = "Mid-Rested"       # optional (default: initial): the state after a change
    actions = ["ask", "praise", "rest"]
    forced_action = "choice"

``factors`` maps each factor to its ordered levels (lowest first), in the file's order; the
states are their product (first factor slowest) unless ``states`` lists a subset. Without
``factors`` the space is the paper's (relevance x emotion x confusion), ``states`` must list its
18 states (by name or index form) and, without ``[rules]``, the paper's rules apply: a bad
moment is negative emotion or confusion, a change of trigger restarts at NR-Neu-No, and the
clinician rule is "comfort if Neg, repeat if confused, else easy".

``[rules]`` (:mod:`rtplan.model.rules`)::

    bad = "engagement = Low or fatigue = Tired"   # required: a bad moment
    good = "engagement = High"                    # required: counted after each action
    tired = "fatigue = Tired"                     # any other named condition: a label
    clinician = [{when = "fatigue = Tired", do = "rest"}, {do = "ask"}]   # optional
"""

from __future__ import annotations

from types import MappingProxyType

import numpy as np

from .fields import Fields, kind
from .rewards import RESERVED as REWARD_KEYS
from .rules import KEYWORDS, RuleError, condition_mask, decide
from .space import (
    LEVEL,
    NAME,
    PAPER_CHANGE_TO,
    PAPER_CLINICIAN,
    PAPER_FACTORS,
    PAPER_RULES,
    Factor,
    Space,
)

MAX_FACTORS = 8
MAX_STATES = 5000
BUILT_IN_LABELS = ("init", "stopped", "ended", "deadlock", "forced", "reachable", "opening")
DECISIONS = ("clinician",)


def read_space(f: Fields, space: dict) -> dict:
    """``[space]``: the PwdModel fields ``space``, ``initial``, ``actions``,
    ``forced_action`` and ``change_to``, and whether the file uses the paper's implicit
    space (``paper_defaults``)."""
    f.only(space, {"factors", "states", "initial", "change_to", "actions", "forced_action"},
           "space")
    paper = "factors" not in space
    factors = PAPER_FACTORS if paper else _factors(f, space["factors"])
    product = Space.product(factors)
    if len(product.states) > MAX_STATES:
        f.fail("space.factors", f"makes {len(product.states)} states; rtplan takes at most "
               f"{MAX_STATES}")
    raw = space.get("states")
    if raw is None:
        if paper:
            f.fail("space.states", "missing key (or give space.factors)")
        chosen = product
    else:
        if not isinstance(raw, list) or not raw:
            f.fail("space.states", f"must be a non-empty array of states, not {kind(raw)}")
        order: list[int] = []
        for i, value in enumerate(raw):
            s = _state(f, product, value, f"space.states[{i}]")
            if s in order:
                f.fail(f"space.states[{i}]", f"state {product.names[s]} is listed twice")
            order.append(s)
        if paper and len(order) != 18:
            missing = [n for i, n in enumerate(product.names) if i not in order]
            f.fail("space.states", f"must list all 18 PwD states; missing {', '.join(missing)}")
        chosen = Space(factors, tuple(product.states[s] for s in order))
    if "initial" not in space:
        f.fail("space.initial", "missing key")
    initial = _state(f, chosen, space["initial"], "space.initial")
    change_to = _state(f, chosen, space["change_to"], "space.change_to") \
        if "change_to" in space else chosen.index(PAPER_CHANGE_TO) if paper else initial
    actions, forced = _actions(f, space)
    return {"space": chosen, "initial": initial, "change_to": change_to, "actions": actions,
            "forced_action": forced, "paper_defaults": paper}


def read_rules(f: Fields, section: dict | None, space: Space, actions: tuple[str, ...],
               paper_defaults: bool) -> dict:
    """``[rules]``: the PwdModel fields ``rules``, ``good_rule``, ``good_measure`` and
    ``clinician``. Without the section, a file in the paper's implicit space gets the paper's
    rules."""
    if section is None:
        if not paper_defaults:
            f.fail("rules", "missing section (a model with space.factors states its bad "
                   "moments: [rules] bad = \"...\" and good = \"...\")")
        paper = {name: condition_mask(text, space) for name, text in PAPER_RULES.items()}
        clinician = decide(list(PAPER_CLINICIAN), space, actions) \
            if {"comfort", "repeat", "easy"} <= set(actions) else None
        return _frozen(paper, "relevant", "rr", clinician)
    labels = set(space.level_labels())
    factors = {x.name for x in space.factors}
    rules: dict[str, np.ndarray] = {}
    for name, value in section.items():
        entry = f"rules.{name}"
        if name in DECISIONS:
            continue
        if not NAME.match(name) or name in KEYWORDS or name in factors \
                or name in BUILT_IN_LABELS or name in labels:
            f.fail(entry, f"{name!r} cannot name a rule (a rule name is a word that is not a "
                   "keyword, a factor, a <factor>_<level> label or one of "
                   f"{', '.join(BUILT_IN_LABELS)})")
        rules[name] = _condition(f, value, entry, space, rules)
    for required in ("bad", "good"):
        if required not in rules:
            f.fail(f"rules.{required}", "missing key (a condition: "
                   + ("which states are bad moments)" if required == "bad"
                      else "which states count as good moments)"))
    clinician = None
    if "clinician" in section:
        try:
            clinician = decide(section["clinician"], space, actions, rules)
        except RuleError as exc:
            f.fail("rules.clinician", str(exc))
    return _frozen(rules, "good", "good", clinician)


def _frozen(rules: dict, good_rule: str, good_measure: str, clinician) -> dict:
    for array in (*rules.values(), *([clinician] if clinician is not None else [])):
        array.setflags(write=False)
    return {"rules": MappingProxyType(rules), "good_rule": good_rule,
            "good_measure": good_measure, "clinician": clinician}


def _condition(f: Fields, value, entry: str, space: Space, named) -> np.ndarray:
    try:
        return condition_mask(value, space, named)
    except RuleError as exc:
        f.fail(entry, str(exc))


def _factors(f: Fields, table) -> tuple[Factor, ...]:
    if not isinstance(table, dict) or not table:
        f.fail("space.factors", "must be a table of factors {name = [levels, ...]}, not "
               + (kind(table) if table != {} else "an empty table"))
    if len(table) > MAX_FACTORS:
        f.fail("space.factors", f"has {len(table)} factors; rtplan takes at most {MAX_FACTORS}")
    factors = []
    for name, levels in table.items():
        entry = f"space.factors.{name}"
        if not NAME.match(name) or name in KEYWORDS or name in REWARD_KEYS:
            f.fail(entry, f"{name!r} cannot name a factor (a word of letters, digits and _, "
                   "starting with a letter, not a keyword or one of "
                   f"{', '.join(REWARD_KEYS)}; a '-' would make state names ambiguous)")
        if not isinstance(levels, list) or not levels:
            f.fail(entry, "must be a non-empty array of level names" if isinstance(levels, list)
                   else f"must be an array of level names, not {kind(levels)}")
        for i, level in enumerate(levels):
            if not isinstance(level, str) or not LEVEL.match(level):
                f.fail(f"{entry}[{i}]", f"{level!r} cannot name a level (letters, digits and _; "
                       "a '-' would make state names ambiguous)")
            if level in levels[:i]:
                f.fail(f"{entry}[{i}]", f"level {level!r} is listed twice")
        factors.append(Factor(name, tuple(levels)))
    seen: dict[str, str] = {}
    for factor in factors:
        for level in factor.levels:
            label = f"{factor.name}_{level}"
            if label in seen:
                f.fail(f"space.factors.{factor.name}", f"its level {level!r} makes the label "
                       f"{label!r}, as {seen[label]} does (rename one)")
            seen[label] = f"{factor.name} = {level}"
    return tuple(factors)


def _state(f: Fields, space: Space, value, entry: str) -> int:
    try:
        return space.index(value)
    except ValueError as exc:
        f.fail(entry, str(exc))


def _actions(f: Fields, space: dict) -> tuple[tuple[str, ...], str]:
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
    return tuple(actions), forced

