"""The PwD state space: named factors with ordered levels, and the states they make.

A model's states are the product of its factors' levels, or a listed subset of it. A state is
named by joining its levels with ``-`` in factor order (``NR-Neu-No``), so a level or factor
name may not contain ``-`` and a level may not repeat within its factor.

The paper's space (Yuan et al. 2021, Sec. 3.1) is :data:`PAPER_FACTORS`: response relevance
{NR, IR, RR} x emotion {Neg, Neu, Pos} x confusion {No, Yes}. Its states also have the paper's
index form ``[rel, emo, conf]`` (rel 0..2, emo -1..1, conf 0..1), which only this space reads
and writes (:func:`paper_factors`).
"""

from __future__ import annotations

import itertools
import re
from dataclasses import dataclass, field
from functools import cached_property
from typing import NamedTuple, Protocol

import numpy as np

NAME = re.compile(r"^[A-Za-z][A-Za-z0-9_]*$")   # a factor, action or rule name
LEVEL = re.compile(r"^[A-Za-z0-9_]+$")          # a level name (may start with a digit)


class Factor(NamedTuple):
    """One observed aspect of the PwD and its ordered levels (lowest first)."""

    name: str
    levels: tuple[str, ...]


class State(NamedTuple):
    """One PwD state: its name and the index of its level in each factor."""

    name: str
    levels: tuple[int, ...]


def join(factors: tuple[Factor, ...], levels: tuple[int, ...]) -> str:
    """The name of the state with these level indices (``NR-Neu-No``)."""
    return "-".join(f.levels[i] for f, i in zip(factors, levels, strict=True))


class Factored(Protocol):
    """What the rule language reads of a space: its factors, each state's level indices, the
    states' names (a :class:`Space`, or the decision cells of a rule search)."""

    @property
    def factors(self) -> tuple[Factor, ...]: ...
    @property
    def levels(self) -> np.ndarray: ...
    @property
    def n_states(self) -> int: ...
    @property
    def names(self) -> list[str]: ...
    def factor(self, name: str) -> int: ...


@dataclass(frozen=True, eq=False)
class Space:
    """The factors and the states, in the model's state order.

    Attributes
    ----------
    factors : tuple of Factor
    states : tuple of State
        Every array over PwD states is indexed in this order.
    """

    factors: tuple[Factor, ...]
    states: tuple[State, ...]
    _index: dict[str, int] = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        object.__setattr__(self, "_index", {s.name: i for i, s in enumerate(self.states)})

    @classmethod
    def product(cls, factors: tuple[Factor, ...]) -> Space:
        """Every combination of levels, first factor slowest."""
        combos = itertools.product(*(range(len(f.levels)) for f in factors))
        return cls(factors, tuple(State(join(factors, c), c) for c in combos))

    @property
    def n_states(self) -> int:
        return len(self.states)

    @property
    def names(self) -> list[str]:
        """The states' names, in order."""
        return [s.name for s in self.states]

    @property
    def is_paper(self) -> bool:
        """Whether this is the paper's relevance x emotion x confusion space (any order of
        its 18 states)."""
        return self.factors == PAPER_FACTORS and self.n_states == 18

    @cached_property
    def levels(self) -> np.ndarray:
        """Level index of every state in every factor, shape (S, n_factors), read-only."""
        table = np.array([s.levels for s in self.states], dtype=np.int64).reshape(
            self.n_states, len(self.factors))
        table.setflags(write=False)
        return table

    def factor(self, name: str) -> int:
        """Position of the factor ``name``; ``KeyError`` if there is none."""
        for i, f in enumerate(self.factors):
            if f.name == name:
                return i
        raise KeyError(name)

    def level_labels(self) -> dict[str, np.ndarray]:
        """One label per factor level, ``<factor>_<level>`` (PRISM and Storm labels are
        identifiers, so not ``factor=level``), in factor then level order."""
        table = self.levels
        return {f"{f.name}_{level}": table[:, i] == j
                for i, f in enumerate(self.factors) for j, level in enumerate(f.levels)}

    def index(self, value) -> int:
        """The index of the state ``value`` names: its name or, in the paper's space, its
        index form (text ``"[0, 0, 0]"`` or a list). Raises ``ValueError`` otherwise."""
        if isinstance(value, str) and value in self._index:
            return self._index[value]
        if self.is_paper:
            name = _paper_name(value)
            if name is not None and name in self._index:
                return self._index[name]
        if isinstance(value, str) and self._joins_levels(value):
            raise ValueError(f"{value!r} is not one of the model's listed states (the model "
                             "lists a subset of its factors' combinations)")
        shown = ", ".join(self.names[:4]) + (", ..." if self.n_states > 4 else "")
        paper = (" or an index form [rel, emo, conf] with rel in 0..2, emo in -1..1, conf in "
                 "0..1") if self.is_paper else ""
        raise ValueError(f"{value!r} is not a state of the model (a name like {shown}{paper})")


    def _joins_levels(self, name: str) -> bool:
        parts = name.split("-")
        return len(parts) == len(self.factors) and all(
            p in f.levels for p, f in zip(parts, self.factors, strict=True))


