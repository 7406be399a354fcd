"""A PRISM program built into an explicit model (:func:`build_prism`): resolved
(:mod:`.resolve`), explored in compiled code from its initial states (:mod:`.exploreloops`),
labelled and rewarded as Storm builds it.

* Choices: in an MDP, one per enabled unlabelled command and one per combination of enabled
  commands of the modules that synchronise on an action; in a DTMC these are merged with
  equal weights (each enabled command equally likely). A choice's label is its action.
* A state with no enabled command gets a self-loop, as PRISM and Storm do by default;
  :attr:`Built.deadlocks` says how many, and the label ``deadlock`` marks them.
* Labels: the program's, ``init`` and ``deadlock``. Reward structures: state rewards (items
  ``guard : value``) per state, transition rewards (``[a] guard : value``) per choice; a DTMC's
  merged choice earns the mean of its commands' rewards; a deadlock state earns nothing (its
  state reward is 0 too, as in Storm's build; PRISM would keep it).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..core import MDP
from ..errors import ModelError
from ..explicit import ExplicitModel, RewardStructure
from .ast import Program
from .parser import parse_program
from .resolve import AND, EQ, GE, GT, LE, LOAD, LT, PUSH, Resolved, evaluate_columns, resolve

DEFAULT_MAX_STATES = 50_000_000


@dataclass(frozen=True, eq=False)
class Built:
    """The explicit model of a program, and what its build met.

    Attributes
    ----------
    model : ExplicitModel
    deadlocks : int
        States without an enabled command (each given a self-loop).
    initial : ndarray of int
        The initial states.
    variables : tuple of str
        The program's variables, in the order of ``values``' columns.
    values : ndarray of int, shape (n_states, n_variables)
        Each state's valuation.
    """

    model: ExplicitModel
    deadlocks: int
    initial: np.ndarray
    variables: tuple[str, ...]
    values: np.ndarray


def read_program(path: str | Path) -> Program:
    """The PRISM program in ``path``, parsed. Raises ModelError naming the file (and the
    line and column of a fault)."""
    try:
        text = Path(path).read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        reason = getattr(exc, "strerror", None) or exc
        raise ModelError(str(path), "", f"cannot be read ({reason})") from None
    return parse_program(text, path)


def load_prism(path: str | Path, constants: dict[str, float] | None = None,
               max_states: int = DEFAULT_MAX_STATES) -> Built:
    """Read, resolve and build the PRISM program in ``path``. Raises ModelError naming the
    file, line and column of a fault."""
    return build_prism(resolve(read_program(path), constants), max_states)


def _intervals(r: Resolved, e: int) -> list[tuple[int, float, float]] | None:
    """A guard that is a conjunction of comparisons of a variable with a constant
    (``pc1=1 & counter>0``: most guards) as per-variable ranges [low, high], which the
    exploration tests without running the expression's code; None for any other guard."""
    code = r.code
    ops = [(code.op[i], code.var[i], code.value[i]) for i in range(code.start[e], code.end[e])]
    if ops == [(PUSH, 0, 1.0)]:
        return []
    flip = {LT: GT, LE: GE, GT: LT, GE: LE, EQ: EQ}

    def comparison(i: int) -> tuple[int, float, float] | None:
        if i + 3 > len(ops):
            return None
        (a, va, ca), (b, vb, cb), (rel, _, _) = ops[i:i + 3]
        if rel not in flip:
            return None
        if a == LOAD and b == PUSH:
            var, c = va, cb
        elif a == PUSH and b == LOAD:
            var, c, rel = vb, ca, flip[rel]
        else:
            return None
        # the variables are integers: a strict bound is the next integer in
        low = {EQ: c, GE: c, GT: math.floor(c) + 1}.get(rel, -math.inf)
        high = {EQ: c, LE: c, LT: math.ceil(c) - 1}.get(rel, math.inf)
        return var, float(low), float(high)

    # postfix of c1 & c2 & c3: c1 c2 AND c3 AND
    first = comparison(0)
    if first is None:
        return None
    out, i = [first], 3
    while i < len(ops):
        more = comparison(i)
        if more is None or i + 3 >= len(ops) or ops[i + 3][0] != AND:
            return None
        out.append(more)
        i += 4
    return out


