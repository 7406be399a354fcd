"""Compiled loops of unbounded reachability (:mod:`rtplan.mdp.reach`): interval iteration
over groups of states, and the greedy choice of rows.

A *group* is a maximal end component collapsed to one state (for P_max) or a single state:
its members share one value, the best over the rows of all members that are not
``skip``-ped (a MEC's internal rows, which would let the value from above stay at 1 inside
it). Groups are ``members[groups[g]:groups[g+1]]``.
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True, nogil=True)
def grouped(order, component, n_components):
    """``(groups, members)``: the states of ``order`` grouped, those of each MEC
    (``component[s] >= 0``) together and every other state alone, the groups in the order
    of their first state in ``order``."""
    group_of = np.full(n_components, -1, np.int64)      # a MEC's group, once met
    place = np.empty(order.size, np.int64)              # the group of each state of order
    sizes = np.zeros(order.size + 1, np.int64)
    n_groups = 0
    for i in range(order.size):
        c = component[order[i]]
        if c >= 0 and group_of[c] >= 0:
            place[i] = group_of[c]
        else:
            place[i] = n_groups
            if c >= 0:
                group_of[c] = n_groups
            n_groups += 1
        sizes[place[i] + 1] += 1
    groups = np.cumsum(sizes[:n_groups + 1])
    members = np.empty(order.size, np.int64)
    fill = groups[:-1].copy()
    for i in range(order.size):
        members[fill[place[i]]] = order[i]
        fill[place[i]] += 1
    return groups, members


@njit(cache=True, nogil=True, inline="always")
def _better(q, best, maximise):
    return q > best if maximise else q < best


@njit(cache=True, nogil=True)
def interval_iteration(row_start, indptr, indices, data, groups, members, skip, blocks,
                       bounds, maximise, precision, max_sweeps):
    """Topological Gauss-Seidel interval iteration (Haddad & Monmege 2018; Baier et al.,
    CAV 2017) on the grouped states, in place on ``bounds`` (shape (n_states, 2): side by
    side, one load serves both): the lower bound ``bounds[:, 0]`` rises from below the
    optimum and the upper ``bounds[:, 1]`` falls from above it (the states outside the
    groups hold their fixed values), each kept monotone.

    The groups come in blocks, ``blocks[b]:blocks[b+1]``, one per strongly connected
    component, every block after those it leads to; each block is iterated on its own until
    it has settled, so that it sees its successors' final bounds. A block has settled when
    every gap in it is within ``precision``, or within ``2 * precision`` and a sweep no
    longer narrows the widest by a hundredth (what is left then comes from the successors'
    gaps); a block of one group none of whose rows returns into it settles in one sweep. A
    group within ``precision`` is not swept again (its bounds stay valid; sweeping it could
    only narrow them).

    Stops when every block has settled, or when the updates have done the work of
    ``max_sweeps`` sweeps over all groups. Returns the work done, in such sweeps (rounded
    up), and the widest gap left."""
    n_members = members.size
    budget = max_sweeps * n_members
    work = 0
    done = np.zeros(groups.size - 1, np.bool_)
    start = -np.inf if maximise else np.inf
    widest = 0.0
    for b in range(blocks.size - 1):
        last = np.inf
        once = blocks[b + 1] - blocks[b] == 1 and not _returns(
            row_start, indptr, indices, data, groups, members, skip, blocks[b])
        while True:
            width = 0.0
            for g in range(blocks[b], blocks[b + 1]):
                if done[g]:
                    continue
                lo, hi = start, start
                for i in range(groups[g], groups[g + 1]):
                    s = members[i]
                    for r in range(row_start[s], row_start[s + 1]):
                        if skip[r]:
                            continue
                        q_lo, q_hi = 0.0, 0.0
                        for j in range(indptr[r], indptr[r + 1]):
                            p, t = data[j], indices[j]
                            q_lo += p * bounds[t, 0]
                            q_hi += p * bounds[t, 1]
                        if maximise:
                            lo, hi = max(lo, q_lo), max(hi, q_hi)
                        else:
                            lo, hi = min(lo, q_lo), min(hi, q_hi)
                if lo == start:      # no row leaves the group: it never reaches the target
                    lo, hi = 0.0, 0.0
                gap = 0.0
                for i in range(groups[g], groups[g + 1]):
                    s = members[i]
                    if lo > bounds[s, 0]:
                        bounds[s, 0] = lo
                    if hi < bounds[s, 1]:
                        bounds[s, 1] = hi
                    gap = max(gap, bounds[s, 1] - bounds[s, 0])
                work += groups[g + 1] - groups[g]
                if gap <= precision:       # half the stopping width: what depends on a
                    done[g] = True         # frozen group still gets below the full width
                width = max(width, gap)
            if once or width <= precision or (width <= 2.0 * precision
                                               and width > 0.99 * last):
                break
            if work >= budget:
                return max_sweeps, max(widest, _widest(groups, members, bounds, blocks[b],
                                                       groups.size - 1))
            last = width
        widest = max(widest, width)
    return -(-work // max(n_members, 1)), widest


@njit(cache=True, nogil=True)
def _returns(row_start, indptr, indices, data, groups, members, skip, g):
    """Whether a row of group g (not skipped) has an entry back into the group."""
    for i in range(groups[g], groups[g + 1]):
        s = members[i]
        for r in range(row_start[s], row_start[s + 1]):
            if skip[r]:
                continue
            for j in range(indptr[r], indptr[r + 1]):
                if data[j] > 0:
                    for k in range(groups[g], groups[g + 1]):
                        if indices[j] == members[k]:
                            return True
    return False


@njit(cache=True, nogil=True)
def _widest(groups, members, bounds, first, last):
    """The widest gap among the members of groups ``first`` to ``last - 1``."""
    width = 0.0
    for i in range(groups[first], groups[last]):
        s = members[i]
        width = max(width, bounds[s, 1] - bounds[s, 0])
    return width


@njit(cache=True, nogil=True)
def greedy(row_start, indptr, indices, data, values, groups, members, skip, maximise, rows):
    """Per group, the first best row by ``values`` among its rows that are not skipped,
    written (in place) as ``rows`` of the member that owns it; returns that member per
    group (a MEC's exit state; the others need a way to it)."""
    owner = np.empty(groups.size - 1, np.int64)
    for g in range(groups.size - 1):
        best = -np.inf if maximise else np.inf
        owner[g] = members[groups[g]]
        for i in range(groups[g], groups[g + 1]):
            s = members[i]
            for r in range(row_start[s], row_start[s + 1]):
                if skip[r]:
                    continue
                q = 0.0
                for j in range(indptr[r], indptr[r + 1]):
                    q += data[j] * values[indices[j]]
                if _better(q, best, maximise):
                    best, owner[g] = q, s
                    rows[s] = r
    return owner


@njit(cache=True, nogil=True)
def absorbing_at(row_start, indptr, indices, data, stop):
    """The CSR arrays of the MDP with the ``stop`` states made absorbing (a self-loop each,
    the other rows kept in place): ``(row_start, old_row, indptr, indices, data)``, where
    ``old_row`` is each new row's row in the original (-1 for a self-loop)."""
    n = stop.size
    n_rows, n_entries = 0, 0
    for s in range(n):
        if stop[s]:
            n_rows += 1
            n_entries += 1
        else:
            n_rows += row_start[s + 1] - row_start[s]
            n_entries += indptr[row_start[s + 1]] - indptr[row_start[s]]
    new_start = np.empty(n + 1, np.int64)
    old_row = np.empty(n_rows, np.int64)
    new_indptr = np.empty(n_rows + 1, np.int64)
    new_indices = np.empty(n_entries, np.int64)
    new_data = np.empty(n_entries)
    r_new, e_new = 0, 0
    new_indptr[0] = 0
    for s in range(n):
        new_start[s] = r_new
        if stop[s]:
            old_row[r_new] = -1
            new_indices[e_new], new_data[e_new] = s, 1.0
            e_new += 1
            r_new += 1
            new_indptr[r_new] = e_new
            continue
        for r in range(row_start[s], row_start[s + 1]):
            old_row[r_new] = r
            for j in range(indptr[r], indptr[r + 1]):
                new_indices[e_new], new_data[e_new] = indices[j], data[j]
                e_new += 1
            r_new += 1
            new_indptr[r_new] = e_new
    new_start[n] = r_new
    return new_start, old_row, new_indptr, new_indices, new_data


@njit(cache=True, nogil=True, inline="always")
def _backup(row_start, indptr, indices, data, reward, gamma, allowed, maximise, v, s):
    """The best ``reward[r] + gamma * sum_j P(j | r) v[j]`` over the allowed rows r of s,
    and the first row that attains it (s's first row if none is allowed)."""
    best, pick = -np.inf if maximise else np.inf, row_start[s]
    for r in range(row_start[s], row_start[s + 1]):
        if not allowed[r]:
            continue
        q = 0.0
        for j in range(indptr[r], indptr[r + 1]):
            q += data[j] * v[indices[j]]
        q = reward[r] + gamma * q
        if _better(q, best, maximise):
            best, pick = q, r
    return best, pick


@njit(cache=True, nogil=True)
def bellman(row_start, indptr, indices, data, reward, gamma, allowed, maximise, values,
            states):
    """``(best, rows)``: for each of ``states``, the best ``reward[r] + gamma * (P v)[r]``
    over its ``allowed`` rows and the first row that attains it."""
    best = np.empty(states.size)
    rows = np.empty(states.size, np.int64)
    for i in range(states.size):
        best[i], rows[i] = _backup(row_start, indptr, indices, data, reward, gamma, allowed,
                                   maximise, values, states[i])
    return best, rows


@njit(cache=True, nogil=True)
def _fails(row_start, indptr, indices, data, reward, gamma, allowed, maximise, states, v,
           above, first):
    """Where ``T v <= v`` (``above``) or ``T v >= v`` fails among ``states``: the position
    of the first state that fails it, looking from ``first`` on (and round to the start),
    or -1 if none does. Iteration tests again and again until the guesses hold; started
    where the last test failed, a test that fails again costs a few states, not a sweep."""
    for k in range(states.size):
        i = (first + k) % states.size
        s = states[i]
        t = _backup(row_start, indptr, indices, data, reward, gamma, allowed, maximise, v,
                    s)[0]
        if (t > v[s]) if above else (t < v[s]):
            return i
    return -1


@njit(cache=True, nogil=True)
def verified_iteration(row_start, indptr, indices, data, reward, gamma, allowed, maximise,
                       states, blocks, values, precision, max_sweeps):
    """Topological Gauss-Seidel value iteration on ``states`` (in place on ``values``; the
    other states hold theirs), each result proven by a sub- and a super-solution, as
    optimistic value iteration does (Hartmanns & Kaminski, CAV 2020).

    ``states[blocks[b]:blocks[b+1]]`` is a strongly connected component, every block after
    those it leads to; each is iterated on its own until no update changes a value by more
    than the threshold, so that it sees its successors' values settled. (A block of one
    state is at its fixpoint after one update, its self-loops solved; unless a row returns
    to it surely, which the closed form below leaves to iteration.)

    Each update solves the state's self-loops: an allowed row r with ``gamma * P(s | r) =
    b < 1`` is worth ``(reward[r] + gamma * sum_{j != s} P(j | r) v[j]) / (1 - b)``, and the
    best of these is the fixpoint of s's own Bellman equation (``x = best_r (a_r + b_r x)``
    holds exactly at ``x = best_r a_r / (1 - b_r)``, as each ``a_r + b_r x - x`` has the
    sign of ``a_r / (1 - b_r) - x``); a row that returns surely (b = 1) is taken as it is.
    The iteration keeps the Bellman operator's fixpoint and settles an absorbing state in
    one sweep, where the plain update needs ~log(precision) / log(gamma) of them.

    Where the Bellman operator T has a unique fixpoint v* and is monotone (a discount below
    1; or a total reward where every strategy reaches the target, or where every strategy
    that does not costs infinitely much: Bertsekas & Tsitsiklis's stochastic shortest
    paths), ``T u <= u`` proves ``u >= v*`` and ``T l >= l`` proves ``l <= v*``. Once a sweep
    changes no value by more than ``precision`` (relative to ``max(1, |v|)``), the guesses
    ``l, u = v -+ width`` are tested; if they fail, iteration goes on with a tenth of the
    threshold (not a half: each round sweeps every component again, and a chain of many
    then needs fewer rounds). Two widths are tried: each state's own (``precision *
    max(1, |v_s|)``), then one for all (``precision * max(1, max |v|)``), which a discount
    makes inductive as soon as ``T v - v <= (1 - gamma) * width``. Returns ``(lower, upper,
    sweeps, proven)``, the sweeps counting the updates done in sweeps over all ``states``
    (rounded up); at most ``max_sweeps`` of them."""
    threshold = precision
    sign = 1.0 if maximise else -1.0
    lower, upper = values.copy(), values.copy()
    n = max(states.size, 1)
    work, budget = 0, max_sweeps * n
    failed = np.zeros(4, np.int64)     # where each of the four tests failed last
    while work < budget:
        for b in range(blocks.size - 1):
            while work < budget:
                change, solved = _block_sweep(row_start, indptr, indices, data, reward, gamma,
                                              allowed, sign, states, blocks[b], blocks[b + 1],
                                              values)
                work += blocks[b + 1] - blocks[b]
                if change <= threshold or (solved and blocks[b + 1] - blocks[b] == 1):
                    break
        if work >= budget:
            break
        scale = 1.0
        for s in states:
            scale = max(scale, abs(values[s]))
        for uniform in (0, 1):
            for s in states:
                width = precision * (scale if uniform else max(1.0, abs(values[s])))
                lower[s], upper[s] = values[s] - width, values[s] + width
            proven = True
            for side in (0, 1):
                guess = upper if side == 0 else lower
                at = _fails(row_start, indptr, indices, data, reward, gamma, allowed,
                            maximise, states, guess, side == 0, failed[2 * uniform + side])
                if at >= 0:
                    failed[2 * uniform + side] = at
                    proven = False
                    break
            if proven:
                return lower, upper, -(-work // n), True
        threshold *= 0.1
        if threshold < 1e-17:
            break
    return lower, upper, -(-work // n), False


@njit(cache=True, nogil=True)
def _block_sweep(row_start, indptr, indices, data, reward, gamma, allowed, sign, states,
                 first, last, values):
    """One Gauss-Seidel sweep over ``states[first:last]``, each update solving the state's
    self-loops (see :func:`verified_iteration`): ``(change, solved)``, the largest change
    relative to ``max(1, |v|)``, and whether no row returned to its state surely (then a
    block of one state is at its fixpoint after one update). (The update is written out
    here: a call per state to a compiled helper, even inlined, takes ~1.4 times as long.)"""
    change, solved = 0.0, True
    for s in states[first:last]:
        best = -np.inf
        for r in range(row_start[s], row_start[s + 1]):
            if not allowed[r]:
                continue
            out, back = 0.0, 0.0
            for j in range(indptr[r], indptr[r + 1]):
                if indices[j] == s:
                    back += data[j]
                else:
                    out += data[j] * values[indices[j]]
            loop = gamma * back
            if loop < 1.0:
                q = (reward[r] + gamma * out) / (1.0 - loop)
            else:
                q = reward[r] + gamma * out + loop * values[s]
                solved = False
            best = max(best, sign * q)      # a max of sign * q: no branch on the data
        t = sign * best
        change = max(change, abs(t - values[s]) / max(1.0, abs(t)))
        values[s] = t
    return change, solved
