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
is a :class:`~rtplan.errors.ModelError` naming the file, the line and the kind of fault.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path
from typing import NoReturn

import numpy as np

from ..errors import ModelError
from ..model import CHOICE_OUTCOMES, PwdModel, PwdState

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


def read_log(path: str | Path, model: PwdModel) -> SessionLog:
    """Read and check the log at ``path`` against ``model``'s rules (see the module
    docstring)."""
    from ..textfile import read_text
    source = str(path)
    text = read_text(Path(path))
    lines = [(i + 1, line) for i, line in enumerate(text.splitlines())
             if line.strip() and not line.lstrip().startswith("#")]

    def fail(number: int, kind: str, fault: str) -> NoReturn:
        raise ModelError(source, f"line {number}", f"{kind}: {fault}")

    if not lines:
        raise ModelError(source, "", "no header (expected " + ",".join(COLUMNS) + ")")
    header_line, header = lines[0]
    if [c.strip() for c in next(csv.reader([header]))] != list(COLUMNS):
        fail(header_line, "header", "must be " + ",".join(COLUMNS))
    names = {s.name: i for i, s in enumerate(model.states)}
    actions = {a: i for i, a in enumerate(model.actions)}
    actions[model.forced_action] = model.n_actions
    outcomes = {o: i for i, o in enumerate(CHOICE_OUTCOMES)}
    bad = model.masks()["bad"]
    K, M = model.episode.choice_after, model.episode.max_triggers

    def state_of(text: str, number: int, column: str) -> int:
        try:
            return names[PwdState.parse(text.strip()).name]
        except ValueError as exc:
            fail(number, f"unknown {column}", str(exc))

    def whole(text: str, number: int, column: str) -> int:
        try:
            return int(text)
        except ValueError:
            fail(number, "bad number", f"{column} {text!r} is not a whole number")

    cols: dict[str, list] = {c: [] for c in (*COLUMNS, "k", "line")}
    # the row before: (session, step, trigger, next_state, k, ended)
    previous: tuple[int, int, int, int, int, bool] | None = None
    for number, raw in lines[1:]:
        cells = next(csv.reader([raw]))
        if len(cells) != len(COLUMNS):
            fail(number, "bad row", f"has {len(cells)} fields, expected {len(COLUMNS)}")
        session_t, step_t, trigger_t, state_t, action_t, outcome_t, next_t, reward_t = \
            (c.strip() for c in cells)
        session, step = whole(session_t, number, "session"), whole(step_t, number, "step")
        trigger = whole(trigger_t, number, "trigger")
        state = state_of(state_t, number, "state")
        if action_t not in actions:
            fail(number, "unknown action", f"{action_t!r} (the model has "
                 f"{', '.join(actions)})")
        action = actions[action_t]
        forced = action == model.n_actions
        if forced != bool(outcome_t):
            fail(number, "bad outcome", "a choice row needs stop, continue or change; "
                 "another row none" if forced else f"{outcome_t!r} on a row that is no choice")
        if forced and outcome_t not in outcomes:
            fail(number, "bad outcome", f"{outcome_t!r} (stop, continue or change)")
        outcome = outcomes[outcome_t] if forced else -1
        next_state = state_of(next_t, number, "next_state") if next_t else -1
        reward = math.nan
        if reward_t:
            try:
                reward = float(reward_t)
            except ValueError:
                fail(number, "bad number", f"reward {reward_t!r} is not a number")
            if not math.isfinite(reward):
                fail(number, "bad number", f"reward {reward_t!r} is not finite")
        if not 1 <= trigger <= M:
            fail(number, "bad trigger", f"{trigger} is not in 1..{M}")
        if previous is None or session != previous[0]:
            # a session may end anywhere: at a stop, at the round limit, where the log ends
            if step != 0 or trigger != 1:
                fail(number, "bad step", f"a session starts at step 0, trigger 1 (not step "
                     f"{step}, trigger {trigger})")
            k = 0
        else:
            _, p_step, p_trigger, p_next, p_k, p_ended = previous
            if p_ended:
                fail(number, "bad step", f"session {session} goes on after it stopped")
            if step != p_step + 1:
                fail(number, "bad step", f"step {step} does not follow step {p_step}")
            if p_next != state:
                fail(number, "bad next_state", f"the previous row's next_state is not this "
                     f"row's state {model.states[state].name}")
            if trigger != p_trigger:
                fail(number, "bad trigger", f"{trigger} (expected {p_trigger})")
            k = p_k
        if forced != (k == K):
            fail(number, "bad choice", f"the choice is due after {K} bad moments in a row; "
                 f"here the run is {k}")
        ended = forced and outcome == outcomes["stop"]
        if ended and next_state >= 0:
            fail(number, "bad next_state", "a session that stops has no next state")
        if forced and outcome == outcomes["change"] and next_state >= 0 \
                and next_state != model.reset:
            fail(number, "bad next_state", f"a change of picture restarts at "
                 f"{model.states[model.reset].name}")
        if forced and outcome == outcomes["continue"] and next_state >= 0 \
                and next_state != state:
            fail(number, "bad next_state", "continue stays in the same state")
        # the run of bad moments before the next row's action, as the model counts it
        if forced:
            k_next = 1 if outcome == outcomes["continue"] else 0
        else:
            k_next = k + 1 if next_state >= 0 and bad[next_state] else 0
        next_trigger = trigger + 1 if forced and outcome == outcomes["change"] else trigger
        for c, v in zip((*COLUMNS, "k", "line"), (session, step, trigger, state, action,
                                                  outcome, next_state, reward, k, number),
                        strict=True):
            cols[c].append(v)
        previous = (session, step, next_trigger, next_state, k_next, ended)
    return SessionLog(**{c: np.array(cols[c], dtype=float if c == "reward" else np.int64)
                         for c in cols})


def log_likelihood(model: PwdModel, log: SessionLog) -> float:
    """``sum log P(next_state | state, action)`` over the logged transitions of learnable
    actions, plus ``log P(outcome | state)`` over the choice rows (rows without a next state
    and not a choice, the last of a session, count nothing)."""
    learnable = (log.action < model.n_actions) & (log.next_state >= 0)
    p = model.transitions[log.action[learnable], log.state[learnable],
                          log.next_state[learnable]]
    forced = log.action == model.n_actions
    q = model.choice[log.state[forced], log.outcome[forced]]
    with np.errstate(divide="ignore"):
        return float(np.log(p).sum() + np.log(q).sum())