def _tables(r: Resolved) -> dict[str, np.ndarray]:
    """The commands, updates and synchronisation as the loops read them."""
    n_actions, n_modules = len(r.actions), len(r.modules)
    first_update, probs, first_asg, asg_var, asg_expr = [0], [], [0], [], []
    for c in r.commands:
        for prob, assignments in c.updates:
            probs.append(prob)
            for v, e in assignments:
                asg_var.append(v)
                asg_expr.append(e)
            first_asg.append(len(asg_var))
        first_update.append(len(probs))
    alphabet = [sorted({c.action for c in r.commands if c.module == m and c.action})
                for m in range(n_modules)]
    sync, sync_start = [], [0]
    for a in range(n_actions):
        if a > 0:
            sync += [m for m in range(n_modules) if a in alphabet[m]]
        sync_start.append(len(sync))
    ranges = [_intervals(r, c.guard) for c in r.commands]
    fast_start, fast_var, fast_low, fast_high = [0], [], [], []
    for found in ranges:
        for var, lo, hi in found or []:
            fast_var.append(var)
            fast_low.append(lo)
            fast_high.append(hi)
        fast_start.append(len(fast_var))
    slots = [c.module * n_actions + c.action for c in r.commands]
    order = np.argsort(slots, kind="stable")
    by_start = np.searchsorted(np.array(slots, dtype=np.int64)[order],
                               np.arange(n_modules * n_actions + 1))
    i64 = np.int64
    return {"cmd_module": np.array([c.module for c in r.commands], dtype=i64),
            "cmd_action": np.array([c.action for c in r.commands], dtype=i64),
            "cmd_guard": np.array([c.guard for c in r.commands], dtype=i64),
            "cmd_first_update": np.array(first_update, dtype=i64),
            "upd_prob": np.array(probs, dtype=i64), "upd_first_asg": np.array(first_asg, i64),
            "asg_var": np.array(asg_var, dtype=i64), "asg_expr": np.array(asg_expr, dtype=i64),
            "sync": np.array(sync, dtype=i64), "sync_start": np.array(sync_start, dtype=i64),
            "by_module_action": order.astype(i64), "by_start": by_start.astype(i64),
            "fast": np.array([x is not None for x in ranges], dtype=bool),
            "fast_start": np.array(fast_start, dtype=i64),
            "fast_var": np.array(fast_var, dtype=i64),
            "fast_low": np.array(fast_low, dtype=np.float64),
            "fast_high": np.array(fast_high, dtype=np.float64)}


def _initial_codes(r: Resolved, low, size) -> np.ndarray:
    if r.init is None:
        offset = np.array([v.init - v.low for v in r.variables], dtype=np.int64)
        return np.array([_encode(offset, size)], dtype=np.int64)
    total = int(np.prod(size, dtype=object))
    if total > 10_000_000:
        raise ModelError(r.source, "init", f"the init ... endinit block ranges over {total} "
                         "valuations; rtplan enumerates up to 10,000,000")
    codes = np.arange(total, dtype=np.int64)
    holds = evaluate_columns(r.code, r.init, _valuations(codes, low, size)) != 0.0
    if not holds.any():
        raise ModelError(r.source, "init", "no state satisfies the init ... endinit block")
    return codes[holds]


def _encode(offset: np.ndarray, size: np.ndarray) -> int:
    code = 0
    for o, s in zip(offset, size, strict=True):
        code = code * int(s) + int(o)
    return code


