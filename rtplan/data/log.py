"""Session logs: one CSV row per robot action, read and checked against the rules of a model.

The format (a header, then rows; lines starting with ``#`` are comments)::

    session,step,trigger,state,action,outcome,next_state,reward
    0,0,1,NR-Neu-No,easy,,NR-Pos-No,
    0,4,1,RR-Pos-Yes,choice,change,NR-Neu-No,

* ``session``: a whole number; a session's rows are consecutive, ``step`` 0, 1, 2, ...;
* ``trigger``: the memory trigger, 1 at the start and one more after each ``change``;
* ``state``, ``next_state``: a PwD state by name (``NR-Neu-No``) or index form
  (``"[0, 0, 0]"``); ``next_state`` is the next row's state within the session, and empty
  after ``stop`` and where the log does not say (the paper's last step);
* ``action``: a learnable action of the model, or its forced one (``choice``), which must be
  due (``choice_after`` bad moments in a row) exactly where it stands;
* ``outcome``: ``stop``, ``continue`` or ``change`` on choice rows, empty otherwise;
* ``reward``: a number, or empty when the log does not record it.

The paper's Table 2 is such a log (``rtplan/model/bundled/yuan2021_table2.csv``). Every fault
is a :class:`~rtplan.mdp.errors.ModelError` naming the file, the line and the kind of fault.
"""

from __future__ import annotations

import csv
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..mdp.errors import ModelError
from ..model import CHOICE_OUTCOMES, PwdModel

COLUMNS = ("session", "step", "trigger", "state", "action", "outcome", "next_state", "reward")


@dataclass(frozen=True, eq=False)
class SessionLog:
    """A checked log as columns (one entry per row, in file order).

    Attributes
    ----------
    session, step, trigger : ndarray of int
    state, next_state : ndarray of int
        PwD state indices in the model's order (``next_state`` -1 where empty).
    action : ndarray of int
        A learnable action's index, or ``n_actions`` for the forced choice.
    outcome : ndarray of int
        :class:`~rtplan.model.ChoiceOutcome` on choice rows, -1 elsewhere.
    k : ndarray of int
        The run of bad moments before the row's action (as the model counts it).
    reward : ndarray of float
        NaN where not recorded.
    line : ndarray of int
        The file line of each row, for messages.
    skipped : dict
        With ``read_log(..., skip_bad=True)``: the faulty rows left out, by kind.
    """

    session: np.ndarray
    step: np.ndarray
    trigger: np.ndarray
    state: np.ndarray
    action: np.ndarray
    outcome: np.ndarray
    next_state: np.ndarray
    k: np.ndarray
    reward: np.ndarray
    line: np.ndarray
    skipped: dict[str, int] = field(default_factory=dict)


FAULT_KINDS = ("bad row", "bad number", "unknown state", "unknown action", "bad outcome",
               "unknown next_state", "bad trigger", "bad session", "bad step", "bad next_state",
               "bad choice")


def read_log(path: str | Path, model: PwdModel, skip_bad: bool = False) -> SessionLog:
    """Read a session log and check it against a model's rules, on whole columns.

    Each row is judged against its neighbours as written, so a row next to a faulty one can be
    faulty too (a step that does not follow).

    Parameters
    ----------
    path : str or Path
        The log (CSV: session, step, trigger, state, action, outcome, next_state, reward).
    model : PwdModel
        The model whose states, actions and rules the log must follow.
    skip_bad : bool
        Leave the faulty rows out, counted by kind in :attr:`SessionLog.skipped`, instead of
        raising.

    Returns
    -------
    SessionLog

    Raises
    ------
    ModelError
        Naming the file, the first faulty row's line and what is wrong.
    """
    from ..mdp.io.text import read_text
    source = str(path)
    data, starts, ends = _lines(read_text(Path(path)))
    blank = starts == ends
    first_byte = data[np.minimum(starts, max(data.size - 1, 0))]
    kept = np.flatnonzero(~blank & (first_byte != ord("#")))
    if not kept.size:
        raise ModelError(source, "line 1", "the log is empty (a log starts with its header, "
                         + ",".join(COLUMNS) + ")")
    header = data[starts[kept[0]]:ends[kept[0]]].tobytes().decode()
    if [c.strip() for c in next(csv.reader([header]))] != list(COLUMNS):
        raise ModelError(source, f"line {kept[0] + 1}", "header: must be " + ",".join(COLUMNS))
    body = kept[1:]
    if not body.size:
        raise ModelError(source, f"line {kept[0] + 1}", "the log has no rows after its header")
    line = body + 1
    raw, fields = _split(data, starts[body], ends[body])
    width = len(COLUMNS)
    faults = _Faults(len(body))
    faults.add("bad row", fields != width,
               lambda i: f"has {fields[i]} fields, expected {width}")
    checked = _columns(model, raw, faults)
    _check_sequence(model, checked, faults)
    keep = faults.keep(source, line, skip_bad)
    return SessionLog(**{name: col[keep] for name, col in checked.items()}, line=line[keep],
                      skipped=faults.counts())


