"""Storm's explicit DRN format: :func:`write_drn` and :func:`read_drn`.

A DRN file is a header of ``@`` sections, then the model, one state after another::

    @type: MDP                      (or DTMC)
    @value_type: double             (optional; numbers may also be rationals, 1/3)
    @parameters
                                    (empty: rtplan reads no parametric models)
    @reward_models
    R1 rounds                       (names on one line; an unnamed structure is an empty name)
    @nr_states
    2
    @nr_choices                     (optional, as in Storm: where it is given, it is checked)
    3
    @model
    state 0 [0, 1] init             (state id, its reward per structure, its labels;
                                     without the brackets its rewards are 0, as in Storm)
    //[x=0]                         (comments: ignored)
        action go [5, 0]            (a choice: its label, its reward per structure)
            1 : 0.25                (target : probability)
            0 : 3/4

A file compressed by gzip, xz or bzip2 (``model.drn.gz``, as Storm writes and reads it) is
read as its text, whatever its name.

Reading is strict: a CTMC, a Markov automaton, a parametric or interval model, a missing or
unknown section, a malformed line, a state or target out of range, a count that does not match, a
probability outside [0, 1] or a choice whose probabilities do not sum to 1 (within
:data:`ROW_TOLERANCE`: Storm writes 10 significant digits) is a
:class:`~rtplan.mdp.errors.ModelError` naming the file and the line. Nothing is renormalised.

Writing uses Python's shortest round-trip form of every float, so a file rtplan writes reads
back to identical arrays; numbers read from a file are written back as they were read.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from fractions import Fraction
from pathlib import Path
from typing import NoReturn

import numpy as np

from ..core import MDP
from ..errors import ModelError
from ..explicit import NO_LABEL, ExplicitModel, RewardStructure

ROW_TOLERANCE = 1e-6        # Storm's own default precision; its files round to 10 digits
HEADER = ("type", "value_type", "parameters", "placeholders", "reward_models", "nr_states",
          "nr_choices", "model")
_SPACE = re.compile(r"\s")
_LABEL = re.compile(r'"([^"]*)"|([^\s"]+)')


# -- writing -------------------------------------------------------------------------------------

def _number(x: float) -> str:
    value = float(x)
    return repr(value + 0.0) if value != int(value) or abs(value) >= 1e16 else str(int(value))


def _label(name: str) -> str:
    return f'"{name}"' if _SPACE.search(name) else name


def write_drn(model: ExplicitModel, header: str = "",
              observations: np.ndarray | None = None) -> str:
    """The model as DRN text. Labels are the MDP's, with ``init`` on the initial state; as
    Storm writes them, a label with white space in it is quoted, and one with a quotation
    mark cannot be written; reward-structure names and choice labels hold no white space.
    With ``observations`` (an id per state) it is a POMDP (``@type: POMDP``), each state's
    observation in braces after its id (``state 3 {2} [...]``), as Storm reads it."""
    mdp = model.mdp
    if observations is not None and np.shape(observations) != (mdp.n_states,):
        raise ValueError("a POMDP's observations are one id per state")
    for name in mdp.labels:
        if '"' in name or not name.strip():
            raise ValueError(f"label {name!r} cannot be written in DRN")
    for name in list(model.rewards) + list(mdp.action_names):
        if _SPACE.search(name):
            raise ValueError(f"{name!r} cannot be written in DRN (it holds white space)")
    labels = dict(mdp.labels)
    init = np.zeros(mdp.n_states, dtype=bool)
    init[mdp.initial] = True
    labels["init"] = init
    names = sorted(labels)
    marks = np.array([labels[n] for n in names]).T if names else np.zeros((mdp.n_states, 0))
    structures = list(model.rewards.values())
    state_rewards = np.array([s.state if s.state is not None else np.zeros(mdp.n_states)
                              for s in structures]).T.reshape(mdp.n_states, len(structures))
    choice_rewards = np.array([s.choice if s.choice is not None else np.zeros(mdp.n_rows)
                               for s in structures]).T.reshape(mdp.n_rows, len(structures))
    out = [f"// {line}" for line in header.splitlines()]
    kind = "POMDP" if observations is not None else model.kind.upper()
    out += [f"@type: {kind}", "@value_type: double", "@parameters", "",
            "@reward_models", "".join(f"{name} " for name in model.rewards),
            "@nr_states", str(mdp.n_states),
            "@nr_choices", str(mdp.n_rows), "@model"]
    has_rewards = bool(structures)
    for s in range(mdp.n_states):
        line = f"state {s}"
        if observations is not None:
            line += f" {{{int(observations[s])}}}"
        if has_rewards:
            line += " [" + ", ".join(map(_number, state_rewards[s])) + "]"
        held = [_label(names[i]) for i in np.flatnonzero(marks[s])]
        out.append(" ".join([line, *held]))
        for r in range(mdp.row_start[s], mdp.row_start[s + 1]):
            line = f"\taction {model.choice_label(r)}"
            if has_rewards:
                line += " [" + ", ".join(map(_number, choice_rewards[r])) + "]"
            out.append(line)
            for j in range(mdp.indptr[r], mdp.indptr[r + 1]):
                out.append(f"\t\t{mdp.indices[j]} : {_number(mdp.data[j])}")
    return "\n".join(out) + "\n"


# -- reading -------------------------------------------------------------------------------------

class _Lines:
    """The file's lines with their numbers, comments and blank lines skipped (a blank line
    matters only as the empty list of @parameters or @reward_models, read by position)."""

    def __init__(self, text: str, source: str):
        self.source = source
        self.lines = [(i + 1, line.rstrip("\r\n")) for i, line in enumerate(text.splitlines())]
        self.at = 0

    def fail(self, number: int, fault: str) -> NoReturn:
        raise ModelError(self.source, f"line {number}", fault)

    def next(self, keep_blank: bool = False) -> tuple[int, str] | None:
        while self.at < len(self.lines):
            number, line = self.lines[self.at]
            self.at += 1
            if line.lstrip().startswith("//"):
                continue
            if line.strip() or keep_blank:
                return number, line
        return None


_DECIMAL = re.compile(r"[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?")
_FRACTION = re.compile(r"[+-]?\d+/\d+")


def _read_number(text: str) -> float | None:
    """A decimal (``0.25``, ``1e-3``) or a fraction of integers (``1/3``), rounded to the
    nearest float (float() of a decimal is correctly rounded, as a Fraction's conversion
    is); None for anything else, ``nan``, ``inf`` and ``1/0`` included."""
    if _DECIMAL.fullmatch(text):
        return float(text)
    if _FRACTION.fullmatch(text):
        numerator, denominator = text.split("/")
        if int(denominator) != 0:
            try:
                return float(Fraction(int(numerator), int(denominator)))
            except OverflowError:                  # beyond any float: not finite
                return float("inf")
    return None


def _probability(text: str, number: int, lines: _Lines) -> float:
    value = _read_number(text.strip())
    if value is None:
        lines.fail(number, f"{text.strip()!r} is not a probability (a number or a fraction)")
    return value


def _check_probability(value: float, number: int, lines: _Lines) -> None:
    # a merged entry may exceed 1 by rounding (1.0000000000000002): not by more
    if not 0.0 <= value <= 1.0 + ROW_TOLERANCE:
        lines.fail(number, f"probability {value!r} is not in [0, 1]")


def _rewards(text: str | None, count: int, number: int, lines: _Lines) -> list[float]:
    if text is None:                # as in Storm: no brackets, no reward on this line
        return [0.0] * count
    parts = [p for p in text.split(",")] if text.strip() else []
    if len(parts) != count:
        lines.fail(number, f"has {len(parts)} rewards, the file declares {count} reward "
                   "structures")
    out = []
    for p in parts:
        value = _read_number(p.strip())
        if value is None:
            lines.fail(number, f"reward {p.strip()!r} is not a number")
        if not np.isfinite(value):
            lines.fail(number, f"reward {p.strip()!r} is not finite")
        out.append(value)
    return out


# what reading holds at least per declared state and choice (a choice has at least one
# entry): each line of the file as it is read (~150 bytes), the rows' and entries' values
# while they are collected, then their arrays. Measured: 363 bytes per entry on the bundled
# model's export (16 entries a choice), so a choice of one entry needs at least 400
BYTES_PER_STATE, BYTES_PER_REWARD, BYTES_PER_CHOICE = 200, 8, 400


def _check_size(n_states: int, n_choices: int | None, n_rewards: int, line: int, lines: _Lines,
                memory: int | None) -> None:
    """Refuse, before anything is allocated, counts whose model would not fit in ``memory``
    bytes (None: no limit); without ``n_choices`` (not declared), one choice a state."""
    choices = n_states if n_choices is None else n_choices
    need = n_states * (BYTES_PER_STATE + BYTES_PER_REWARD * n_rewards) + \
        choices * (BYTES_PER_CHOICE + BYTES_PER_REWARD * n_rewards)
    have = memory
    if have is not None and need > have:
        counts = f"@nr_states {n_states}" + ("" if n_choices is None else
                                             f" and @nr_choices {n_choices}")
        lines.fail(line, f"{counts} need at least {need / 2**30:.1f} GiB of memory to read; "
                   f"this machine has {have / 2**30:.1f} GiB available")


_STATE = re.compile(r"^state\s+(\d+)\s*(?:\[([^\]]*)\])?\s*(.*)$")
_ACTION = re.compile(r"^action\s+(\S+)\s*(?:\[([^\]]*)\])?\s*$")
_ENTRY = re.compile(r"^(\d+)\s*:\s*(\S+)\s*$")
_DECIMAL_ENTRY = re.compile(rf"^(\d+)\s*:\s*({_DECIMAL.pattern})\s*$")


def _labels(text: str, number: int, lines: _Lines) -> list[str]:
    """A state's labels: words, or quoted where they hold white space (as Storm writes)."""
    out, at = [], 0
    while (at := len(text) - len(text[at:].lstrip())) < len(text):
        m = _LABEL.match(text, at)
        if m is None or (m.end() < len(text) and not text[m.end()].isspace()):
            lines.fail(number, f"cannot read the labels {text.strip()[:60]!r} (a label is a "
                       "word, or quoted where it holds white space)")
        out.append(m.group(1) if m.group(1) is not None else m.group(2))
        at = m.end()
    return out