def build_prism(r: Resolved, max_states: int = DEFAULT_MAX_STATES) -> Built:
    """The explicit model of the resolved program ``r`` (see the module docstring)."""
    from . import exploreloops as loops
    explore: Any = loops.explore            # numba's dispatcher, whatever its arity
    low = np.array([v.low for v in r.variables], dtype=np.int64)
    size = np.array([v.high - v.low + 1 for v in r.variables], dtype=np.int64)
    if not r.variables:
        raise ModelError(r.source, "", "the program has no variables")
    if int(np.prod(size, dtype=object)) >= 2**62:
        raise ModelError(r.source, "", "the variables' ranges multiply past 2**62 valuations, "
                         "more than rtplan's state codes hold")
    code_arrays = r.code.arrays()
    depth = int(max(1, (code_arrays[4] - code_arrays[3]).max(initial=1) + 1))
    initial = _initial_codes(r, low, size)
    tables = _tables(r)
    (status, detail, states, choice_state, choice_action, entry_choice, entry_target,
     entry_prob, deadlocks, part_choice, part_action) = explore(
        initial, low, size, *code_arrays, tables["cmd_module"], tables["cmd_action"],
        tables["cmd_guard"], tables["cmd_first_update"], tables["upd_prob"],
        tables["upd_first_asg"], tables["asg_var"], tables["asg_expr"], tables["sync"],
        tables["sync_start"], tables["by_module_action"], tables["by_start"], len(r.modules),
        len(r.actions), r.kind == "dtmc", max_states, depth, tables["fast"],
        tables["fast_start"], tables["fast_var"], tables["fast_low"], tables["fast_high"])
    if status != loops.OK:
        _fail(r, status, detail, low, size, states.size, max_states)
    n = states.size
    values = _valuations(states, low, size)
    labels = {name: evaluate_columns(r.code, e, values) != 0.0 for name, e in r.labels}
    labels["init"] = np.isin(states, initial)
    labels["deadlock"] = np.bincount(choice_state[choice_action == -2], minlength=n) > 0
    rewards = {name: _reward(r, items, values, choice_state, part_choice, part_action,
                             labels["deadlock"]) for name, items in r.rewards}
    n_choices = choice_state.size
    row_action = np.where(choice_action >= 0, choice_action, -1)
    first_initial = int(np.flatnonzero(labels["init"])[0])
    mdp = MDP.from_rows(choice_state, row_action, entry_choice, entry_target, entry_prob,
                        np.zeros(entry_prob.size), n, gamma=1.0, initial=first_initial,
                        labels=labels, action_names=tuple(r.actions), row_tolerance=1e-6)
    assert mdp.n_rows == n_choices
    kind = "dtmc" if r.kind == "dtmc" else "mdp"
    # a nameless R=? [...] reads the unnamed structure, or the only one (as in Storm)
    default = "" if "" in rewards else next(iter(rewards)) if len(rewards) == 1 else None
    model = ExplicitModel(mdp=mdp, rewards=rewards, kind=kind, source=r.source,
                          default=default)
    return Built(model=model, deadlocks=int(deadlocks),
                 initial=np.flatnonzero(labels["init"]),
                 variables=tuple(v.name for v in r.variables), values=values)


def _valuations(states: np.ndarray, low: np.ndarray, size: np.ndarray) -> np.ndarray:
    from .exploreloops import valuations
    decode: Any = valuations                 # numba's dispatcher
    return decode(states, low, size)


def _reward(r: Resolved, items, values, choice_state, part_choice, part_action,
            deadlock: np.ndarray) -> RewardStructure:
    """The structure of ``items``; a deadlock state earns nothing, its state reward
    included, as Storm builds it (PRISM would keep the state reward)."""
    state = np.zeros(values.shape[0])
    choice = np.zeros(choice_state.size)
    has_state = has_choice = False
    parts = np.bincount(part_choice, minlength=choice_state.size)
    for action, guard, value in items:
        earned = np.where(evaluate_columns(r.code, guard, values) != 0.0,
                          evaluate_columns(r.code, value, values), 0.0)
        if action is None:
            state += earned
            has_state = True
        else:
            hit = part_action == action
            np.add.at(choice, part_choice[hit],
                      earned[choice_state[part_choice[hit]]] / parts[part_choice[hit]])
            has_choice = True
    state[deadlock] = 0.0
    return RewardStructure(state=state if has_state else None,
                           choice=choice if has_choice else None)


def _fail(r: Resolved, status: int, detail: np.ndarray, low, size, count: int,
          max_states: int):
    from . import exploreloops as loops
    command, update, variable, code = (int(x) for x in detail)
    if status == loops.TOO_MANY:
        total = int(np.prod(size, dtype=object))
        raise ModelError(r.source, "", f"the state space does not fit: {count} states built "
                         f"when the limit of {max_states} was reached (the variables' ranges "
                         f"allow up to {total})")
    c = r.commands[command]
    where = f"line {c.at[0]}, column {c.at[1]}"
    state = _valuations(np.array([code]), low, size)[0]
    shown = ", ".join(f"{v.name}={x}" for v, x in zip(r.variables, state, strict=True))
    if status == loops.OUT_OF_RANGE:
        v = r.variables[variable]
        raise ModelError(r.source, where, f"the command's update takes {v.name!r} outside its "
                         f"range {v.low}..{v.high} (in the state {shown})")
    if status == loops.NOT_INTEGER:
        v = r.variables[variable]
        raise ModelError(r.source, where, f"the command's update gives {v.name!r} a value "
                         f"that is not an integer (in the state {shown})")
    if status == loops.BAD_PROBABILITY:
        at = c.update_at[update - sum(len(x.updates) for x in r.commands[:command])]
        raise ModelError(r.source, f"line {at[0]}, column {at[1]}", "a probability lies "
                         f"outside [0, 1] (in the state {shown})")
    raise ModelError(r.source, where, f"the command's probabilities do not sum to 1 (in the "
                     f"state {shown})")
