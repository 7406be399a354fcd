"""A parsed PRISM program made concrete before any state is built: constants valued (from the
file or the command line), formulas expanded, renamed modules copied, variables laid out, and
every expression compiled once into postfix code for the exploration loops
(:mod:`.exploreloops`).

Values are float64 throughout (booleans 0/1; integers exact up to 2**53). Arithmetic is
PRISM's: ``/`` divides as reals, ``floor``/``ceil`` give integers, ``pow`` and ``mod`` of
integers are integers (``mod`` non-negative for a positive divisor, as PRISM defines it).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import NoReturn

import numpy as np

from ..errors import ModelError
from .ast import (
    Binary,
    Call,
    Command,
    Constant,
    Expr,
    Ite,
    LabelRef,
    Literal,
    Module,
    Name,
    Position,
    Program,
    Renamed,
    Unary,
    Update,
    Variable,
)

# the labels every built model has (build.py makes them); a program may not define them
BUILT_IN_LABELS = ("init", "deadlock")

# postfix operations (the loops read these codes)
PUSH, LOAD, NEG, NOT, ADD, SUB, MUL, DIV, LT, LE, GT, GE, EQ, NE, AND, OR, IFF, IMPLIES, ITE, \
    MIN, MAX, FLOOR, CEIL, POW, MOD = range(25)
BINARY = {"+": ADD, "-": SUB, "*": MUL, "/": DIV, "<": LT, "<=": LE, ">": GT, ">=": GE,
          "=": EQ, "!=": NE, "&": AND, "|": OR, "<=>": IFF, "=>": IMPLIES}
CALLS = {"min": MIN, "max": MAX, "floor": FLOOR, "ceil": CEIL, "pow": POW, "mod": MOD}


def apply(op: int, a: float, b: float = 0.0) -> float:
    """One operation on values, as the loops compute it (:func:`.exploreloops.evaluate`)."""
    if op == NEG:
        return -a
    if op == NOT:
        return float(a == 0.0)
    if op == ADD:
        return a + b
    if op == SUB:
        return a - b
    if op == MUL:
        return a * b
    if op == DIV:
        return a / b if b != 0.0 else (math.copysign(math.inf, a) if a != 0.0 else math.nan)
    if op in (LT, LE, GT, GE, EQ, NE):
        return float({LT: a < b, LE: a <= b, GT: a > b, GE: a >= b, EQ: a == b,
                      NE: a != b}[op])
    if op == AND:
        return float(a != 0.0 and b != 0.0)
    if op == OR:
        return float(a != 0.0 or b != 0.0)
    if op == IFF:
        return float((a != 0.0) == (b != 0.0))
    if op == IMPLIES:
        return float(a == 0.0 or b != 0.0)
    if op == MIN:
        return min(a, b)
    if op == MAX:
        return max(a, b)
    if op == FLOOR:
        return float(math.floor(a))
    if op == CEIL:
        return float(math.ceil(a))
    if op == POW:
        return a ** b
    if op == MOD:
        return a - b * math.floor(a / b) if b != 0.0 else math.nan
    raise AssertionError(op)


def _run(ops: list[tuple[int, int, float]]) -> float:
    """The value of postfix code of constants only (no LOAD)."""
    stack: list[float] = []
    for op, _, value in ops:
        if op == PUSH:
            stack.append(value)
        elif op == LOAD:
            raise AssertionError
        elif op in (NEG, NOT, FLOOR, CEIL):
            stack.append(apply(op, stack.pop()))
        elif op == ITE:
            b, a, c = stack.pop(), stack.pop(), stack.pop()
            stack.append(a if c != 0.0 else b)
        else:
            b, a = stack.pop(), stack.pop()
            stack.append(apply(op, a, b))
    return stack[0]


def evaluate_columns(code: Code, e: int, values: np.ndarray) -> np.ndarray:
    """Expression ``e`` on many states at once (``values``: shape (n, n_variables), each
    state's valuation), vectorised: the same numbers as the loops' :func:`apply`, op by op."""
    stack: list[np.ndarray] = []
    n = values.shape[0]
    with np.errstate(divide="ignore", invalid="ignore"):
        for i in range(code.start[e], code.end[e]):
            op = code.op[i]
            if op == PUSH:
                stack.append(np.full(n, code.value[i]))
            elif op == LOAD:
                stack.append(values[:, code.var[i]].astype(float))
            elif op in (NEG, NOT, FLOOR, CEIL):
                a = stack.pop()
                stack.append({NEG: np.negative, FLOOR: np.floor, CEIL: np.ceil}[op](a)
                             if op != NOT else (a == 0.0).astype(float))
            elif op == ITE:
                b, a, c = stack.pop(), stack.pop(), stack.pop()
                stack.append(np.where(c != 0.0, a, b))
            else:
                b, a = stack.pop(), stack.pop()
                stack.append(_columns(op, a, b))
    return stack[0]


def _columns(op: int, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    if op == DIV:
        return np.where(b != 0.0, a / np.where(b != 0.0, b, 1.0),
                        np.where(a != 0.0, np.copysign(np.inf, a), np.nan))
    if op == MOD:
        return np.where(b != 0.0, a - b * np.floor(a / np.where(b != 0.0, b, 1.0)), np.nan)
    if op == AND:
        return ((a != 0.0) & (b != 0.0)).astype(float)
    if op == OR:
        return ((a != 0.0) | (b != 0.0)).astype(float)
    if op == IFF:
        return ((a != 0.0) == (b != 0.0)).astype(float)
    if op == IMPLIES:
        return ((a == 0.0) | (b != 0.0)).astype(float)
    functions = {ADD: np.add, SUB: np.subtract, MUL: np.multiply, POW: np.power,
                 MIN: np.minimum, MAX: np.maximum, LT: np.less, LE: np.less_equal,
                 GT: np.greater, GE: np.greater_equal, EQ: np.equal, NE: np.not_equal}
    return np.asarray(functions[op](a, b), dtype=float)


@dataclass
class Code:
    """Every compiled expression, one after another: expression i is instructions
    ``start[i]:end[i]`` of ``op``, ``var`` (LOAD's variable) and ``value`` (PUSH's)."""

    op: list[int] = field(default_factory=list)
    var: list[int] = field(default_factory=list)
    value: list[float] = field(default_factory=list)
    start: list[int] = field(default_factory=list)
    end: list[int] = field(default_factory=list)

    def add(self, instructions: list[tuple[int, int, float]]) -> int:
        self.start.append(len(self.op))
        for op, var, value in instructions:
            self.op.append(op)
            self.var.append(var)
            self.value.append(value)
        self.end.append(len(self.op))
        return len(self.start) - 1

    def arrays(self) -> tuple[np.ndarray, ...]:
        return (np.array(self.op, dtype=np.int64), np.array(self.var, dtype=np.int64),
                np.array(self.value, dtype=np.float64), np.array(self.start, dtype=np.int64),
                np.array(self.end, dtype=np.int64))


@dataclass(frozen=True)
class Var:
    name: str
    low: int
    high: int
    init: int
    boolean: bool
    module: int            # -1 for a global
    at: Position


@dataclass(frozen=True)
class ResolvedCommand:
    module: int
    action: int            # 0: unlabelled
    guard: int             # expression ids
    updates: tuple[tuple[int, tuple[tuple[int, int], ...]], ...]   # (probability, ((var, expr)))
    at: Position
    update_at: tuple[Position, ...]


@dataclass
class Resolved:
    """The program ready to explore (see the module docstring)."""

    kind: str
    source: str
    constants: dict[str, float]
    variables: list[Var]
    modules: list[str]
    actions: list[str]          # action 0 is the unlabelled one ("")
    commands: list[ResolvedCommand]
    labels: list[tuple[str, int]]
    rewards: list[tuple[str, list[tuple[int | None, int, int]]]]   # (action, guard, value)
    init: int | None            # an init ... endinit expression, or None
    code: Code
    compile: Callable[[Expr], int]     # a further expression (a property's) compiled into code
    # a constant expression's value (None: it names a variable)
    value: Callable[[Expr], float | None]
    # a further constant (a property file's, its value given or None) put in scope: its value
    define: Callable[[Constant, float | None], float]


class _Resolver:
    def __init__(self, program: Program, given: dict[str, float]):
        self.program = program
        self.source = program.source
        self.given = dict(given)
        self.code = Code()
        self.constants: dict[str, float] = {}
        self.kinds = {c.name: c for c in program.constants}
        self.formulas = {name: (expr, at) for name, expr, at in program.formulas}
        self.variables: dict[str, int] = {}
        self._busy: set[str] = set()

    def fail(self, at: Position, fault: str) -> NoReturn:
        raise ModelError(self.source, f"line {at[0]}, column {at[1]}", fault)

    # -- constants -----------------------------------------------------------------------
    def constant(self, name: str, at: Position) -> float:
        if name in self.constants:
            return self.constants[name]
        c = self.kinds[name]
        if name in self._busy:
            self.fail(c.at, f"constant {name!r} is defined in terms of itself")
        if c.value is None:
            if name not in self.given:
                self.fail(at, f"constant {name!r} is not defined (give it with --const "
                          f"{name}=...)")
            value = self.given[name]
        else:
            if name in self.given:
                self.fail(c.at, f"constant {name!r} is defined in the file; --const cannot "
                          "change it")
            self._busy.add(name)
            folded = self.value(c.value)
            if folded is None:
                self.fail(c.at, f"constant {name!r} is defined by a variable (a constant's "
                          "value is an expression over constants)")
            value = folded
            self._busy.discard(name)
        if c.kind == "int" and value != math.floor(value):
            self.fail(c.at, f"int constant {name!r} is {value!r}, not an integer")
        if c.kind == "bool":
            value = float(value != 0.0)
        self.constants[name] = float(value)
        return float(value)

    def fold(self, expr: Expr) -> float:
        """The value of an expression of constants only."""
        return _run(self.compile(expr))

    # -- expressions ---------------------------------------------------------------------
    def compile(self, expr: Expr) -> list[tuple[int, int, float]]:
        """Postfix code of ``expr``: constants and formulas substituted, subexpressions of
        constants folded."""
        if isinstance(expr, Literal):
            return [(PUSH, 0, float(expr.value))]
        if isinstance(expr, Name):
            name = expr.name
            if name in self.kinds:
                return [(PUSH, 0, self.constant(name, expr.at))]
            if name in self.formulas:
                if name in self._busy:
                    self.fail(expr.at, f"formula {name!r} is defined in terms of itself")
                self._busy.add(name)
                out = self.compile(self.formulas[name][0])
                self._busy.discard(name)
                return out
            if name in self.variables:
                return [(LOAD, self.variables[name], 0.0)]
            self.fail(expr.at, f"unknown name {name!r} (not a constant, formula or variable)")
        if isinstance(expr, LabelRef):
            labels = {label.name: label for label in self.program.labels}
            if expr.name not in labels:
                self.fail(expr.at, f"label {expr.name!r} is not a label of the program (in an "
                          "expression, only the program's own labels are)")
            if expr.name in self._busy:
                self.fail(expr.at, f"label {expr.name!r} is defined in terms of itself")
            self._busy.add(expr.name)
            out = self.compile(labels[expr.name].expr)
            self._busy.discard(expr.name)
            return out
        if isinstance(expr, Unary):
            return self._folded(self.compile(expr.arg), NEG if expr.op == "-" else NOT)
        if isinstance(expr, Binary):
            return self._folded(self.compile(expr.left) + self.compile(expr.right),
                                BINARY[expr.op], 2)
        if isinstance(expr, Ite):
            parts = self.compile(expr.cond) + self.compile(expr.then) + self.compile(expr.other)
            return self._folded(parts, ITE, 3)
        if isinstance(expr, Call):
            op = CALLS[expr.function]
            out = self.compile(expr.args[0])
            if op in (FLOOR, CEIL):
                return self._folded(out, op)
            for arg in expr.args[1:]:
                out = self._folded(out + self.compile(arg), op, 2)
            return out
        raise AssertionError(expr)

    def _folded(self, parts: list[tuple[int, int, float]], op: int, arity: int = 1):
        if all(p[0] == PUSH for p in parts) and len(parts) == arity:
            values = [p[2] for p in parts]
            if op == ITE:
                return [(PUSH, 0, values[1] if values[0] != 0.0 else values[2])]
            return [(PUSH, 0, apply(op, *values))]
        return [*parts, (op, 0, 0.0)]

    def expression(self, expr: Expr) -> int:
        return self.code.add(self.compile(expr))

    def define(self, const: Constant, given: float | None) -> float:
        """A further constant (a property file's; ``given``: its value from the command
        line), in scope for what is compiled after it."""
        if const.name in self.kinds or const.name in self.formulas or \
                const.name in self.variables:
            self.fail(const.at, f"{const.name!r} is already a name of the program")
        self.kinds[const.name] = const
        if given is not None:
            self.given[const.name] = given
        return self.constant(const.name, const.at)

    def value(self, expr: Expr) -> float | None:
        """The value of ``expr`` if it names no variable (a property's bound), else None."""
        ops = self.compile(expr)
        return None if any(op == LOAD for op, _, _ in ops) else _run(ops)

    # -- the program ---------------------------------------------------------------------
    def resolve(self) -> Resolved:
        program = self.program
        for name in self.given:
            if name not in self.kinds:
                raise ModelError(self.source, "--const", f"{name!r} is not a constant of the "
                                 "program")
        for const in program.constants:
            if const.value is not None or const.name in self.given:
                self.constant(const.name, const.at)
        modules = self._modules()
        layout: list[Var] = []
        owner: dict[str, int] = {}
        for m, variables in [(-1, program.globals)] + [(i, mod.variables)
                                                        for i, mod in enumerate(modules)]:
            for v in variables:
                if v.name in owner or v.name in self.kinds or v.name in self.formulas:
                    self.fail(v.at, f"{v.name!r} is declared twice")
                owner[v.name] = m
                layout.append(self._variable(v, m))
        self.variables = {v.name: i for i, v in enumerate(layout)}
        actions = [""] + sorted({c.action for mod in modules for c in mod.commands} - {""})
        action_id = {a: i for i, a in enumerate(actions)}
        commands: list[ResolvedCommand] = []
        for m, mod in enumerate(modules):
            for c in mod.commands:
                commands.append(self._command(c, m, action_id[c.action], owner))
        labels: list[tuple[str, int]] = []
        for label in program.labels:
            if label.name in BUILT_IN_LABELS or label.name in {n for n, _ in labels}:
                self.fail(label.at, f"label {label.name!r} is defined twice (init and "
                          "deadlock are built in)")
            labels.append((label.name, self.expression(label.expr)))
        rewards = []
        for r in program.rewards:
            items = []
            for item in r.items:
                if item.action not in (None, "") and item.action not in action_id:
                    self.fail(item.at, f"action {item.action!r} is not an action of the "
                              "program")
                action = None if item.action is None else action_id[item.action]
                items.append((action, self.expression(item.guard),
                              self.expression(item.value)))
            rewards.append((r.name, items))
        init = None
        if program.init is not None:
            if any(v.init is not None for v in [*program.globals,
                                                 *(x for mod in modules for x in mod.variables)]):
                self.fail(program.init[1], "an init ... endinit block, and initial values on "
                          "variables: give one or the other")
            init = self.expression(program.init[0])
        return Resolved(kind=program.kind, source=self.source, constants=self.constants,
                        variables=layout, modules=[m.name for m in modules], actions=actions,
                        commands=commands, labels=labels, rewards=rewards, init=init,
                        code=self.code, compile=self.expression,
                        value=self.value, define=self.define)

    def _modules(self) -> list[Module]:
        named = {m.name: m for m in self.program.modules if isinstance(m, Module)}
        out = []
        for m in self.program.modules:
            if isinstance(m, Module):
                out.append(m)
                continue
            if m.base not in named:
                self.fail(m.at, f"module {m.base!r} is not defined (a renamed module copies a "
                          "module written out)")
            out.append(_renamed(named[m.base], m))
        return out

    def _variable(self, v: Variable, module: int) -> Var:
        if v.boolean:
            low, high = 0.0, 1.0
        else:
            assert v.low is not None and v.high is not None
            low, high = self.fold(v.low), self.fold(v.high)
            if low != math.floor(low) or high != math.floor(high):
                self.fail(v.at, f"the range of {v.name!r} is not of integers")
            if high < low:
                self.fail(v.at, f"the range of {v.name!r} is empty ({low:g}..{high:g})")
        init = low if v.init is None else self.fold(v.init)
        if not low <= init <= high:
            self.fail(v.at, f"the initial value {init:g} of {v.name!r} lies outside its range "
                      f"{low:g}..{high:g}")
        return Var(v.name, int(low), int(high), int(init), v.boolean, module, v.at)

    def _command(self, c: Command, module: int, action: int,
                 owner: dict[str, int]) -> ResolvedCommand:
        updates = []
        for u in c.updates:
            assigned: list[tuple[str, int]] = []
            for name, expr, at in u.assignments:
                if name not in owner:
                    self.fail(at, f"{name!r} is not a variable")
                if owner[name] not in (module, -1):
                    self.fail(at, f"module {self._module_name(module)!r} assigns {name!r}, a "
                              "variable of another module")
                if owner[name] == -1 and action != 0:
                    self.fail(at, f"a synchronised command ([{c.action}]) assigns the global "
                              f"variable {name!r}")
                if name in [a for a, _ in assigned]:
                    self.fail(at, f"{name!r} is assigned twice in one update")
                assigned.append((name, self.expression(expr)))
            prob = self.expression(u.probability)
            updates.append((prob, tuple((self.variables[n], e) for n, e in assigned)))
        self._check_probabilities(c, updates)
        return ResolvedCommand(module=module, action=action, guard=self.expression(c.guard),
                               updates=tuple(updates), at=c.at,
                               update_at=tuple(u.at for u in c.updates))

    def _check_probabilities(self, c: Command, updates) -> None:
        """Probabilities of constants alone are checked now: each in [0, 1], summing to 1
        (those that read variables, at every state the exploration meets)."""
        values = []
        for (prob, _), u in zip(updates, c.updates, strict=True):
            start, end = self.code.start[prob], self.code.end[prob]
            if end - start != 1 or self.code.op[start] != PUSH:
                return
            p = self.code.value[start]
            if not 0.0 <= p <= 1.0:
                self.fail(u.at, f"probability {p!r} lies outside [0, 1]")
            values.append(p)
        total = sum(values)
        if abs(total - 1.0) > PROBABILITY_TOLERANCE:
            self.fail(c.at, f"the command's probabilities sum to {total!r}, not 1")

    def _module_name(self, module: int) -> str:
        return [m for m in self.program.modules][module].name


PROBABILITY_TOLERANCE = 1e-6     # PRISM's and Storm's default


def _renamed(base: Module, renamed: Renamed) -> Module:
    """A copy of ``base`` with names replaced as ``renamed`` maps them (variables, actions,
    and any name in its expressions)."""
    mapping = {old: new for old, new, _ in renamed.mapping}

    def expr(e: Expr) -> Expr:
        if isinstance(e, Name):
            return Name(mapping.get(e.name, e.name), e.at)
        if isinstance(e, Unary):
            return Unary(e.op, expr(e.arg), e.at)
        if isinstance(e, Binary):
            return Binary(e.op, expr(e.left), expr(e.right), e.at)
        if isinstance(e, Ite):
            return Ite(expr(e.cond), expr(e.then), expr(e.other), e.at)
        if isinstance(e, Call):
            return Call(e.function, [expr(a) for a in e.args], e.at)
        return e

    def maybe(e: Expr | None) -> Expr | None:
        return None if e is None else expr(e)

    variables = [Variable(mapping.get(v.name, v.name), maybe(v.low), maybe(v.high),
                          maybe(v.init), v.at) for v in base.variables]
    commands = [Command(mapping.get(c.action, c.action) if c.action else "", expr(c.guard),
                        [Update(expr(u.probability),
                                [(mapping.get(n, n), expr(a), at) for n, a, at in u.assignments],
                                u.at) for u in c.updates], c.at)
                for c in base.commands]
    return Module(renamed.name, variables, commands, renamed.at)


def resolve(program: Program, constants: dict[str, float] | None = None) -> Resolved:
    """The program made concrete (see the module docstring); ``constants`` gives the values
    of constants the file leaves open. Faults name the file, line and column."""
    return _Resolver(program, constants or {}).resolve()