@dataclass(frozen=True)
class _Header:
    """What the header declares, with the line of each declaration (for its faults)."""

    kind: str                       # "mdp" or "dtmc"
    type_line: int
    reward_names: list[str]
    n_states: int
    states_line: int
    n_choices: int | None           # None: not declared (Storm reads such files too)
    choices_line: int
    model_line: int


def _read_header(lines: _Lines, memory: int | None) -> _Header:
    """The sections up to @model, checked: what rtplan reads, and counts that fit ``memory``."""
    header: dict[str, tuple[str, int]] = {}      # section -> (its value, its line)
    first = lines.next()
    while first is not None and first[1].startswith("@") and "model" not in header:
        number, line = first
        key, _, rest = line[1:].partition(":")
        key = key.strip()
        if key not in HEADER:
            lines.fail(number, f"unknown section @{key}")
        if key in ("type", "value_type"):
            header[key] = (rest.strip(), number)
        elif key in ("parameters", "placeholders", "reward_models"):
            nxt = lines.next(keep_blank=True)
            value = "" if nxt is None or nxt[1].startswith("@") else nxt[1]
            if nxt is not None and nxt[1].startswith("@"):
                lines.at -= 1
            header[key] = (value, number)
        elif key in ("nr_states", "nr_choices"):
            nxt = lines.next()
            if nxt is None or not nxt[1].strip().isdigit():
                lines.fail(number, f"@{key} needs a count on the next line")
            header[key] = (nxt[1].strip(), number)
        else:
            header["model"] = ("", number)
            break
        first = lines.next()
    if not lines.lines:
        lines.fail(1, "the file is empty (a DRN file starts with its header, @type: MDP)")
    missing_at = first[0] if first else len(lines.lines)
    if "type" not in header:
        lines.fail(missing_at, "the header has no @type")
    # the model's kind first: a CTMC's header is complete without what an MDP's needs
    kind, type_line = header["type"]
    if kind.upper() not in ("MDP", "DTMC"):
        lines.fail(type_line, f"@type {kind} is not read by rtplan (an MDP or a DTMC is)")
    value_type = header.get("value_type", ("double", 0))
    if value_type[0].lower() not in ("double", "rational", ""):
        lines.fail(value_type[1], f"@value_type {value_type[0]} is not read by rtplan (double "
                   "or rational is; parametric and interval models are not)")
    for key in ("nr_states", "model"):
        if key not in header:
            lines.fail(missing_at, f"the header has no @{key}")
    for key in ("parameters", "placeholders"):
        if key in header and header[key][0].strip():
            lines.fail(header[key][1], f"@{key} {header[key][0].strip()}: a parametric "
                       "model, which rtplan does not read")
    # as Storm writes it: every name followed by one space (so an unnamed one is just a space)
    written = header.get("reward_models", ("", 0))[0]
    names_line = written[:-1] if written.endswith(" ") else written
    reward_names = names_line.split(" ") if written else []
    if len(set(reward_names)) != len(reward_names):
        lines.fail(header["reward_models"][1], "a reward structure is named twice")
    declared = _Header(kind=kind.lower(), type_line=type_line, reward_names=reward_names,
                       n_states=int(header["nr_states"][0]), states_line=header["nr_states"][1],
                       n_choices=int(header["nr_choices"][0]) if "nr_choices" in header else None,
                       choices_line=header.get("nr_choices", ("", 0))[1],
                       model_line=header["model"][1])
    _check_size(declared.n_states, declared.n_choices, len(reward_names), declared.states_line,
                lines, memory)
    return declared


