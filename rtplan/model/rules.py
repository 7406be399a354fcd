r"""The rule language: sets of PwD states written over factor levels, and rules from such sets
to actions.

A *condition* names a set of states::

    condition := either ("or" either)*
    either    := negated ("and" negated)*
    negated   := "not" negated | "(" condition ")" | atom
    atom      := FACTOR ("=" | "!=" | "<" | "<=" | ">" | ">=") LEVEL
               | FACTOR "in" "{" LEVEL ("," LEVEL)* "}"
               | "{" STATE ("," STATE)* "}" | RULE | "true" | "false"

``FACTOR`` and ``LEVEL`` are the model's own names, ``STATE`` a state's name (``NR-Neu-No``;
it may leave out trailing factors: in a model with trigger kinds, every kind of that state),
``RULE`` the name of a condition defined before it (``bad``). A factor's levels are ordered
(lowest first, as the model lists them), so ``emotion >= Neu`` is ``emotion in {Neu, Pos}``.
In a model file a condition is a string (``"emotion = Neg or confusion = Yes"``) or an array
of state names.

A *decision* picks one action per state: an ordered list of ``{when = condition, do =
action}``, the first that holds wins, and a last entry ``{do = action}`` without ``when``
covers the rest. Every state must be covered.

Faults raise :class:`RuleError`, which carries the column (1-based) where the text goes wrong.
"""

from __future__ import annotations

import re
from collections.abc import Mapping

import numpy as np

from .space import Factored

_TOKEN = re.compile(r"\s*(?:(!=|<=|>=|[<>=(){},])|([A-Za-z0-9_]+(?:-[A-Za-z0-9_]+)*))")
KEYWORDS = ("and", "or", "not", "in", "true", "false")
_ORDER = {"<": np.less, "<=": np.less_equal, ">": np.greater, ">=": np.greater_equal}
_TESTS = ("=", "!=", "in", *_ORDER)


class RuleError(ValueError):
    """A fault in a condition or a decision, at ``column`` (1-based; 0 for the whole)."""

    def __init__(self, column: int, fault: str):
        super().__init__(f"column {column}: {fault}" if column else fault)
        self.column = column
        self.fault = fault


def condition_mask(rule, space: Factored, named: Mapping[str, np.ndarray] | None = None
                   ) -> np.ndarray:
    """The states where ``rule`` holds, a boolean array over ``space``'s states.

    Parameters
    ----------
    rule : str or list of str
        A condition in the rule language, or a list of state names.
    space : Space
    named : mapping str -> ndarray of bool, optional
        The conditions defined so far, which ``rule`` may name.
    """
    if isinstance(rule, list):
        return _listed(rule, space)
    if not isinstance(rule, str):
        raise RuleError(0, "a condition is a string or an array of state names")
    return _Parser(rule, space, dict(named or {})).parse()


def decide(entries, space: Factored, actions: tuple[str, ...],
           named: Mapping[str, np.ndarray] | None = None) -> np.ndarray:
    """The action index per state of a decision (a list of ``{when, do}`` tables).

    Raises ``RuleError`` with the entry's position as ``[i]`` in the message."""
    if not isinstance(entries, list) or not entries:
        raise RuleError(0, "a decision is a non-empty array of {when = condition, do = action}")
    choice = np.full(space.n_states, -1, dtype=np.int64)
    for i, entry in enumerate(entries):
        if not isinstance(entry, dict) or "do" not in entry or set(entry) - {"when", "do"}:
            raise RuleError(0, f"[{i}] must be a table {{when = condition, do = action}}")
        if entry["do"] not in actions:
            raise RuleError(0, f"[{i}].do: unknown action {entry['do']!r} (the model has "
                            f"{', '.join(actions)})")
        if "when" in entry:
            try:
                holds = condition_mask(entry["when"], space, named)
            except RuleError as exc:
                raise RuleError(exc.column, f"[{i}].when: {exc.fault}") from None
        elif i != len(entries) - 1:
            raise RuleError(0, f"[{i}] has no 'when'; only the last entry may leave it out")
        else:
            holds = np.ones(space.n_states, dtype=bool)
        choice[(choice < 0) & holds] = actions.index(entry["do"])
    if (choice < 0).any():
        uncovered = np.flatnonzero(choice < 0)
        names = space.names
        raise RuleError(0, f"covers no action in {', '.join(names[s] for s in uncovered[:4])}"
                        + (", ..." if uncovered.size > 4 else "")
                        + " (end with an entry {do = action} for the rest)")
    return choice


def _listed(names: list, space: Factored) -> np.ndarray:
    """The listed states; a name may leave out trailing factors (``NR-Neu-No`` in a model
    with trigger kinds is that PwD state under every kind)."""
    mask = np.zeros(space.n_states, dtype=bool)
    for i, name in enumerate(names):
        held = _matching(name, space) if isinstance(name, str) else None
        if held is None:
            raise RuleError(0, f"[{i}]: {name!r} is not a state of the model")
        mask |= held
    return mask