class _Faults:
    """Per row, the first fault found, in the order the checks run; each kind is one of
    :data:`FAULT_KINDS`."""

    def __init__(self, n: int):
        self.first = np.full(n, -1)                   # per row: its fault's index, or -1
        self.found: list[tuple[str, Callable[[int], str]]] = []   # (kind, message of row i)

    def add(self, kind: str, where: np.ndarray, message: Callable[[int], str]) -> None:
        assert kind in FAULT_KINDS, kind
        self.first[where & (self.first < 0)] = len(self.found)
        self.found.append((kind, message))

    def keep(self, source: str, line: np.ndarray, skip: bool) -> np.ndarray:
        bad = self.first >= 0
        if bad.any() and not skip:
            i = int(np.argmax(bad))
            kind, message = self.found[self.first[i]]
            raise ModelError(source, f"line {line[i]}", f"{kind}: {message(i)}")
        return ~bad

    def counts(self) -> dict[str, int]:
        out: dict[str, int] = {}
        for code, n in zip(*np.unique(self.first[self.first >= 0], return_counts=True),
                           strict=True):
            kind = self.found[int(code)][0]
            out[kind] = out.get(kind, 0) + int(n)
        return out


WIDEST_FIELD = 64        # bytes: a column of wider fields is read by the csv module
_SPACE = np.frombuffer(b" \t", dtype=np.uint8)


