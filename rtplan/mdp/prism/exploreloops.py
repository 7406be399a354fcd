"""Compiled loops of the PRISM builder: evaluating the postfix code of
:mod:`.resolve` on a state, and exploring the state space from the initial states.

A state is the vector of its variables' values, encoded as one integer (mixed radix over the
ranges). The exploration is breadth first with an open-addressing hash table from codes to
state indices; per state it evaluates every guard once, makes a choice per enabled unlabelled
command and per combination of enabled commands of the modules that synchronise on an action
(every module whose alphabet holds it), and expands each choice's updates (one per module in a
combination, probabilities multiplied, assignments read the old state). A DTMC's choices are
merged with equal weights; a state without a choice gets a self-loop (a deadlock).

Faults end the exploration with a status and its details (the Python side names the file,
line and column): an update out of its variable's range, a non-integer value for an integer
variable, a probability outside [0, 1] or a command whose probabilities do not sum to 1, and
more states than ``max_states``.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .resolve import (
    ADD,
    AND,
    CEIL,
    DIV,
    EQ,
    FLOOR,
    GE,
    GT,
    IFF,
    IMPLIES,
    ITE,
    LE,
    LOAD,
    LT,
    MAX,
    MIN,
    MOD,
    MUL,
    NE,
    NEG,
    NOT,
    OR,
    POW,
    PUSH,
    SUB,
)

OK, OUT_OF_RANGE, NOT_INTEGER, BAD_PROBABILITY, BAD_SUM, TOO_MANY = range(6)
TOLERANCE = 1e-6


@njit(cache=True, nogil=True)
def evaluate(e, values, op, var, value, start, end, stack):
    """Expression ``e`` on the variables' ``values``."""
    top = 0
    for i in range(start[e], end[e]):
        o = op[i]
        if o == PUSH:
            stack[top] = value[i]
            top += 1
        elif o == LOAD:
            stack[top] = values[var[i]]
            top += 1
        elif o == NEG:
            stack[top - 1] = -stack[top - 1]
        elif o == NOT:
            stack[top - 1] = 1.0 if stack[top - 1] == 0.0 else 0.0
        elif o == FLOOR:
            stack[top - 1] = np.floor(stack[top - 1])
        elif o == CEIL:
            stack[top - 1] = np.ceil(stack[top - 1])
        elif o == ITE:
            c, a, b = stack[top - 3], stack[top - 2], stack[top - 1]
            top -= 2
            stack[top - 1] = a if c != 0.0 else b
        else:
            b = stack[top - 1]
            a = stack[top - 2]
            top -= 1
            r = 0.0
            if o == ADD:
                r = a + b
            elif o == SUB:
                r = a - b
            elif o == MUL:
                r = a * b
            elif o == DIV:
                r = a / b if b != 0.0 else (np.inf * np.sign(a) if a != 0.0 else np.nan)
            elif o == LT:
                r = 1.0 if a < b else 0.0
            elif o == LE:
                r = 1.0 if a <= b else 0.0
            elif o == GT:
                r = 1.0 if a > b else 0.0
            elif o == GE:
                r = 1.0 if a >= b else 0.0
            elif o == EQ:
                r = 1.0 if a == b else 0.0
            elif o == NE:
                r = 1.0 if a != b else 0.0
            elif o == AND:
                r = 1.0 if (a != 0.0 and b != 0.0) else 0.0
            elif o == OR:
                r = 1.0 if (a != 0.0 or b != 0.0) else 0.0
            elif o == IFF:
                r = 1.0 if ((a != 0.0) == (b != 0.0)) else 0.0
            elif o == IMPLIES:
                r = 1.0 if (a == 0.0 or b != 0.0) else 0.0
            elif o == MIN:
                r = min(a, b)
            elif o == MAX:
                r = max(a, b)
            elif o == POW:
                r = a ** b
            elif o == MOD:
                r = a - b * np.floor(a / b) if b != 0.0 else np.nan
            stack[top - 1] = r
    return stack[0]


@njit(cache=True, nogil=True)
def decode(code, low, size, values):
    for v in range(low.size - 1, -1, -1):
        values[v] = low[v] + code % size[v]
        code //= size[v]