class _Body:
    """The states, choices and entries after @model, collected line by line and checked as
    they come: states in order and declared, every choice's probabilities summing to 1."""

    def __init__(self, header: _Header, lines: _Lines):
        self.header, self.lines = header, lines
        n_states, n_rewards = header.n_states, len(header.reward_names)
        self.state_rewards = np.zeros((n_states, n_rewards))
        self.labels: dict[str, np.ndarray] = {}
        self.row_state: list[int] = []
        self.row_action: list[int] = []
        self.row_rewards: list[list[float]] = []
        self.entry_row: list[int] = []
        self.entry_target: list[int] = []
        self.entry_prob: list[float] = []
        self.action_ids: dict[str, int] = {}
        self.state, self.state_line, self.state_rows = -1, 0, 0
        self.row, self.row_line = -1, 0
        self.sums: list[float] = []

    def read(self) -> None:
        """Every line of the body, then the checks of the whole."""
        lines = self.lines
        while (item := lines.next()) is not None:
            number, raw = item
            line = raw.strip()
            if m := _DECIMAL_ENTRY.match(line):  # most lines: tried first, read directly
                self.new_entry(int(m[1]), float(m[2]), number)
            elif m := _ENTRY.match(line):
                self.new_entry(int(m[1]), _probability(m[2], number, lines), number)
            elif m := _ACTION.match(line):
                self.new_choice(m, number)
            elif m := _STATE.match(line):
                self.new_state(m, number)
            else:
                lines.fail(number, f"cannot read {line[:60]!r} (expected 'state', 'action' or "
                           "'target : probability')")
        self.close_choice()
        header = self.header
        if self.state + 1 != header.n_states:
            lines.fail(header.states_line, f"@nr_states says {header.n_states}, the model lists "
                       f"{self.state + 1}")
        self.close_state()
        if header.n_choices is not None and len(self.row_state) != header.n_choices:
            lines.fail(header.choices_line, f"@nr_choices says {header.n_choices}, the model "
                       f"lists {len(self.row_state)}")
        if "init" not in self.labels or self.labels["init"].sum() != 1:
            lines.fail(header.model_line, "exactly one state must carry the label init")
        rows = np.bincount(np.array(self.row_state, dtype=np.int64), minlength=header.n_states)
        if header.kind == "dtmc" and np.any(rows != 1):
            lines.fail(header.type_line, "a DTMC needs exactly one choice per state")

    def close_choice(self) -> None:
        if self.row >= 0 and (not self.sums or abs(sum(self.sums) - 1.0) > ROW_TOLERANCE):
            self.lines.fail(self.row_line, f"the choice's probabilities sum to "
                            f"{sum(self.sums)!r}, not 1 (tolerance {ROW_TOLERANCE:g}; rtplan "
                            "does not renormalise)")

    def close_state(self) -> None:
        if self.state >= 0 and self.state_rows == 0:
            self.lines.fail(self.state_line, f"state {self.state} has no choice")

    def new_state(self, m: re.Match, number: int) -> None:
        self.close_choice()
        self.row, self.sums = -1, []
        self.close_state()
        n_states = self.header.n_states
        if int(m[1]) != self.state + 1:
            self.lines.fail(number, f"state {m[1]} out of order (expected state "
                            f"{self.state + 1}: states are listed 0, 1, 2, ...)")
        self.state, self.state_line, self.state_rows = int(m[1]), number, 0
        if self.state >= n_states:
            self.lines.fail(number, f"state {self.state} is beyond @nr_states {n_states}")
        self.state_rewards[self.state] = _rewards(m[2], len(self.header.reward_names), number,
                                                  self.lines)
        for name in _labels(m[3], number, self.lines):
            self.labels.setdefault(name, np.zeros(n_states, dtype=bool))[self.state] = True

    def new_choice(self, m: re.Match, number: int) -> None:
        self.close_choice()
        if self.state < 0:
            self.lines.fail(number, "an action before the first state")
        label = m[1]
        action = -1 if label == NO_LABEL else self.action_ids.setdefault(label,
                                                                         len(self.action_ids))
        self.row, self.row_line, self.sums = len(self.row_state), number, []
        self.state_rows += 1
        self.row_state.append(self.state)
        self.row_action.append(action)
        self.row_rewards.append(_rewards(m[2], len(self.header.reward_names), number,
                                         self.lines))

    def new_entry(self, target: int, p: float, number: int) -> None:
        if self.row < 0:
            self.lines.fail(number, "a transition outside a choice")
        if target >= self.header.n_states:
            self.lines.fail(number, f"target {target} is beyond @nr_states "
                            f"{self.header.n_states}")
        _check_probability(p, number, self.lines)
        self.sums.append(p)
        self.entry_row.append(self.row)
        self.entry_target.append(target)
        self.entry_prob.append(p)

    def model(self, source: str) -> ExplicitModel:
        """The explicit model of what was read."""
        header = self.header
        labels = dict(self.labels)
        initial = int(np.flatnonzero(labels.pop("init"))[0])
        mdp = MDP.from_rows(np.array(self.row_state, dtype=np.int64),
                            np.array(self.row_action, dtype=np.int64),
                            np.array(self.entry_row, dtype=np.int64),
                            np.array(self.entry_target, dtype=np.int64),
                            np.array(self.entry_prob), np.zeros(len(self.entry_prob)),
                            header.n_states, gamma=1.0, initial=initial, labels=labels,
                            action_names=tuple(self.action_ids), row_tolerance=ROW_TOLERANCE)
        n_rewards = len(header.reward_names)
        choice_rewards = np.array(self.row_rewards).reshape(len(self.row_state), n_rewards)
        rewards = {name: RewardStructure(
            state=self.state_rewards[:, i] if np.any(self.state_rewards[:, i]) else None,
            choice=choice_rewards[:, i] if np.any(choice_rewards[:, i]) else None)
            for i, name in enumerate(header.reward_names)}
        return ExplicitModel(mdp=mdp, rewards=rewards, kind=header.kind, source=source)


def read_drn(text: str, source: str | Path = "<drn>", memory: int | None = None
             ) -> ExplicitModel:
    """Parse DRN text (see the module docstring) into an :class:`ExplicitModel`; counts whose
    model would need more than ``memory`` bytes (None: no limit) are refused before anything
    is allocated.

    Raises
    ------
    ModelError
        At the first fault, naming ``source`` and the line.
    """
    lines = _Lines(text, str(source))
    body = _Body(_read_header(lines, memory), lines)
    body.read()
    return body.model(str(source))


def load_drn(path: str | Path, memory: int | None = None) -> ExplicitModel:
    """Read a DRN file (a regular file: a FIFO or device is refused; plain, or compressed by
    gzip, xz or bzip2), as :func:`read_drn`."""
    from .text import read_text
    return read_drn(read_text(Path(path), compressed=True), path, memory)
