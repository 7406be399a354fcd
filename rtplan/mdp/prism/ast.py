"""A PRISM program as parsed (:mod:`.parser`): expressions and the program's parts, each with
the (line, column) it starts at."""

from __future__ import annotations

from dataclasses import dataclass, field

Position = tuple[int, int]


@dataclass(frozen=True)
class Literal:
    value: int | float | bool
    integer: bool            # written as an integer (PRISM's int type)


@dataclass(frozen=True)
class Name:
    name: str
    at: Position


@dataclass(frozen=True)
class LabelRef:
    name: str                # a label in a property's expression ("elected")
    at: Position


@dataclass(frozen=True)
class Unary:
    op: str                  # "-" or "!"
    arg: Expr
    at: Position


@dataclass(frozen=True)
class Binary:
    op: str
    left: Expr
    right: Expr
    at: Position


@dataclass(frozen=True)
class Ite:
    cond: Expr
    then: Expr
    other: Expr
    at: Position


@dataclass(frozen=True)
class Call:
    function: str
    args: list[Expr]
    at: Position


Expr = Literal | Name | LabelRef | Unary | Binary | Ite | Call


@dataclass(frozen=True)
class Constant:
    name: str
    kind: str                # "int", "double" or "bool"
    value: Expr | None       # None: given on the command line
    at: Position


@dataclass(frozen=True)
class Variable:
    name: str
    low: Expr | None         # None for a boolean
    high: Expr | None
    init: Expr | None
    at: Position

    @property
    def boolean(self) -> bool:
        return self.low is None


@dataclass(frozen=True)
class Update:
    probability: Expr
    assignments: list[tuple[str, Expr, Position]]
    at: Position


@dataclass(frozen=True)
class Command:
    action: str              # "" for an unlabelled command
    guard: Expr
    updates: list[Update]
    at: Position


@dataclass
class Module:
    name: str
    variables: list[Variable]
    commands: list[Command]
    at: Position


@dataclass(frozen=True)
class Renamed:
    name: str
    base: str
    mapping: list[tuple[str, str, Position]]
    at: Position


@dataclass(frozen=True)
class Label:
    name: str
    expr: Expr
    at: Position


@dataclass(frozen=True)
class RewardItem:
    action: str | None       # None: a state reward; "" the unlabelled commands'
    guard: Expr
    value: Expr
    at: Position


@dataclass(frozen=True)
class Rewards:
    name: str
    items: list[RewardItem]
    at: Position


@dataclass
class Program:
    kind: str                # "dtmc" or "mdp"
    source: str
    constants: list[Constant] = field(default_factory=list)
    formulas: list[tuple[str, Expr, Position]] = field(default_factory=list)
    labels: list[Label] = field(default_factory=list)
    globals: list[Variable] = field(default_factory=list)
    modules: list[Module | Renamed] = field(default_factory=list)
    rewards: list[Rewards] = field(default_factory=list)
    init: tuple[Expr, Position] | None = None
