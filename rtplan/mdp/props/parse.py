r"""The property language: a PRISM-compatible subset, parsed by its grammar (recursive
descent over the tokens below; LL(1), so each error is found at the first token that cannot
continue a property, as an LALR parser finds it).

Supported (as in PRISM and Storm)::

    P=? [F "stopped"]     Pmax=? [F<=10 "bad"]     Pmin=? [G !"confused"]
    P=? ["relevant" U<=5 "stopped"]    P=? [X "bad"]    P<=0.3 [F "stopped"]
    R{"R1"}max=? [C<=50]    R=? [C<=5]    Rmax=? [Cdiscount=0.95]    R{"rounds"}=? [F "ended"]
    R=? [I=5]    Rmin=? [C]    Rmax=? [S]    R{"r"}max=? [LRA]    S=? ["up"]    LRAmax=? ["up"]
    Pmax=? [F P>=0.9 [F "done"]]    filter(max, Pmin=? [F "goal"], "start")    filter(count, "a")

The grammar::

    property   := query | multi | filter
    multi      := "multi" "(" query ("," query)+ ")"
    filter     := "filter" "(" op "," (query | state) ("," state)? ")"
    op         := "min" | "max" | "avg" | "sum" | "count" | "forall" | "exists" | "print"
    query      := "P" minmax? comparison "[" path "]"
                | "R" ("{" STRING "}")? minmax? comparison "[" objective "]"
                | ("S" | "LRA") minmax? comparison "[" state "]"
    minmax     := "max" | "min"
    comparison := "=?" | ("<=" | ">=" | "<" | ">") NUMBER
    path       := "F" time? state | "G" time? state | "X" state | state "U" time? state
    time       := ("<=" | "<") INT
    objective  := "C" "<=" INT | "C" | "Cdiscount" "=" NUMBER | "F" state | "I" "=" INT
                | "S" | "LRA"
    state      := conj ("|" conj)*
    conj       := neg ("&" neg)*
    neg        := "!" neg | STRING | "true" | "false" | "(" state ")" | query

STRING is a double-quoted label with ``\"`` escapes, INT digits, NUMBER a signed decimal
with an optional exponent; white space separates tokens and is otherwise ignored. A word is
read as the longest keyword it starts with (``Pmax`` is ``P`` then ``max``). ``!`` binds
tightest, then ``&``, then ``|``. A query inside a state formula (nested) must carry a bound;
``filter``'s states default to the initial state. Several properties are separated by ``;``.
With a PRISM program, NUMBER and INT may be expressions over its constants (``F<=K``,
``P>=1/N``; an INT's value a whole number). Not supported: LTL beyond one temporal
operator (a temporal operator where a state formula stands is refused as LTL), step bounds
other than ``<=``/``<`` (a lower bound or an interval is refused as one), and named
properties (the command line reads their names: :func:`split_name`).
Multi-objective queries ``multi(q1, q2)`` parse with :func:`parse_multi` (what they mean:
:mod:`rtplan.checking.multi`). A property that does not parse is a
:class:`~rtplan.mdp.errors.ModelError` naming the property and the column: ``unexpected 'x'``
(the token there, or the character where no token starts) or ``unexpected end of the
property``.
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable

from ..errors import PropertyError
from .ast import (
    FILTERS,
    And,
    Bounded,
    Const,
    Cumulative,
    Discounted,
    Filter,
    Globally,
    Instantaneous,
    Label,
    LongRun,
    Multi,
    Next,
    Not,
    Objective,
    Or,
    Path,
    Query,
    ReachReward,
    State,
    Total,
    Until,
)

# the tokens, longest keyword first (a word is read as the longest keyword it starts with)
STRING = r'"(?:.*?(?<!\\)(?:\\\\)*?)"'
NUMBER = r"[+-]?(?:[0-9]+\.[0-9]*|\.[0-9]+|[0-9]+)(?:[eE][+-]?[0-9]+)?"
KEYWORDS = ("Cdiscount", "exists", "filter", "forall", "count", "multi", "print", "false",
            "true", "avg", "sum", "max", "min", "LRA", "=?", "<=", ">=", "<", ">", "=", "[",
            "]", "{", "}", "(", ")", "!", "&", "|", ",", "P", "R", "S", "F", "G", "X", "U",
            "C", "I")
QUERIES = ("P", "R", "S", "LRA")
_TOKEN = re.compile(r"(?:(?P<string>" + STRING + r")|(?P<number>" + NUMBER + r")|(?P<word>"
                    + "|".join(re.escape(k) for k in KEYWORDS) + r"))")
SPACE = " \t\f\r\n"                # ASCII white space only
_INT = re.compile(f"[{SPACE}]*([0-9]+)")


# where a state formula may hold an expression over a program's variables: a name (that is
# not a word of the grammar by itself), a number or a minus sign
_EXPRESSION_START = re.compile(r"[A-Za-z_][A-Za-z0-9_]*|[0-9.]|-")
_GRAMMAR_WORDS = {"true", "false", "P", "R", "S", "LRA", "F", "G", "X", "U", "C", "I"}

# (text, position) -> (the label standing for the expression there, the position after it)
ExpressionHook = Callable[[str, int], tuple[str, int]]
# (text, position) -> (the value of the constant expression there, the position after it)
ConstantHook = Callable[[str, int], tuple[float, int]]


class _Parser:
    """One property's text, read token by token: ``peek`` looks at the next token (its kind
    is "string", "number", the keyword itself, or "end"), ``take`` consumes it. With an
    ``expression`` hook (a PRISM program's, :mod:`rtplan.mdp.prism.properties`), a state
    formula may also be an expression over the program's variables and constants
    (``s=5 & srep=2``): the hook reads it and names the label that stands for it. With a
    ``constant`` hook (the same program's), a bound or a discount may be an expression over
    its constants (``F<=K``, ``P>=1/N``, ``C<=2*T``), as PRISM's property files write them."""

    def __init__(self, text: str, expression: ExpressionHook | None = None,
                 constant: ConstantHook | None = None):
        self.text = text
        self.pos = 0
        self.expression = expression
        self.constant = constant

    def peek(self) -> tuple[str, str, int, int]:
        """``(kind, text, start, end)`` of the next token."""
        start = len(self.text) - len(self.text[self.pos:].lstrip(SPACE))
        if start == len(self.text):
            return "end", "", start, start
        found = _TOKEN.match(self.text, start)
        if found is None or found.lastgroup is None:
            return "?", self.text[start], start, start + 1
        kind = found.lastgroup
        value = found.group(kind)
        return (value if kind == "word" else kind), value, start, found.end()

    def fail(self, token: tuple[str, str, int, int]) -> PropertyError:
        kind, value, start, _ = token
        what = "end of the property" if kind == "end" else repr(value)
        return PropertyError(self.text, start + 1, f"unexpected {what}")

    def take(self, *kinds: str) -> tuple[str, str, int, int]:
        """The next token, which must be of one of ``kinds``."""
        token = self.peek()
        if token[0] not in kinds:
            raise self.fail(token)
        self.pos = token[3]
        return token

    def accept(self, *kinds: str) -> tuple[str, str, int, int] | None:
        """The next token if it is of one of ``kinds`` (consumed), else None."""
        return self.take(*kinds) if self.peek()[0] in kinds else None

    def number(self) -> float:
        """A NUMBER, or with a ``constant`` hook an expression over the program's
        constants."""
        if self.constant is None:
            return float(self.take("number")[1])
        value, self.pos = self.constant(self.text, self.peek()[2])
        return value

    def integer(self) -> int:
        """An INT where only one may stand (``F<=1.5`` then fails at ``.5``); with a
        ``constant`` hook, an expression over the program's constants whose value is one."""
        if self.constant is not None:
            start = self.peek()[2]
            value = self.number()
            if not math.isfinite(value) or value != math.floor(value) or value < 0:
                raise PropertyError(self.text, start + 1, f"a step bound must be a whole "
                                    f"number of at least 0, not {value:g}")
            return int(value)
        found = _INT.match(self.text, self.pos)
        if found is None:
            raise self.fail(self.peek())
        self.pos = found.end()
        return int(found.group(1))

    # -- the grammar -----------------------------------------------------------------------

    def whole(self, start: str) -> Query | Multi | Filter:
        if start == "multi":
            built: Query | Multi | Filter = self.multi()
        elif self.peek()[0] == "filter":
            built = self.filter()
        else:
            built = self.query(whole=True)
        self.take("end")
        return built

    def filter(self) -> Filter:
        first = self.take("filter")
        self.take("(")
        op = self.take(*FILTERS)[1]
        self.take(",")
        prop: Query | State | None = None
        if self.peek()[0] in QUERIES:       # a query =? is the prop; one with a bound a state
            mark = self.pos
            prop = self.query()
            if prop.comparison is not None:
                self.pos, prop = mark, None
        if prop is None:
            prop = self.state()
        where = self.state() if self.accept(",") else None
        self.take(")")
        return Filter(text=self.text, op=op, prop=prop, states=where, column=first[2] + 1)

    def multi(self) -> Multi:
        first = self.take("multi")
        self.take("(")
        objectives = [self.query()]
        self.take(",")
        objectives.append(self.query())
        while self.accept(","):
            objectives.append(self.query())
        self.take(")")
        return Multi(text=self.text, objectives=tuple(objectives), column=first[2] + 1)

    def query(self, whole: bool = False) -> Query:
        kind, _, start, _ = self.take(*QUERIES)
        kind = "S" if kind == "LRA" else kind
        reward = None
        if kind == "R" and self.accept("{"):
            reward = _unquote(self.take("string")[1])
            self.take("}")
        direction = self.accept("max", "min")
        comparison, threshold = None, None
        if not self.accept("=?"):
            comparison = self.take("<=", ">=", "<", ">")[1]
            threshold = self.number()
        self.take("[")
        path: Path | Objective | State = (self.path() if kind == "P" else self.objective()
                                          if kind == "R" else self.state())
        end = self.take("]")[3]
        return Query(text=self.text if whole else self.text[start:end], kind=kind,
                     direction=direction[1] if direction else None, comparison=comparison,
                     threshold=threshold, path=path, reward=reward, column=start + 1)

    def time(self) -> int | None:
        op = self.accept("<=", "<")
        if op is None:
            token = self.peek()
            if token[0] in (">=", ">", "["):
                # Storm answers F[a,b] on DTMCs and MDPs: say what is read instead
                raise PropertyError(self.text, token[2] + 1, "a lower step bound (F>=k, F>k, "
                                    "F[a,b]) is not read by rtplan: a step bound is <=k or <k")
            return None
        return self.integer() - (1 if op[1] == "<" else 0)

    def path(self) -> Path:
        if self.accept("F"):
            bound = self.time()
            return Until(Const(True), self.state(), bound)
        if self.accept("G"):
            bound = self.time()
            return Globally(self.state(), bound)
        if self.accept("X"):
            return Next(self.state())
        left = self.state()
        self.take("U")
        bound = self.time()
        return Until(left, self.state(), bound)

    def objective(self) -> Objective:
        if self.accept("C"):
            if self.accept("<="):
                return Cumulative(self.integer())
            return Total()
        if self.accept("I"):
            self.take("=")
            return Instantaneous(self.integer())
        if self.accept("S", "LRA"):
            return LongRun()
        if self.accept("Cdiscount"):
            self.take("=")
            return Discounted(self.number())
        self.take("F")
        return ReachReward(self.state())

    def state(self) -> State:
        out = self.conjunction()
        while self.accept("|"):
            out = Or(out, self.conjunction())
        return out

    def conjunction(self) -> State:
        out = self.negation()
        while self.accept("&"):
            out = And(out, self.negation())
        return out

    def negation(self) -> State:
        if self.peek()[0] in QUERIES:          # a nested query: the states where it holds
            inner = self.query()
            if inner.comparison is None:
                raise PropertyError(self.text, inner.column, "a query inside a state formula "
                                    "needs a bound (P>=0.9 [...], not P=? [...])")
            return Bounded(inner)
        if self.expression is not None and self._expression_here():
            start = self.peek()[2]
            name, self.pos = self.expression(self.text, start)
            return Label(name, start + 1)
        if self.expression is not None and self.peek()[0] == "(":
            saved = self.pos           # a group of state formulas, or an expression's brackets
            try:
                self.take("(")
                grouped = self.state()
                self.take(")")
                return grouped
            except PropertyError:
                self.pos = saved
                start = self.peek()[2]
                name, self.pos = self.expression(self.text, start)
                return Label(name, start + 1)
        token = self.peek()
        if token[0] in _TEMPORAL:
            raise PropertyError(self.text, token[2] + 1, f"{token[1]!r} here makes an LTL "
                                "formula (G F, X X, F a | F b), which rtplan does not read: a "
                                "path formula has one temporal operator, over state formulas")
        kind, value, start, _ = self.take("!", "string", "true", "false", "(")
        if kind == "!":
            return Not(self.negation())
        if kind == "string":
            return Label(_unquote(value), start + 1)
        if kind == "(":
            grouped = self.state()
            self.take(")")
            return grouped
        return Const(kind == "true")

    def _expression_here(self) -> bool:
        start = self.peek()[2]
        found = _EXPRESSION_START.match(self.text, start)
        if found is None:
            return False
        word = found.group()
        if word in _GRAMMAR_WORDS:
            return False
        if word in QUERIES or any(word.startswith(q) and word[len(q):] in ("max", "min")
                                  for q in QUERIES):
            return False
        return True


_TEMPORAL = ("F", "G", "X")        # the tokens of a temporal operator over a state formula
_NAMED = re.compile(r'^\s*"([^"]*)"\s*:\s*')


def split_name(text: str) -> tuple[str | None, str]:
    """A named property's name and its text (``"c2": Pmin=? [...]``, as PRISM's property
    files name them); None where unnamed."""
    found = _NAMED.match(text)
    return (found.group(1), text[found.end():]) if found else (None, text)


def split_properties(text: str) -> list[tuple[str, int, int]]:
    """Properties separated by ``;`` or new lines (``//`` starts a comment to the end of its
    line), each with the line and the column it starts at in ``text`` (both from 1)."""
    out = []
    for number, line in enumerate(text.splitlines() or [""], start=1):
        start = 0
        for part in line.split("//")[0].split(";"):
            if part.strip():
                out.append((part.strip(), number, start + len(part) - len(part.lstrip()) + 1))
            start += len(part) + 1
    return out


def parse_property(text: str) -> Query:
    """One property as a :class:`~rtplan.mdp.props.ast.Query`."""
    query = _parse(text, "start")
    if not isinstance(query, Query):
        raise PropertyError(text, 1, "a filter is a property of its own (parse_any reads it)")
    return query


def parse_any(text: str, expression: ExpressionHook | None = None,
              constant: ConstantHook | None = None) -> Query | Multi | Filter:
    """One property of any form: a query, ``multi(...)`` or ``filter(...)``; ``expression``
    and ``constant``: a PRISM program's hooks for state formulas over its variables and for
    bounds over its constants (see :class:`_Parser`)."""
    return _parse(text, "multi" if is_multi(text) else "start", expression, constant)


def is_multi(text: str) -> bool:
    """Whether ``text`` is a multi-objective query (``multi(...)``)."""
    return text.lstrip().startswith("multi")


def parse_multi(text: str) -> Multi:
    """``multi(q1, q2, ...)`` as a :class:`~rtplan.mdp.props.ast.Multi`: each objective is
    parsed and checked as a property of its own, its text the piece of ``text`` it spans."""
    multi = _parse(text, "multi")
    assert isinstance(multi, Multi)
    return multi


def _parse(text: str, start: str, expression: ExpressionHook | None = None,
           constant: ConstantHook | None = None) -> Query | Multi | Filter:
    built = _Parser(text, expression, constant).whole(start)
    for query in _queries(built):
        _check(query)
    return built


def _queries(built) -> list[Query]:
    """Every query in a parsed property, nested ones too."""
    if isinstance(built, Multi):
        return [q for o in built.objectives for q in _queries(o)]
    if isinstance(built, Filter):
        return [*_queries(built.prop), *(_queries(built.states) if built.states else [])]
    if isinstance(built, Query):
        return [built, *_queries(built.path)]
    if isinstance(built, Bounded):
        return _queries(built.query)
    return [q for child in ("operand", "left", "right", "target")
            if hasattr(built, child) for q in _queries(getattr(built, child))]


def _unquote(token: str) -> str:
    return token[1:-1].replace('\\"', '"')


def _check(q: Query) -> None:
    """What the grammar cannot say: probability bounds in [0, 1], a discount in (0, 1)."""
    if q.kind in ("P", "S") and q.threshold is not None and not 0.0 <= q.threshold <= 1.0:
        what = "probability" if q.kind == "P" else "long-run fraction"
        raise PropertyError(q.text, q.column, f"a {what} bound must lie in [0, 1]")
    if isinstance(q.path, Discounted) and not 0.0 < q.path.gamma < 1.0:
        raise PropertyError(q.text, q.column, "the discount must lie in (0, 1)")
    bound = getattr(q.path, "bound", None)
    if bound is not None and bound < 0:
        raise PropertyError(q.text, q.column, "a time bound must be at least 0")