@njit(cache=True, nogil=True)
def _find(keys, code):
    mask = keys.size - 1
    h = (code * np.int64(-7046029254386353131)) & mask
    while keys[h] != -1 and keys[h] != code:
        h = (h + 1) & mask
    return h


@njit(cache=True, nogil=True)
def _done(status, detail, states, n_states, choice_state, choice_action, n_choices,
          entry_choice, entry_target, entry_prob, n_entries, deadlocks, part_choice,
          part_action, n_parts):
    """What :func:`explore` returns, the arrays cut to what was filled."""
    return (status, detail, states[:n_states], choice_state[:n_choices],
            choice_action[:n_choices], entry_choice[:n_entries], entry_target[:n_entries],
            entry_prob[:n_entries], deadlocks, part_choice[:n_parts], part_action[:n_parts])


@njit(cache=True, nogil=True)
def explore(initial, low, size, op, var, value, start, end, cmd_module, cmd_action, cmd_guard,
            cmd_first_update, upd_prob, upd_first_asg, asg_var, asg_expr, sync, sync_start,
            by_module_action, by_start, n_modules, n_actions, dtmc, max_states, depth, fast,
            fast_start, fast_var, fast_low, fast_high):
    """Explore from the ``initial`` codes (see the module docstring).

    Returns (status, detail, states, choice_state, choice_action, entry_choice, entry_target,
    entry_prob, deadlocks, part_choice, part_action): ``states`` the codes in index order; per
    choice its state and action (-1 for a DTMC's merged choice, -2 for a deadlock's loop); per
    entry its choice, target index and probability; per part (a choice before a DTMC's merge)
    the choice it went into and its action. ``detail`` names the fault: (command, update,
    variable, state code). ``depth``: the deepest stack an expression needs. A ``fast``
    command's guard is the ranges ``fast_low[i] <= values[fast_var[i]] <= fast_high[i]``
    for i in ``fast_start[c]:fast_start[c + 1]``, tested without its code."""
    n_vars = low.size
    detail = np.full(4, -1, np.int64)
    capacity = 1024
    while capacity < 4 * initial.size:
        capacity *= 2
    keys = np.full(capacity, -1, np.int64)
    index = np.zeros(capacity, np.int64)
    states = np.empty(1024, np.int64)
    n_states = 0
    for code in initial:
        h = _find(keys, code)
        if keys[h] == -1:
            keys[h] = code
            index[h] = n_states
            states[n_states] = code
            n_states += 1
    choice_state = np.empty(1024, np.int64)
    choice_action = np.empty(1024, np.int64)
    n_choices = 0
    entry_choice = np.empty(4096, np.int64)
    entry_target = np.empty(4096, np.int64)
    entry_prob = np.empty(4096, np.float64)
    n_entries = 0
    deadlocks = 0
    values = np.empty(n_vars, np.float64)
    after = np.empty(n_vars, np.float64)
    stack = np.empty(depth, np.float64)
    part_choice = np.empty(1024, np.int64)
    part_action = np.empty(1024, np.int64)
    n_parts = 0
    n_cmd = cmd_guard.size
    enabled = np.zeros(n_cmd, np.bool_)
    chosen = np.zeros(n_modules, np.int64)      # per synchronising module: its command
    pick = np.zeros(n_modules, np.int64)        # an index into its enabled commands
    which_upd = np.zeros(n_modules, np.int64)
    enabled_of = np.empty((n_modules, n_cmd), np.int64)
    count_of = np.zeros(n_modules, np.int64)
    at = 0
    while at < n_states:
        code = states[at]
        decode(code, low, size, values)
        for c in range(n_cmd):
            if fast[c]:
                on = True
                for i in range(fast_start[c], fast_start[c + 1]):
                    x = values[fast_var[i]]
                    if x < fast_low[i] or x > fast_high[i]:
                        on = False
                        break
                enabled[c] = on
            else:
                enabled[c] = evaluate(cmd_guard[c], values, op, var, value, start, end,
                                      stack) != 0.0
        first_choice = n_choices
        # the choices: unlabelled commands alone, then each action's combinations
        for a in range(n_actions):
            m_lo, m_hi = sync_start[a], sync_start[a + 1]
            if a == 0:
                n_combo_modules = 1
            else:
                n_combo_modules = m_hi - m_lo
            # enabled commands per participating module
            empty = False
            for k in range(n_combo_modules):
                m = sync[m_lo + k] if a > 0 else -1
                count_of[k] = 0
                if a == 0:
                    for c in range(n_cmd):
                        if enabled[c] and cmd_action[c] == 0:
                            enabled_of[k, count_of[k]] = c
                            count_of[k] += 1
                else:
                    slot = m * n_actions + a
                    for i in range(by_start[slot], by_start[slot + 1]):
                        c = by_module_action[i]
                        if enabled[c]:
                            enabled_of[k, count_of[k]] = c
                            count_of[k] += 1
                if count_of[k] == 0:
                    empty = True
            if empty or (a > 0 and n_combo_modules == 0):
                continue
            # unlabelled: one choice per command (one "module" whose picks are the choices);
            # labelled: one choice per combination of a command per module
            for k in range(n_combo_modules):
                pick[k] = 0
            while True:
                for k in range(n_combo_modules):
                    chosen[k] = enabled_of[k, pick[k]]
                # the choice's entries: every combination of one update per command
                if n_choices == choice_state.size:
                    choice_state = np.concatenate((choice_state, np.empty_like(choice_state)))
                    choice_action = np.concatenate((choice_action,
                                                    np.empty_like(choice_action)))
                choice_state[n_choices] = at
                choice_action[n_choices] = a
                # each command's probabilities: in [0, 1], summing to 1
                for k in range(n_combo_modules):
                    c = chosen[k]
                    total = 0.0
                    for u in range(cmd_first_update[c], cmd_first_update[c + 1]):
                        p = evaluate(upd_prob[u], values, op, var, value, start, end, stack)
                        if not (p >= 0.0 and p <= 1.0 + TOLERANCE):
                            detail[0], detail[1], detail[3] = c, u, code
                            return _done(BAD_PROBABILITY, detail, states, n_states, choice_state,
                                choice_action, n_choices, entry_choice, entry_target, entry_prob,
                                n_entries, deadlocks, part_choice, part_action, n_parts)
                        total += p
                    if abs(total - 1.0) > TOLERANCE:
                        detail[0], detail[3] = c, code
                        return _done(BAD_SUM, detail, states, n_states, choice_state,
                            choice_action, n_choices, entry_choice, entry_target, entry_prob,
                            n_entries, deadlocks, part_choice, part_action, n_parts)
                for k in range(n_combo_modules):
                    which_upd[k] = cmd_first_update[chosen[k]]
                while True:
                    prob = 1.0
                    for v in range(n_vars):
                        after[v] = values[v]
                    for k in range(n_combo_modules):
                        u = which_upd[k]
                        prob *= evaluate(upd_prob[u], values, op, var, value, start, end,
                                         stack)
                        for g in range(upd_first_asg[u], upd_first_asg[u + 1]):
                            after[asg_var[g]] = evaluate(asg_expr[g], values, op, var, value,
                                                         start, end, stack)
                    if prob > 0.0:
                        target = np.int64(0)
                        for v in range(n_vars):
                            x = after[v]
                            if x != np.floor(x):
                                detail[0], detail[1], detail[2], detail[3] = \
                                    chosen[0], which_upd[0], v, code
                                return _done(NOT_INTEGER, detail, states, n_states,
                                             choice_state, choice_action, n_choices,
                                             entry_choice, entry_target, entry_prob, n_entries,
                                             deadlocks, part_choice, part_action, n_parts)
                            offset = np.int64(x) - low[v]
                            if offset < 0 or offset >= size[v]:
                                # the command whose update assigns v
                                culprit = chosen[0]
                                for k in range(n_combo_modules):
                                    u = which_upd[k]
                                    for g in range(upd_first_asg[u], upd_first_asg[u + 1]):
                                        if asg_var[g] == v:
                                            culprit = chosen[k]
                                detail[0], detail[1], detail[2], detail[3] = \
                                    culprit, which_upd[0], v, code
                                return _done(OUT_OF_RANGE, detail, states, n_states,
                                             choice_state, choice_action, n_choices,
                                             entry_choice, entry_target, entry_prob, n_entries,
                                             deadlocks, part_choice, part_action, n_parts)
                            target = target * size[v] + offset
                        h = _find(keys, target)
                        if keys[h] == -1:
                            if n_states >= max_states:
                                detail[3] = n_states
                                return _done(TOO_MANY, detail, states, n_states,
                                             choice_state, choice_action, n_choices,
                                             entry_choice, entry_target, entry_prob, n_entries,
                                             deadlocks, part_choice, part_action, n_parts)
                            keys[h] = target
                            index[h] = n_states
                            if n_states == states.size:
                                states = np.concatenate((states, np.empty_like(states)))
                            states[n_states] = target
                            n_states += 1
                            if 2 * n_states > keys.size:          # grow: rehash every code
                                old = keys
                                old_index = index
                                keys = np.full(2 * old.size, -1, np.int64)
                                index = np.zeros(2 * old.size, np.int64)
                                for j in range(old.size):
                                    if old[j] != -1:
                                        hh = _find(keys, old[j])
                                        keys[hh] = old[j]
                                        index[hh] = old_index[j]
                                h = _find(keys, target)
                        if n_entries == entry_choice.size:
                            entry_choice = np.concatenate((entry_choice,
                                                           np.empty_like(entry_choice)))
                            entry_target = np.concatenate((entry_target,
                                                           np.empty_like(entry_target)))
                            entry_prob = np.concatenate((entry_prob, np.empty_like(entry_prob)))
                        entry_choice[n_entries] = n_choices
                        entry_target[n_entries] = index[h]
                        entry_prob[n_entries] = prob
                        n_entries += 1
                    # the next combination of updates
                    k = n_combo_modules - 1
                    while k >= 0:
                        which_upd[k] += 1
                        if which_upd[k] < cmd_first_update[chosen[k] + 1]:
                            break
                        which_upd[k] = cmd_first_update[chosen[k]]
                        k -= 1
                    if k < 0:
                        break
                n_choices += 1
                # the next combination of commands (unlabelled: the next command)
                k = n_combo_modules - 1
                while k >= 0:
                    pick[k] += 1
                    if pick[k] < count_of[k]:
                        break
                    pick[k] = 0
                    k -= 1
                if k < 0:
                    break
        if n_choices == first_choice:            # a deadlock: a self-loop
            deadlocks += 1
            if n_choices == choice_state.size:
                choice_state = np.concatenate((choice_state, np.empty_like(choice_state)))
                choice_action = np.concatenate((choice_action, np.empty_like(choice_action)))
            choice_state[n_choices] = at
            choice_action[n_choices] = -2
            if n_entries == entry_choice.size:
                entry_choice = np.concatenate((entry_choice, np.empty_like(entry_choice)))
                entry_target = np.concatenate((entry_target, np.empty_like(entry_target)))
                entry_prob = np.concatenate((entry_prob, np.empty_like(entry_prob)))
            entry_choice[n_entries] = n_choices
            entry_target[n_entries] = at
            entry_prob[n_entries] = 1.0
            n_entries += 1
            n_choices += 1
        if n_parts + n_choices - first_choice > part_choice.size:
            grow = max(part_choice.size, n_choices - first_choice)
            part_choice = np.concatenate((part_choice, np.empty(grow, np.int64)))
            part_action = np.concatenate((part_action, np.empty(grow, np.int64)))
        for c in range(first_choice, n_choices):
            part_choice[n_parts] = first_choice if dtmc else c
            part_action[n_parts] = choice_action[c]
            n_parts += 1
        if dtmc and n_choices - first_choice > 1:   # merged with equal weights
            weight = 1.0 / (n_choices - first_choice)
            first_entry = n_entries
            while first_entry > 0 and entry_choice[first_entry - 1] >= first_choice:
                first_entry -= 1
            for e in range(first_entry, n_entries):
                entry_choice[e] = first_choice
                entry_prob[e] *= weight
            choice_action[first_choice] = -1
            n_choices = first_choice + 1
        at += 1
    return _done(OK, detail, states, n_states, choice_state,
        choice_action, n_choices, entry_choice, entry_target, entry_prob,
        n_entries, deadlocks, part_choice, part_action, n_parts)


@njit(cache=True, nogil=True)
def valuations(states, low, size):
    """Each state's variables' values (shape (n, n_variables)), decoded from its code."""
    out = np.empty((states.size, low.size), np.int64)
    for s in range(states.size):
        code = states[s]
        for v in range(low.size - 1, -1, -1):
            out[s, v] = low[v] + code % size[v]
            code //= size[v]
    return out