def _matching(name: str, space: Factored) -> np.ndarray | None:
    """The states ``name`` names (itself, or all with those leading levels), or None."""
    parts = name.split("-")
    if len(parts) > len(space.factors):
        return None
    index = []
    for part, factor in zip(parts, space.factors, strict=False):
        if part not in factor.levels:
            return None
        index.append(factor.levels.index(part))
    held = np.all(space.levels[:, :len(index)] == np.array(index), axis=1)
    return held if held.any() else None


class _Parser:
    """Recursive descent over the tokens of one condition."""

    def __init__(self, text: str, space: Factored, named: dict[str, np.ndarray]):
        self.space, self.named = space, named
        self.tokens: list[tuple[str, int]] = []     # (token, column)
        pos = 0
        while pos < len(text):
            m = _TOKEN.match(text, pos)
            if m is None or m.end() == pos:
                if text[pos:].strip() == "":
                    break
                column = pos + 1 + len(text[pos:]) - len(text[pos:].lstrip())
                raise RuleError(column, f"unexpected {text[column - 1]!r}")
            self.tokens.append((m[1] or m[2], m.start(m.lastindex or 0) + 1))
            pos = m.end()
        self.at = 0
        self.end = len(text) + 1

    def parse(self) -> np.ndarray:
        if not self.tokens:
            raise RuleError(0, "is empty")
        mask = self.either_or()
        if self.at < len(self.tokens):
            token, column = self.tokens[self.at]
            raise RuleError(column, f"unexpected {token!r} (expected 'and', 'or' or the end)")
        return mask

    def peek(self) -> str | None:
        return self.tokens[self.at][0] if self.at < len(self.tokens) else None

    def column(self) -> int:
        return self.tokens[self.at][1] if self.at < len(self.tokens) else self.end

    def take(self, expected: str | None = None) -> str:
        token = self.peek()
        if token is None or (expected is not None and token != expected):
            found = "the end" if token is None else repr(token)
            raise RuleError(self.column(), f"expected {expected or 'a name'}, found {found}")
        self.at += 1
        return token

    def either_or(self) -> np.ndarray:
        mask = self.both_and()
        while self.peek() == "or":
            self.take()
            mask = mask | self.both_and()
        return mask

    def both_and(self) -> np.ndarray:
        mask = self.negated()
        while self.peek() == "and":
            self.take()
            mask = mask & self.negated()
        return mask

    def negated(self) -> np.ndarray:
        if self.peek() == "not":
            self.take()
            return ~self.negated()
        if self.peek() == "(":
            self.take()
            mask = self.either_or()
            self.take(")")
            return mask
        return self.atom()

    def atom(self) -> np.ndarray:
        column = self.column()
        if self.peek() == "{":
            self.take()
            names = self.listed()
            missing = [n for n, _ in names if _matching(n, self.space) is None]
            if missing:
                raise RuleError(dict(names)[missing[0]],
                                f"{missing[0]!r} is not a state of the model")
            return _listed([n for n, _ in names], self.space)
        name = self.take()
        if not re.match(r"^[A-Za-z]", name) or "-" in name:
            raise RuleError(column, f"expected a factor or a rule, found {name!r}")
        if name in ("true", "false"):
            return np.full(self.space.n_states, name == "true")
        if self.peek() in _TESTS:
            return self.level_test(name, column)
        if name in self.named:
            return self.named[name].copy()
        known = [f.name for f in self.space.factors] + list(self.named)
        raise RuleError(column, f"{name!r} is neither a factor nor a rule defined before "
                        f"(known: {', '.join(known)})")

    def level_test(self, name: str, column: int) -> np.ndarray:
        try:
            i = self.space.factor(name)
        except KeyError:
            raise RuleError(column, f"unknown factor {name!r} (the model has "
                            f"{', '.join(f.name for f in self.space.factors)})") from None
        levels = self.space.factors[i].levels
        op = self.take()
        if op == "in":
            self.take("{")
            wanted = self.listed()
        else:
            wanted = [(self.take(), self.tokens[self.at - 1][1])]
        picked = np.zeros(len(levels), dtype=bool)
        for level, where in wanted:
            if level not in levels:
                raise RuleError(where, f"factor {name!r} has no level {level!r} (it has "
                                f"{', '.join(levels)})")
            picked[levels.index(level)] = True
        if op in _ORDER:
            picked = _ORDER[op](np.arange(len(levels)), levels.index(wanted[0][0]))
        mask = picked[self.space.levels[:, i]]
        return ~mask if op == "!=" else mask

    def listed(self) -> list[tuple[str, int]]:
        """Names up to the closing brace (the opening one already taken)."""
        names = [(self.take(), self.tokens[self.at - 1][1])]
        while self.peek() == ",":
            self.take()
            names.append((self.take(), self.tokens[self.at - 1][1]))
        self.take("}")
        return names