def _lines(text: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The text's bytes and each line's start and end (a line end of \\r\\n, \\n or \\r; trailing
    whitespace dropped, and leading whitespace, so that an indented comment is one)."""
    if "\r" in text:
        text = text.replace("\r\n", "\n").replace("\r", "\n")
    # a newline after the last line; if the text had one, the empty line it makes is skipped
    # with the blank lines
    data = np.frombuffer((text + "\n").encode(), dtype=np.uint8)
    ends = np.flatnonzero(data == ord("\n"))
    starts = np.concatenate([[0], ends[:-1] + 1])
    starts, ends = _strip(np.isin(data, _SPACE), starts, ends)
    return data, starts, ends


def _strip(space: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The spans ``lo:hi`` without the blanks (``space``, per byte) at either end: one blank
    off each side per pass, few passes in practice."""
    while space.any():
        lead = (lo < hi) & space[np.minimum(lo, space.size - 1)]
        trail = (hi > lo) & space[np.maximum(hi - 1, 0)]
        if not (lead.any() or trail.any()):
            break
        lo, hi = lo + lead, hi - trail
    return lo, hi


def _split(data: np.ndarray, starts: np.ndarray,
           ends: np.ndarray) -> tuple[dict[str, np.ndarray], np.ndarray]:
    """The rows' fields as one byte-string array per column (stripped; empty in a row of the
    wrong width) and each row's number of fields.

    Without quotes in the rows, the fields are cut out of the file's bytes at the commas,
    column by column; with quotes (or a field wider than :data:`WIDEST_FIELD`), the csv
    module reads row by row."""
    width = len(COLUMNS)
    quoted = np.flatnonzero(data == ord('"'))
    inside = np.searchsorted(quoted, ends) - np.searchsorted(quoted, starts)
    fast = _split_bytes(data, starts, ends, width) if not inside.any() else None
    if fast is not None:
        return fast
    texts = [data[a:b].tobytes().decode() for a, b in zip(starts, ends, strict=True)]
    cells = list(csv.reader(texts))
    fields = np.array([len(c) for c in cells], dtype=np.int64)
    rows = [c if len(c) == width else [""] * width for c in cells]
    columns = [np.array([v.strip().encode() for v in col], dtype=bytes)
               for col in zip(*rows, strict=True)] if rows \
        else [np.zeros(0, dtype="S1")] * width
    return dict(zip(COLUMNS, columns, strict=True)), fields


def _split_bytes(data: np.ndarray, starts: np.ndarray, ends: np.ndarray,
                 width: int) -> tuple[dict[str, np.ndarray], np.ndarray] | None:
    """:func:`_split` without quotes: each field located between the commas of its row and
    copied into a fixed-width byte-string column; None if a field is wider than
    :data:`WIDEST_FIELD`."""
    n = starts.size
    commas = np.flatnonzero(data == ord(","))
    first = np.searchsorted(commas, starts)
    fields = np.searchsorted(commas, ends) - first + 1
    ok = fields == width
    cut = np.empty((n, width + 1), dtype=np.int64)      # field j: cut[j] + 1 .. cut[j + 1]
    cut[:, 0], cut[:, width] = starts - 1, ends
    if commas.size:
        inner = np.where(ok, first, 0)[:, None] + np.arange(width - 1)
        cut[:, 1:width] = commas[np.minimum(inner, commas.size - 1)]
    cut[~ok] = (starts - 1)[~ok, None]                  # a bad row: every field empty
    space = np.isin(data, _SPACE)
    columns = {}
    for j, name in enumerate(COLUMNS):
        lo, hi = _strip(space, cut[:, j] + 1, np.maximum(cut[:, j + 1], cut[:, j] + 1))
        size = hi - lo
        widest = max(int(size.max(initial=0)), 1)
        if widest > WIDEST_FIELD:
            return None
        index: type = np.int32 if data.size < 2**31 - WIDEST_FIELD else np.int64
        offsets: np.ndarray = np.arange(widest, dtype=index)
        at = lo.astype(index)[:, None] + offsets[None, :]
        matrix = np.take(data, at, mode="clip")
        matrix[offsets[None, :] >= size.astype(index)[:, None]] = 0
        columns[name] = np.ascontiguousarray(matrix).view(f"S{widest}").ravel()
    return columns, fields


def _whole(values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Whole numbers and where a value is none (those read as 0)."""
    try:
        return values.astype(np.int64), np.zeros(len(values), dtype=bool)
    except (ValueError, OverflowError):
        out = np.zeros(len(values), dtype=np.int64)
        bad = np.zeros(len(values), dtype=bool)
        for i, v in enumerate(values):
            try:
                out[i] = int(v)
            except (ValueError, OverflowError):
                bad[i] = True
        return out, bad


def _codes(values: np.ndarray, table: dict[str, int]) -> np.ndarray:
    """Each value's code in ``table`` (-1 where absent), one comparison per key."""
    out = np.full(len(values), -1, dtype=np.int64)
    for key, code in table.items():
        out[values == key.encode()] = code
    return out


def _columns(model: PwdModel, raw: dict[str, np.ndarray], faults: _Faults) -> dict:
    """Each column read and checked on its own."""
    n = len(raw["session"])
    ints = {}
    for name in ("session", "step", "trigger"):
        ints[name], bad = _whole(raw[name])

        def message(i: int, name: str = name) -> str:
            return f"{name} {_text(raw[name][i])!r} is not a whole number"
        faults.add("bad number", bad, message)

    def states(column: str) -> np.ndarray:
        codes = _codes(raw[column], {name: i for i, name in enumerate(model.state_names)})
        for v in np.unique(raw[column][codes < 0]):       # the index form, or no state
            try:
                codes[raw[column] == v] = model.state_index(v.decode())
            except (ValueError, UnicodeDecodeError):
                pass
        return codes

    state = states("state")
    faults.add("unknown state", state < 0,
               lambda i: _parse_error(model, _text(raw["state"][i])))
    actions = {a: i for i, a in enumerate(model.actions)}
    actions[model.forced_action] = model.n_actions
    action = _codes(raw["action"], actions)
    faults.add("unknown action", action < 0,
               lambda i: f"{_text(raw['action'][i])!r} (the model has {', '.join(actions)})")
    forced = action == model.n_actions
    outcome = _codes(raw["outcome"], {o: i for i, o in enumerate(CHOICE_OUTCOMES)})
    given = raw["outcome"] != b""
    faults.add("bad outcome", (action >= 0) & (forced != given),
               lambda i: "a choice row needs stop, continue or change; another row none"
               if forced[i] else f"{_text(raw['outcome'][i])!r} on a row that is no choice")
    faults.add("bad outcome", forced & given & (outcome < 0),
               lambda i: f"{_text(raw['outcome'][i])!r} (stop, continue or change)")
    outcome = np.where(forced, outcome, -1)
    next_given = raw["next_state"] != b""
    next_state = np.where(next_given, states("next_state"), -1)
    faults.add("unknown next_state", next_given & (next_state < 0),
               lambda i: _parse_error(model, _text(raw["next_state"][i])))
    reward = np.full(n, np.nan)
    bad_reward = np.zeros(n, dtype=bool)
    given_reward = raw["reward"] != b""
    try:
        reward[given_reward] = raw["reward"][given_reward].astype(float)
    except ValueError:
        for i in np.flatnonzero(given_reward):
            try:
                reward[i] = float(raw["reward"][i])
            except ValueError:
                bad_reward[i] = True
    faults.add("bad number", bad_reward,
               lambda i: f"reward {_text(raw['reward'][i])!r} is not a number")
    faults.add("bad number", given_reward & ~np.isfinite(reward) & ~bad_reward,
               lambda i: f"reward {_text(raw['reward'][i])!r} is not finite (leave it empty "
                         "where the log does not record it)")
    M = model.episode.max_triggers
    trigger = ints["trigger"]
    faults.add("bad trigger", (trigger < 1) | (trigger > M),
               lambda i: f"{trigger[i]} is not in 1..{M}")
    return {"session": ints["session"], "step": ints["step"], "trigger": trigger,
            "state": state, "action": action, "outcome": outcome, "next_state": next_state,
            "reward": reward}


def _text(value) -> str:
    return bytes(value).decode(errors="replace")


def _parse_error(model: PwdModel, text: str) -> str:
    try:
        model.state_index(text)
    except ValueError as exc:
        return str(exc)
    return f"{text!r} is not a state of the model"


def _check_sequence(model: PwdModel, c: dict, faults: _Faults) -> None:
    """The rules that link a row to the one before it, on whole columns; adds ``k``."""
    n = len(c["session"])
    K = model.episode.choice_after
    stop, keep_on, change = (CHOICE_OUTCOMES.index(o) for o in ("stop", "continue", "change"))
    forced = c["action"] == model.n_actions
    outcome, next_state, state = c["outcome"], c["next_state"], c["state"]
    first = np.ones(n, dtype=bool)
    first[1:] = c["session"][1:] != c["session"][:-1]
    # a session's rows are consecutive: its id may not come back after another session's
    starts = np.flatnonzero(first)
    _, earliest = np.unique(c["session"][starts], return_index=True)
    back = np.ones(starts.size, dtype=bool)
    back[earliest] = False
    again = np.zeros(n, dtype=bool)
    again[starts[back]] = True
    faults.add("bad session", again,
               lambda i: f"session {c['session'][i]} comes back after other sessions (a "
                         "session's rows are consecutive)")
    faults.add("bad step", first & ((c["step"] != 0) | (c["trigger"] != 1)),
               lambda i: f"a session starts at step 0, trigger 1 (not step {c['step'][i]}, "
                         f"trigger {c['trigger'][i]})")
    ended = forced & (outcome == stop)
    follows = ~first
    prev = np.maximum(np.arange(n) - 1, 0)                  # the row before (where follows)
    faults.add("bad step", follows & ended[prev],
               lambda i: f"session {c['session'][i]} goes on after it stopped")
    faults.add("bad step", follows & (c["step"] != c["step"][prev] + 1),
               lambda i: f"step {c['step'][i]} does not follow step {c['step'][prev[i]]}")
    faults.add("bad next_state", follows & (next_state[prev] != state),
               lambda i: f"the previous row's next_state is not this row's state "
                         f"{model.states[state[i]].name}")
    expected_trigger = c["trigger"][prev] + (forced[prev] & (outcome[prev] == change))
    faults.add("bad trigger", follows & (c["trigger"] != expected_trigger),
               lambda i: f"{c['trigger'][i]} (expected {expected_trigger[i]})")
    # the run of bad moments after each row (what the next row starts with): it grows by one
    # over each learnable action into a bad moment and restarts at a good one; after the
    # choice it is 1 (continue) or 0. One scan: the value at the last restart plus the rows
    # since.
    bad_next = (next_state >= 0) & model.masks()["bad"][np.maximum(next_state, 0)]
    restart = forced | ~bad_next | first
    base = np.where(forced, (outcome == keep_on).astype(np.int64), bad_next.astype(np.int64))
    index = np.arange(n)
    last = np.maximum.accumulate(np.where(restart, index, 0)) if n else index
    after = base[last] + (index - last)
    k = np.where(first, 0, after[prev])
    faults.add("bad choice", forced != (k == K),
               lambda i: f"the choice is due after {K} bad moments in a row; here the run is "
                         f"{k[i]}")
    faults.add("bad next_state", ended & (next_state >= 0),
               lambda i: "a session that stops has no next state")
    # where a change may lead (under any kind the robot may offer)
    to_pwd, to_prob = (np.concatenate(a, axis=1) for a in
                       zip(*(model.change_distribution(o) for o in model.offered()),
                           strict=True))
    allowed = np.zeros((model.n_states, model.n_states), dtype=bool)
    allowed[np.repeat(np.arange(model.n_states), to_pwd.shape[1]), to_pwd.ravel()] = \
        to_prob.ravel() > 0
    changed = forced & (outcome == change) & (next_state >= 0)
    faults.add("bad next_state", changed & ~allowed[np.maximum(state, 0),
                                                     np.maximum(next_state, 0)],
               lambda i: "a change of picture restarts at " + " or ".join(
                   model.states[t].name for t, p in zip(to_pwd[state[i]], to_prob[state[i]],
                                                        strict=True) if p > 0))
    faults.add("bad next_state", forced & (outcome == keep_on) & (next_state >= 0)
               & (next_state != state),
               lambda i: "continue stays in the same state")
    c["k"] = k


def counted_rows(model: PwdModel, log: SessionLog) -> tuple[np.ndarray, np.ndarray]:
    """The rows a log tells something by: transitions (a learnable action with its next
    state) and choices (the forced action with its outcome), as two masks."""
    return ((log.action < model.n_actions) & (log.next_state >= 0),
            log.action == model.n_actions)


def log_likelihood(model: PwdModel, log: SessionLog) -> float:
    """``sum log P(next_state | state, action)`` over the logged transitions of learnable
    actions, plus ``log P(outcome | state)`` over the choice rows (rows without a next state
    and not a choice, the last of a session, count nothing)."""
    learnable, forced = counted_rows(model, log)
    p = model.transitions[log.action[learnable], log.state[learnable],
                          log.next_state[learnable]]
    q = model.choice[log.state[forced], log.outcome[forced]]
    with np.errstate(divide="ignore"):
        return float(np.log(p).sum() + np.log(q).sum())
