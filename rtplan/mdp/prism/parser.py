"""The PRISM language, the subset rtplan builds (:mod:`rtplan.mdp.prism`): tokens and a
recursive-descent parser into the plain structures of :mod:`.ast`.

Read: ``dtmc``/``probabilistic`` and ``mdp``/``nondeterministic`` models; ``const int``,
``const double``, ``const bool`` (defined, or left open for ``--const``); ``formula``;
``label``; ``global`` variables; modules with bounded integer and boolean variables, commands
``[action] guard -> p1 : (x'=e) & (y'=f) + p2 : true;`` and renamed copies ``module M2 = M1
[x=y, a=b] endmodule``; ``rewards "name" ... endrewards`` (state items ``guard : value;`` and
transition items ``[action] guard : value;``); ``init ... endinit``. Expressions: numbers,
``true``/``false``, identifiers, ``- ! * / + - < <= > >= = != & | <=> =>``, ``c ? a : b``,
``min``, ``max``, ``floor``, ``ceil``, ``pow``, ``mod`` (PRISM's precedence, tightest first:
function and unary minus; ``* /``; ``+ -``; relations; ``= !=``; ``!``; ``&``; ``|``; ``<=>``;
``=>``; ``? :``; each binary operator left-associative, ``=>`` too, as Storm parses it;
``? :`` right-associative). Comments: ``//`` to the end of the line.

Anything else (another model type, ``system``, ``observables``, ``func``, ``log``, ``ctmc``
rates) is a :class:`~rtplan.mdp.errors.ModelError` naming the file, line and column.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import NoReturn

from ..errors import ModelError
from .ast import (
    Binary,
    Call,
    Command,
    Constant,
    Expr,
    Ite,
    Label,
    LabelRef,
    Literal,
    Module,
    Name,
    Program,
    Renamed,
    RewardItem,
    Rewards,
    Unary,
    Update,
    Variable,
)

TYPES = {"dtmc": "dtmc", "probabilistic": "dtmc", "mdp": "mdp", "nondeterministic": "mdp"}
REFUSED_TYPES = ("ctmc", "stochastic", "pomdp", "pta", "smg", "ctmdp", "ma", "idtmc", "imdp")
FUNCTIONS = {"min": (2, None), "max": (2, None), "floor": (1, 1), "ceil": (1, 1),
             "pow": (2, 2), "mod": (2, 2)}
KEYWORDS = {*TYPES, *REFUSED_TYPES, "const", "int", "double", "bool", "formula", "label",
            "global", "module", "endmodule", "rewards", "endrewards", "init", "endinit", "true",
            "false", "system", "endsystem", "observables", "endobservables", "func", "log",
            "rate", "invariant", "endinvariant", "clock", "player", "endplayer"}
_TOKEN = re.compile(r"""
    (?P<space>\s+|//[^\n]*)
  | (?P<number>\d+\.(?!\.)\d*(?:[eE][+-]?\d+)?|\.\d+(?:[eE][+-]?\d+)?|\d+[eE][+-]?\d+|\d+)
  | (?P<name>[A-Za-z_][A-Za-z0-9_]*)
  | (?P<string>"[^"\n]*")
  | (?P<op><=>|=>|->|<=|>=|!=|\.\.|[\[\](){};:,=<>+\-*/!&|?'])
""", re.VERBOSE)


class Token:
    __slots__ = ("kind", "text", "line", "column", "offset")

    def __init__(self, kind: str, text: str, line: int, column: int, offset: int = 0):
        self.kind, self.text, self.line, self.column = kind, text, line, column
        self.offset = offset

    def __repr__(self) -> str:
        return f"{self.text!r}@{self.line}:{self.column}"


def tokens(text: str, source: str, start: int = 0, lenient: bool = False) -> list[Token]:
    """The tokens of ``text`` from ``start``, each with its line and column (1-based) and its
    offset; ``lenient``: a character no token starts with ends the tokens (a property's
    expression ends where its grammar takes over) instead of being a fault."""
    out, at, line, line_start = [], start, 1, 0
    while at < len(text):
        m = _TOKEN.match(text, at)
        if m is None:
            if lenient:
                break
            raise ModelError(source, f"line {line}, column {at - line_start + 1}",
                             f"unexpected character {text[at]!r}")
        kind = m.lastgroup
        assert kind is not None
        if kind != "space":
            out.append(Token("keyword" if kind == "name" and m.group() in KEYWORDS else kind,
                             m.group(), line, at - line_start + 1, at))
        newlines = m.group().count("\n")
        if newlines:
            line += newlines
            line_start = at + m.group().rindex("\n") + 1
        at = m.end()
    out.append(Token("end", "", line, at - line_start + 1, at))
    return out


class _Parser:
    def __init__(self, text: str, source: str, start: int = 0, lenient: bool = False,
                 labels: bool = False):
        self.source = source
        self.toks = tokens(text, source, start, lenient)
        self.at = 0
        self.labels = labels           # a quoted name in an expression is a label (properties)

    # -- tokens --------------------------------------------------------------------------
    def peek(self, ahead: int = 0) -> Token:
        return self.toks[min(self.at + ahead, len(self.toks) - 1)]

    def fail(self, token: Token, fault: str) -> NoReturn:
        raise ModelError(self.source, f"line {token.line}, column {token.column}", fault)

    def unexpected(self, token: Token, wanted: str) -> NoReturn:
        shown = "the end of the file" if token.kind == "end" else repr(token.text)
        self.fail(token, f"expected {wanted}, found {shown}")

    def is_(self, text: str) -> bool:
        t = self.peek()
        return t.text == text and t.kind in ("op", "keyword")

    def take(self, text: str) -> Token:
        t = self.peek()
        if t.text != text or t.kind not in ("op", "keyword"):
            self.unexpected(t, repr(text))
        self.at += 1
        return t

    def accept(self, text: str) -> Token | None:
        return self.take(text) if self.is_(text) else None

    def name(self, what: str = "a name") -> Token:
        t = self.peek()
        if t.kind != "name":
            self.unexpected(t, what)
        self.at += 1
        return t

    # -- the program ---------------------------------------------------------------------
    def program(self) -> Program:
        first = self.peek()
        if first.text in REFUSED_TYPES:
            self.fail(first, f"a {first.text} model is not read by rtplan (dtmc or mdp is)")
        if first.text not in TYPES:
            self.unexpected(first, "the model type (dtmc or mdp)")
        self.at += 1
        prog = Program(kind=TYPES[first.text], source=self.source)
        while self.peek().kind != "end":
            t = self.peek()
            if t.text == "const":
                prog.constants.append(self.constant())
            elif t.text == "formula":
                self.take("formula")
                n = self.name("the formula's name")
                self.take("=")
                prog.formulas.append((n.text, self.expression(), (n.line, n.column)))
                self.take(";")
            elif t.text == "label":
                prog.labels.append(self.label())
            elif t.text == "global":
                self.take("global")
                prog.globals.append(self.variable())
            elif t.text == "module":
                prog.modules.append(self.module())
            elif t.text == "rewards":
                prog.rewards.append(self.rewards())
            elif t.text == "init":
                if prog.init is not None:
                    self.fail(t, "a second init ... endinit block")
                self.take("init")
                prog.init = (self.expression(), (t.line, t.column))
                self.take("endinit")
            elif t.kind == "keyword" and t.text in KEYWORDS - {"int", "double", "bool"}:
                self.fail(t, f"{t.text!r} is not in the PRISM subset rtplan reads")
            else:
                self.unexpected(t, "const, formula, label, global, module, rewards or init")
        return prog

    def constant(self) -> Constant:
        start = self.take("const")
        kind = "int"
        if self.peek().text in ("int", "double", "bool") and self.peek().kind == "keyword":
            kind = self.peek().text
            self.at += 1
        n = self.name("the constant's name")
        value = None
        if self.accept("="):
            value = self.expression()
        self.take(";")
        return Constant(n.text, kind, value, (n.line, n.column) if n else (start.line,
                                                                            start.column))

    def label(self) -> Label:
        self.take("label")
        s = self.peek()
        if s.kind != "string":
            self.unexpected(s, "the label's name in quotes")
        self.at += 1
        self.take("=")
        label = Label(s.text[1:-1], self.expression(), (s.line, s.column))
        self.take(";")
        return label

    def variable(self) -> Variable:
        n = self.name("a variable's name")
        self.take(":")
        if self.accept("bool"):
            low = high = None
        else:
            self.take("[")
            low = self.expression()
            self.take("..")
            high = self.expression()
            self.take("]")
        init = self.expression() if self.accept("init") else None
        self.take(";")
        return Variable(n.text, low, high, init, (n.line, n.column))

    def module(self) -> Module | Renamed:
        self.take("module")
        n = self.name("the module's name")
        if self.accept("="):
            base = self.name("the module renamed")
            self.take("[")
            mapping = []
            while True:
                old = self.name("a name to rename")
                self.take("=")
                new = self.name("its new name")
                mapping.append((old.text, new.text, (old.line, old.column)))
                if not self.accept(","):
                    break
            self.take("]")
            self.take("endmodule")
            return Renamed(n.text, base.text, mapping, (n.line, n.column))
        module = Module(n.text, [], [], (n.line, n.column))
        while not self.is_("endmodule"):
            t = self.peek()
            if t.text == "[":
                module.commands.append(self.command())
            elif t.kind == "name" and self.peek(1).text == ":":
                module.variables.append(self.variable())
            else:
                self.unexpected(t, "a variable, a command or endmodule")
        self.take("endmodule")
        return module

    def action(self) -> str:
        self.take("[")
        label = ""
        if self.peek().kind == "name":
            label = self.name().text
        self.take("]")
        return label

    def command(self) -> Command:
        t = self.peek()
        action = self.action()
        guard = self.expression()
        self.take("->")
        updates = []
        while True:
            u = self.peek()
            # "p : assignments", or assignments alone (probability 1)
            save = self.at
            prob: Expr | None = None
            if not (self.is_("(") and self.peek(1).kind == "name" and self.peek(2).text == "'") \
                    and not self.is_("true"):
                prob = self.expression()
                self.take(":")
            else:
                self.at = save
            updates.append(Update(prob if prob is not None else Literal(1.0, True),
                                  self.assignments(), (u.line, u.column)))
            if not self.accept("+"):
                break
        self.take(";")
        return Command(action, guard, updates, (t.line, t.column))

    def assignments(self) -> list[tuple[str, Expr, tuple[int, int]]]:
        if self.accept("true"):
            return []
        out = []
        while True:
            self.take("(")
            n = self.name("a variable")
            self.take("'")
            self.take("=")
            out.append((n.text, self.expression(), (n.line, n.column)))
            self.take(")")
            if not self.accept("&"):
                break
        return out

    def rewards(self) -> Rewards:
        t = self.take("rewards")
        name = ""
        if self.peek().kind == "string":
            name = self.peek().text[1:-1]
            self.at += 1
        items = []
        while not self.is_("endrewards"):
            s = self.peek()
            action = self.action() if self.is_("[") else None
            guard = self.expression()
            self.take(":")
            items.append(RewardItem(action, guard, self.expression(), (s.line, s.column)))
            self.take(";")
        self.take("endrewards")
        return Rewards(name, items, (t.line, t.column))

    # -- expressions, loosest first ------------------------------------------------------
    def expression(self) -> Expr:
        cond = self.implies()
        if self.is_("?"):
            t = self.take("?")
            a = self.expression()
            self.take(":")
            return Ite(cond, a, self.expression(), (t.line, t.column))
        return cond

    def _left(self, ops: tuple[str, ...], below) -> Expr:
        left = below()
        while self.peek().kind == "op" and self.peek().text in ops:
            t = self.peek()
            self.at += 1
            left = Binary(t.text, left, below(), (t.line, t.column))
        return left

    def implies(self) -> Expr:
        # left-associative, as Storm parses it: a => b => c is (a => b) => c
        return self._left(("=>",), self.iff)

    def iff(self) -> Expr:
        return self._left(("<=>",), self.disjunction)

    def disjunction(self) -> Expr:
        return self._left(("|",), self.conjunction)

    def conjunction(self) -> Expr:
        return self._left(("&",), self.negation)

    def negation(self) -> Expr:
        if self.is_("!"):
            t = self.take("!")
            return Unary("!", self.negation(), (t.line, t.column))
        return self.equality()

    def equality(self) -> Expr:
        return self._left(("=", "!="), self.relation)

    def relation(self) -> Expr:
        return self._left(("<", "<=", ">", ">="), self.sum)

    def sum(self) -> Expr:
        return self._left(("+", "-"), self.product)

    def product(self) -> Expr:
        return self._left(("*", "/"), self.unary)

    def unary(self) -> Expr:
        if self.is_("-"):
            t = self.take("-")
            return Unary("-", self.unary(), (t.line, t.column))
        return self.atom()

    def atom(self) -> Expr:
        t = self.peek()
        if t.kind == "number":
            self.at += 1
            whole = re.fullmatch(r"\d+", t.text) is not None
            return Literal(int(t.text) if whole else float(t.text), whole)
        if t.text in ("true", "false") and t.kind == "keyword":
            self.at += 1
            return Literal(t.text == "true", False)
        if t.text == "(" and t.kind == "op":
            self.at += 1
            inner = self.expression()
            self.take(")")
            return inner
        if t.kind == "name" and t.text in FUNCTIONS and self.peek(1).text == "(":
            self.at += 2
            args = [self.expression()]
            while self.accept(","):
                args.append(self.expression())
            self.take(")")
            least, most = FUNCTIONS[t.text]
            if len(args) < least or (most is not None and len(args) > most):
                self.fail(t, f"{t.text} takes {least if most == least else f'{least} or more'} "
                          f"arguments, not {len(args)}")
            return Call(t.text, args, (t.line, t.column))
        if t.kind == "name":
            self.at += 1
            return Name(t.text, (t.line, t.column))
        if t.kind == "string" and self.labels:
            self.at += 1
            return LabelRef(t.text[1:-1], (t.line, t.column))
        if t.kind == "keyword" and t.text in ("log", "func"):
            self.fail(t, f"{t.text!r} is not in the PRISM subset rtplan reads")
        self.unexpected(t, "an expression")


def parse_expression_at(text: str, start: int) -> tuple[Expr, int]:
    """The longest expression of a property that starts at offset ``start`` of ``text``
    (quoted names are labels), and the offset after it. Raises ModelError (entry: the
    column) where none starts there."""
    parser = _Parser(text, "<property>", start, lenient=True, labels=True)
    try:
        expr = parser.expression()
    except ModelError as exc:
        token = parser.peek()
        raise ModelError("<property>", f"column {token.offset + 1}", exc.fault) from None
    return expr, parser.peek().offset


def parse_declaration(text: str, source: str | Path) -> Constant | Label:
    """A declaration of a property file (PRISM's may define constants and labels): ``const
    [int|double|bool] NAME [= expr]`` or ``label "name" = expr``, its ``;`` optional; faults
    name ``source`` and the line and column within ``text``."""
    parser = _Parser(text.rstrip().removesuffix(";") + ";", str(source))
    decl = parser.constant() if parser.peek().text == "const" else parser.label()
    if parser.peek().kind != "end":
        parser.unexpected(parser.peek(), "the end of the declaration")
    return decl


def parse_program(text: str, source: str | Path = "<prism>") -> Program:
    """The program ``text`` (read from ``source``), parsed; faults name the line and
    column."""
    return _Parser(text, str(source)).program()