PAPER_FACTORS = (Factor("relevance", ("NR", "IR", "RR")),
                 Factor("emotion", ("Neg", "Neu", "Pos")),
                 Factor("confusion", ("No", "Yes")))
# the paper's implicit rules (Sec. 2), written in the rule language (rtplan.model.rules)
PAPER_RULES = {"bad": "emotion = Neg or confusion = Yes", "negative": "emotion = Neg",
               "confused": "confusion = Yes", "relevant": "relevance = RR"}
PAPER_CHANGE_TO = "NR-Neu-No"   # Sec. 3.2: the reset state, also after a change of trigger
PAPER_CLINICIAN = ({"when": "emotion = Neg", "do": "comfort"},
                   {"when": "confusion = Yes", "do": "repeat"}, {"do": "easy"})

_INDEX = re.compile(r"^\[\s*([0-2])\s*,\s*(-1|0|1)\s*,\s*([01])\s*\]$")


def _paper_name(value) -> str | None:
    """The name of a paper state given in index form, or None."""
    if isinstance(value, list | tuple) and len(value) == 3 \
            and all(isinstance(v, int) and not isinstance(v, bool) for v in value):
        rel, emo, conf = value
    elif isinstance(value, str) and (m := _INDEX.match(value)):
        rel, emo, conf = int(m[1]), int(m[2]), int(m[3])
    else:
        return None
    if rel in (0, 1, 2) and emo in (-1, 0, 1) and conf in (0, 1):
        return join(PAPER_FACTORS, (rel, emo + 1, conf))
    return None


class Factors(NamedTuple):
    """The paper's index-form parts of a list of states, as int arrays of the list's length."""

    rel: np.ndarray
    emo: np.ndarray
    conf: np.ndarray

    @property
    def bad(self) -> np.ndarray:
        """The paper's bad moment: negative emotion or confusion."""
        return (self.emo == -1) | (self.conf == 1)


def paper_factors(space: Space) -> Factors:
    """Relevance (0..2), emotion (-1..1) and confusion (0..1) of each state of the paper's
    space. Raises ``ValueError`` for any other space."""
    if not space.is_paper:
        raise ValueError("needs the paper's space (relevance {NR, IR, RR} x emotion "
                         "{Neg, Neu, Pos} x confusion {No, Yes})")
    table = space.levels
    return Factors(table[:, 0], table[:, 1] - 1, table[:, 2])


def index_form(state: State) -> str:
    """A paper state's index form as text, e.g. ``[0, 0, 0]``."""
    rel, emo, conf = state.levels
    return f"[{rel}, {emo - 1}, {conf}]"
