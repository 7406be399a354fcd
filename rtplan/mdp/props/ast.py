"""The parsed property: plain data (what :mod:`.parse` builds and :mod:`.check` reads).

State formulas are :class:`Label`, :class:`Const`, :class:`Not`, :class:`And`, :class:`Or`
and :class:`Bounded` (a query with a bound, nested: ``P>=0.9 [F "done"]``); path formulas
:class:`Until` (``F φ`` is ``true U φ``), :class:`Globally` and :class:`Next`; reward
objectives :class:`Cumulative`, :class:`Discounted`, :class:`ReachReward`,
:class:`Instantaneous`, :class:`Total` and :class:`LongRun`. A :class:`Query` is ``P``, ``R``
or ``S`` (the long-run fraction of time in a state formula; Storm's ``LRA``) with its
optimisation direction and either ``=?`` or a bound; a :class:`Filter` reduces a query's (or
a state formula's) values over a set of states. ``column`` is where the piece starts in the
property text (1-based), for messages.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Label:
    name: str
    column: int


@dataclass(frozen=True)
class Const:
    value: bool


@dataclass(frozen=True)
class Not:
    operand: State


@dataclass(frozen=True)
class And:
    left: State
    right: State


@dataclass(frozen=True)
class Or:
    left: State
    right: State


@dataclass(frozen=True)
class Bounded:
    """A query with a bound used as a state formula: the states where it holds."""

    query: Query


State = Label | Const | Not | And | Or | Bounded


@dataclass(frozen=True)
class Until:
    """``left U<=bound right``; ``F<=bound φ`` is ``true U<=bound φ``; bound None: unbounded."""

    left: State
    right: State
    bound: int | None


@dataclass(frozen=True)
class Globally:
    """``G<=bound φ``."""

    operand: State
    bound: int | None


@dataclass(frozen=True)
class Next:
    operand: State


Path = Until | Globally | Next


@dataclass(frozen=True)
class Cumulative:
    """``C<=bound``: the reward of the first ``bound`` steps."""

    bound: int


@dataclass(frozen=True)
class Discounted:
    """``Cdiscount=gamma``: the discounted total reward."""

    gamma: float


@dataclass(frozen=True)
class ReachReward:
    """``F φ``: the reward until φ holds (infinite where φ may be missed)."""

    target: State


@dataclass(frozen=True)
class Instantaneous:
    """``I=k``: the state reward of the state after k steps."""

    step: int


@dataclass(frozen=True)
class Total:
    """``C``: the total reward, unbounded (infinite where it diverges)."""


@dataclass(frozen=True)
class LongRun:
    """``S`` or ``LRA``: the long-run average reward per step."""


Objective = Cumulative | Discounted | ReachReward | Instantaneous | Total | LongRun


@dataclass(frozen=True)
class Query:
    """``P...`` or ``R{"name"}...``; ``direction`` "max", "min" or None; ``=?`` when
    ``comparison`` is None, else ``comparison`` ("<", "<=", ">", ">=") and ``threshold``."""

    text: str
    kind: str                     # "P", "R" or "S" (long-run fraction of time; LRA)
    direction: str | None
    comparison: str | None
    threshold: float | None
    path: Path | Objective | State      # S's: the state formula
    reward: str | None = None     # R's structure name; None: the default one
    column: int = 1


@dataclass(frozen=True)
class Multi:
    """``multi(q1, q2, ...)``: a multi-objective query, as in Storm. Its objectives are
    :class:`Query` objects, each with its own text (the piece of the whole) and column."""

    text: str
    objectives: tuple[Query, ...]
    column: int = 1


FILTERS = ("min", "max", "avg", "sum", "count", "forall", "exists", "print")


@dataclass(frozen=True)
class Filter:
    """``filter(op, prop, states)``: ``op`` (one of :data:`FILTERS`) over the values of
    ``prop`` (a query, or a state formula: its truth values) in the ``states`` (default: the
    initial state)."""

    text: str
    op: str
    prop: Query | State
    states: State | None
    column: int = 1
