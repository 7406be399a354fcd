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
def interval_iteration(csr, groups, members, skip, blocks, bounds, maximise, precision, max_sweeps):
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
    row_start, indptr, indices, data = csr.row_start, csr.indptr, csr.indices, csr.data
    n_members = members.size
    budget = max_sweeps * n_members
    work = 0
    done = np.zeros(groups.size - 1, np.bool_)
    start = -np.inf if maximise else np.inf
    widest = 0.0
    for b in range(blocks.size - 1):
        last = np.inf
        once = blocks[b + 1] - blocks[b] == 1 and not _returns(
            csr, groups, members, skip, blocks[b])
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
def _returns(csr, groups, members, skip, g):
    """Whether a row of group g (not skipped) has an entry back into the group."""
    row_start, indptr, indices, data = csr.row_start, csr.indptr, csr.indices, csr.data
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
def greedy(csr, values, groups, members, skip, maximise, rows):
    """Per group, the first best row by ``values`` among its rows that are not skipped,
    written (in place) as ``rows`` of the member that owns it; returns that member per
    group (a MEC's exit state; the others need a way to it)."""
    row_start, indptr, indices, data = csr.row_start, csr.indptr, csr.indices, csr.data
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
def absorbing_at(csr, stop):
    """The CSR arrays of the MDP with the ``stop`` states made absorbing (a self-loop each,
    the other rows kept in place): ``(row_start, old_row, indptr, indices, data)``, where
    ``old_row`` is each new row's row in the original (-1 for a self-loop)."""
    row_start, indptr, indices, data = csr.row_start, csr.indptr, csr.indices, csr.data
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


@njit(cache=True, nogil=True)
def swept_rows(csr, reward, gamma, allowed, states):
    """The ``allowed`` rows of ``states``, state i of the result being ``states[i]``, each
    with its self-loops solved: ``(row_start, indptr, indices, data, reward, unit)``, the
    first five as :class:`rtplan.mdp.core.CSR` takes them, each row's entries in their
    order, those to states outside ``states`` left out.

    A row r of s with ``gamma * P(s | r) = b < 1`` is kept as its entries to the other
    states and its reward, each times ``unit[r] = 1 / (1 - b)``: its value ``(reward[r] +
    gamma * sum_{j != s} P(j | r) v[j]) / (1 - b)`` is then the plain ``reward + gamma *
    P v`` of the copy, which :func:`verified_iteration` sweeps without looking for
    self-loops (see there why the update solves them). A row that returns surely (b = 1)
    is kept as it is, its self-loop included, and ``unit`` infinite (its time to leave).
    Rows without a self-loop are copied exactly (``unit`` 1).

    The sweeps hold every state outside ``states`` at 0: each sum is then the one it takes
    on the whole MDP (an entry left out added a product of 0), and a sweep reads the arrays
    front to back instead of jumping to each state's rows."""
    row_start, indptr, indices, data = csr.row_start, csr.indptr, csr.indices, csr.data
    place = np.full(row_start.size - 1, -1, np.int64)
    for i in range(states.size):
        place[states[i]] = i
    # one pass, into arrays as long as the whole MDP's, cut to length after: a first pass
    # to count would cost as much as this one (half of it reading ``place`` at random)
    new_start = np.empty(states.size + 1, np.int64)
    new_indptr = np.empty(indptr.size, np.int64)
    new_indices = np.empty(indices.size, np.int64)
    new_data = np.empty(data.size)
    new_reward = np.empty(reward.size)
    new_unit = np.empty(reward.size)
    r_new, e_new = 0, 0
    new_indptr[0] = 0
    for i in range(states.size):
        new_start[i] = r_new
        s = states[i]
        for r in range(row_start[s], row_start[s + 1]):
            if not allowed[r]:
                continue
            back = 0.0
            for j in range(indptr[r], indptr[r + 1]):
                if indices[j] == s:
                    back += data[j]
            loop = gamma * back
            unit = 1.0 / (1.0 - loop) if loop < 1.0 else np.inf
            solved = loop < 1.0
            for j in range(indptr[r], indptr[r + 1]):
                t = place[indices[j]]
                if t >= 0 and not (solved and t == i):
                    new_indices[e_new] = t
                    new_data[e_new] = data[j] * unit if solved else data[j]
                    e_new += 1
            new_reward[r_new] = reward[r] * unit if solved else reward[r]
            new_unit[r_new] = unit
            r_new += 1
            new_indptr[r_new] = e_new
    new_start[states.size] = r_new
    return (new_start, new_indptr[:r_new + 1].copy(), new_indices[:e_new].copy(),
            new_data[:e_new].copy(), new_reward[:r_new].copy(), new_unit[:r_new].copy())


@njit(cache=True, nogil=True, inline="always")
def _backup(csr, reward, gamma, allowed, maximise, v, s):
    """The best ``reward[r] + gamma * sum_j P(j | r) v[j]`` over the allowed rows r of s,
    and the first row that attains it (s's first row if none is allowed)."""
    row_start, indptr, indices, data = csr.row_start, csr.indptr, csr.indices, csr.data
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
def bellman(csr, reward, gamma, allowed, maximise, values, states):
    """``(best, rows)``: for each of ``states``, the best ``reward[r] + gamma * (P v)[r]``
    over its ``allowed`` rows and the first row that attains it."""
    best = np.empty(states.size)
    rows = np.empty(states.size, np.int64)
    for i in range(states.size):
        best[i], rows[i] = _backup(csr, reward, gamma, allowed, maximise, values, states[i])
    return best, rows


VERIFY_SWEEPS = 4       # sweeps a guess gets to prove itself
VERIFY_MOST = 8         # and up to these where its moves are settling (:func:`sweeps_again`)
PROVEN, UNPROVEN, STALLED = 0, 1, 2     # what :func:`verified_iteration` returns with
# a block is not handed back for fewer updates than this (~0.3 ms): what the caller's exact
# solve of even a small block costs in Python
STALL_FLOOR = 10_000
STALL_AHEAD = 8
# a guess's width, as a share of the precision: the rest leaves room for what the blocks
# upstream inherit (the rounding of each block's sums) within the bound
GUESS = 0.9
# a sweep "does not rise" if no value rises by more than an ulp or two (relative to
# max(1, |v|)): where the block leaks nothing in a step, T l = l holds exactly, and the
# sweep's own rounding decides the sign, as it decides every comparison of T u with u
ROUNDING = 2 * 2.220446049250313e-16
# a chain's time to leave its block is iterated with its values until no value rises by more
# than this (in steps), for at most this many sweeps: a block that takes longer to settle
# leaks too slowly for a guess shaped by it (:func:`_shaped_guess`) to fit the precision
LEAVE_SETTLED = 0.9
LEAVE_SWEEPS = 30


@njit(cache=True, nogil=True)
def verified_iteration(csr, reward, unit, gamma, maximise, blocks, values, lower, upper,
                       precision, max_sweeps, start, work, scale, centred, stall, patient,
                       late):
    """Topological Gauss-Seidel value iteration (in place on ``values``), each result proven
    by a sub- and a super-solution, as optimistic value iteration does (Hartmanns &
    Kaminski, CAV 2020), on the rows :func:`swept_rows` copies: the states are numbered in
    the order they are swept, every row is one to optimise over, and the states outside
    are held at 0 (their entries left out).

    The states ``blocks[b]..blocks[b+1] - 1`` are a strongly connected component, every
    block after those it leads to; each is solved on its own, iterated and its bounds
    proven, before the next, which sees its proven bounds.

    Each update solves the state's self-loops (the copy's rows have them solved, and
    ``unit`` is each row's factor, :func:`swept_rows`): a row r with ``gamma * P(s | r) =
    b < 1`` is worth ``(reward[r] + gamma * sum_{j != s} P(j | r) v[j]) / (1 - b)``, and the
    best of these is the fixpoint of s's own Bellman equation (``x = best_r (a_r + b_r x)``
    holds exactly at ``x = best_r a_r / (1 - b_r)``, as each ``a_r + b_r x - x`` has the
    sign of ``a_r / (1 - b_r) - x``); a row that returns surely (b = 1) is taken as it is.
    The iteration keeps the Bellman operator's fixpoint and settles an absorbing state in
    one sweep, where the plain update needs ~log(precision) / log(gamma) of them. A block of
    one state without a sure return is therefore at its fixpoint after one update, and so
    are its bounds after one update each, from its successors' bounds.

    Where the Bellman operator T has a unique fixpoint v* and is monotone (a discount below
    1; or a total reward where every strategy reaches the target, or where every strategy
    that does not costs infinitely much: Bertsekas & Tsitsiklis's stochastic shortest
    paths), ``T u <= u`` proves ``u >= v*`` and ``T l >= l`` proves ``l <= v*``. A sweep of
    a block in which no value of u rises proves it on the block: each update saw values no
    higher than the ones it left, so by monotonicity ``T u <= u`` there (for l, none falls;
    either up to the sweep's rounding, :data:`ROUNDING`).

    The guesses come from the iterate v, extrapolated. Once its largest change d (relative
    to ``max(1, |v|)``) shrinks at a rate rho a sweep (the slower of the last two), what
    is left to v* is about ``d * rho / (1 - rho)``; and if rho is steady, the limit is
    about ``c = v + delta * rho / (1 - rho)``, delta each state's last change, with an
    error of about ``d * |rho - rho_before| / (1 - rho)^2``. A block is guessed once
    either estimate is within half the precision; after a failed guess, not before the
    iteration has done as much work again (failures cost at most half the work). A guess
    is ``c -+ width``, of :data:`GUESS` times ``precision * max(1, |c_s|)``, each state's
    own, and if that fails, of one for all, ``precision * scale`` (scale the largest
    ``max(1, |c|)`` so far), which a discount makes inductive as soon as ``T c - c <= (1 -
    gamma) * width``; either no narrower on each side than the bounds of the block's
    successors outside it lie from their values (:func:`_inherited`), or it could not
    hold where the block leaks little. It gets :data:`VERIFY_SWEEPS` sweeps of each bound,
    up to :data:`VERIFY_MOST` where its moves are settling and fewer where one moves it by
    more than its width (:func:`sweeps_again`; swept as above, which lets a guess settle
    where the block leaks slowly: a state whose rows all stay in the block cannot fall in
    one sweep from a guess that the iterate's own last rise exceeds), and is kept if its
    bounds are within ``2 * precision * scale`` of each other. The block's ``values`` are
    then the midpoints of its bounds: each within ``precision * scale`` of v*. On a block
    of a Markov chain (one row per state) the guess is shaped by the block's time to
    leave instead (:func:`_shaped_guess`), which one sweep proves as soon as the largest
    residuals of the centre, above and below, times the longest time to leave fit twice the
    precision; after a shaped guess too wide, the next waits until its width, shrinking as
    it did since the one before, fits (:func:`shaped_wait`). Where only one bound held, the
    iterate moves to it (:func:`_adopt`) and goes on from there with the rate it had: the
    rate of the slowest mode, which the move does not change; until the rate it sees again
    is as slow, its own changes are no steady guide (the move leaves a rough remainder in
    the faster modes).

    A block can be handed back instead (``stall`` sweeps of it, 0 never): once the
    iteration has done more than ``stall`` sweeps of the block (and more than
    :data:`STALL_FLOOR` updates) and predicts from its rate :data:`STALL_AHEAD` times as
    many more before its guess settles, or has no shrinking rate yet (a slow leak; a block
    that contracts by 0.85 a sweep is proven in ~130, and is cheaper iterated than
    factored), the call returns it *stalled*, for the
    caller to solve it exactly; the next call, from that block (``start``) with
    ``centred``, guesses around the values it left there at once (the proof is the same
    sweeps of the same guesses: an exact solve only gives them a better centre), and
    iterates on if that fails (and may stall again). Block ``patient`` stalls only after
    ``late`` sweeps of it instead (0: never).

    ``lower`` and ``upper`` (in and out) hold the bounds of the blocks before ``start``,
    ``work`` the updates done before (the budget is ``max_sweeps`` sweeps over all
    states in all), ``scale`` the largest ``max(1, |v|)`` proven so far. Returns
    ``(block, work, scale, status)``: :data:`PROVEN` (every block, ``block`` past the
    last), :data:`UNPROVEN` (the budget ran out in ``block``; the states of unproven blocks
    keep their iterate as both bounds) or :data:`STALLED` (``block`` handed back)."""
    sign = 1.0 if maximise else -1.0
    delta = np.zeros(values.size)
    leave = np.zeros(values.size)       # per block, its proven time to leave, once needed
    budget = max_sweeps * max(values.size, 1)
    block_of = np.full(values.size, -1, np.int64)
    for b in range(blocks.size - 1):
        block_of[blocks[b]:blocks[b + 1]] = b
    for b in range(start, blocks.size - 1):
        first, last = blocks[b], blocks[b + 1]
        if first == last:                                # no states at all
            continue
        previous, last_rate, resume = -1.0, 1.0, 0       # no change yet
        known = 0.0             # the rate seen before the iterate last moved to a bound
        inherited = np.full(2, -1.0)                     # not yet measured
        longest = np.inf        # the time to leave, on a chain: not known yet
        proven = False
        if last - first == 1:                   # both bounds at once, from the successors'
            s = first
            proven = _lone_bounds(csr, reward, gamma, sign, s, lower, upper)
            work += 1
            if proven:
                values[s] = 0.5 * (lower[s] + upper[s])
                scale = max(scale, abs(values[s]))
                continue
        began = work
        # on a Markov chain the time to leave is iterated with the values until it settles
        timed = last - first > 1 and _one_row(csr, first, last)
        if timed:
            leave[first:last] = 1.0
        timing, leave_before, timed_sweeps = timed, np.inf, 0
        swept, shaped_at, shaped_over = 0, 0, 0.0       # the last failed shaped guess's
        if centred and b == start:              # an exact solve's values: guess at once
            inherited[:] = _inherited(csr, first, last, block_of, lower, upper, values)
            proven, scale, work, _, _ = _guess(csr, reward, gamma, sign, first, last, values,
                                               delta, 0.0, inherited, lower, upper, precision,
                                               scale, work, budget, leave, longest)
        while work < budget and not proven:
            if timing:                  # a specialisation each: no test in the loop
                change, _, _, leave_rise = _block_sweep(
                    csr, reward, gamma, sign, first, last, values, delta, leave, unit)
                timed_sweeps += 1
                if leave_rise <= LEAVE_SETTLED:
                    longest = _leave_bound(csr, gamma, first, last, leave)
                    timing = False
                elif not _may_settle(leave_rise, leave_before, LEAVE_SWEEPS - timed_sweeps):
                    timing = False
                leave_before = leave_rise
            else:
                change, _, _, _ = _block_sweep(csr, reward, gamma, sign, first, last, values,
                                               delta)
            work += last - first
            swept += 1
            rate = change / previous if previous > 0.0 else 0.0
            # the slower of the last two rates (none before the third sweep: the first
            # change, from where the iteration starts, tells nothing of the rate)
            slow, steady = max(rate, last_rate, known), max(abs(rate - last_rate), known - rate)
            last_rate = rate if previous >= 0.0 else (known if known > 0.0 else 1.0)
            previous = change
            limit = late if b == patient else stall
            if limit > 0 and last - first > 1 and \
                    work - began > max(limit * (last - first), STALL_FLOOR) and \
                    _updates_left(change, slow, precision, last - first) > \
                    STALL_AHEAD * limit * (last - first):
                if timed:
                    leave[first:last] = 0.0
                return b, work, scale, STALLED
            if slow >= 1.0 or work < resume:    # no rate yet, or no shrinking; or waiting
                continue
            left = change * slow / (1.0 - slow)
            # the extrapolation's own error, from the rate's last change
            unsure = change * steady / (1.0 - slow) ** 2
            if min(left, unsure) > 0.5 * precision:
                continue
            spent = work
            if inherited[0] < 0.0:
                inherited[:] = _inherited(csr, first, last, block_of, lower, upper, values)
            ahead = max(rate, known)
            proven, scale, work, held, over = _guess(
                csr, reward, gamma, sign, first, last, values, delta, ahead / (1.0 - ahead),
                inherited, lower, upper, precision, scale, work, budget, leave, longest)
            if not proven and change == 0.0:        # the iterate is still; so is its guess
                break

            if not proven and held != 0 and _adopt(first, last, values, lower, upper, held):
                # a new start: its first changes tell nothing of the rate, which is the
                # one seen so far (the slowest mode's, which the move does not change)
                previous, last_rate, known = -1.0, ahead, ahead
            # the next guess not before the iteration has done the work this one took:
            # failures cost at most half
            resume = 2 * work - spent
            if not proven and over > 1.0:
                resume = max(resume, work + shaped_wait(over, shaped_over, swept - shaped_at)
                             * (last - first))
                shaped_at, shaped_over = swept, over
        if timed:                       # 0 outside the next chain's block, as it needs
            leave[first:last] = 0.0
        if not proven:
            for s in range(first, last):
                lower[s], upper[s] = values[s], values[s]
            return b, work, scale, UNPROVEN
        for s in range(first, last):
            values[s] = 0.5 * (lower[s] + upper[s])
    return blocks.size - 1, work, scale, PROVEN


@njit(cache=True, nogil=True)
def shaped_wait(over, before, sweeps):
    """The sweeps to wait before a chain's next shaped guess (:func:`_shaped_guess`) after
    one ``over`` times too wide, ``sweeps`` after one ``before`` times too wide (0: none):
    until the width, shrinking at the rate it shrank between them, fits. None without such
    a rate: each pass to measure a guess's width costs about a sweep."""
    if not 1.0 < over < before or sweeps <= 0:
        return 0
    rate = (over / before) ** (1.0 / sweeps)
    return int(np.ceil(np.log(over) / -np.log(rate)))


@njit(cache=True, nogil=True)
def _adopt(first, last, values, lower, upper, held):
    """After a guess of which only one bound held (``held``: 1 the lower, -1 the upper),
    the iterate moves to that bound where it lies beyond it on the side it comes from:
    the bound is the extrapolation, proven to lie on the iterate's side of the fixpoint, and
    the gain is kept instead of thrown away with the guess (summed over four random models
    of 50,000 states, 20-32 % fewer sweeps at a precision of 1e-6 and 9-10 % at 1e-9; not
    fewer on every model). The fixpoint is unique
    and the iteration converges from any start: the move is for speed, the proof stays with
    the guesses. Whether any value of the block ``first..last - 1`` moved."""
    moved = False
    for s in range(first, last):
        bound = lower[s] if held > 0 else upper[s]
        if (bound > values[s]) if held > 0 else (bound < values[s]):
            values[s] = bound
            moved = True
    return moved


@njit(cache=True, nogil=True)
def _updates_left(change, rate, precision, size):
    """The updates the iteration of a block of ``size`` states still needs, predicted from
    its last change and the rate it shrinks at, until the change left to the limit, ``change
    * rate / (1 - rate)``, is within half the precision (as :func:`verified_iteration`
    guesses): 0 if it is already, and the most an int64 holds if the changes do not shrink
    (or before a rate is known)."""
    most = 2 ** 62
    if change <= 0.0:
        return 0
    if rate <= 0.0 or rate >= 1.0:
        return most
    left = change * rate / (1.0 - rate)
    if left <= 0.5 * precision:
        return 0
    return int(min(np.log(0.5 * precision / left) / np.log(rate), most / size)) * size


@njit(cache=True, nogil=True)
def _guess(csr, reward, gamma, sign, first, last, values, delta, ahead, inherited, lower,
           upper, precision, scale, work, budget, leave, longest):
    """Guesses the bounds of the block ``first..last - 1`` as ``c = values + ahead *
    delta`` plus the width above and minus it below, each no narrower than the
    ``inherited`` one (above, below), and sweeps them (see :func:`verified_iteration`):
    ``(proven, scale, work, held, over)``, ``held`` 1 if only the lower bound held, -1 if
    only the upper, else 0. On a Markov chain whose time to leave is known (``leave``, at
    most ``longest``, finite and positive), and whose successors' bounds leave room, the
    guess is shaped by it instead (:func:`_shaped_guess`), and ``over`` is its width over
    the room (0 for the other guesses)."""
    block = np.arange(first, last)
    centre = values[block] + ahead * delta[block]     # delta is overwritten below
    block_scale = max(scale, np.max(np.abs(centre)))
    # the shaped width is added to the inherited one (not their larger): it needs room left
    if 0.0 < longest < np.inf and max(inherited[0], inherited[1]) <= \
            0.5 * GUESS * precision * block_scale:
        proven, work, over = _shaped_guess(csr, reward, gamma, sign, first, last, values,
                                           delta, centre, inherited, lower, upper,
                                           GUESS * precision * block_scale, block_scale, work,
                                           budget, leave, longest)
        return proven, (block_scale if proven else scale), work, 0, over
    for uniform in range(2 if block_scale > 1.0 else 1):    # the same where all |c| <= 1
        for i in range(block.size):
            width = GUESS * precision * (block_scale if uniform else max(1.0, abs(centre[i])))
            lower[block[i]] = centre[i] - max(width, inherited[1])
            upper[block[i]] = centre[i] + max(width, inherited[0])
        up_done, low_done, work = _sweep_bounds(
            csr, reward, gamma, sign, first, last, lower, upper, delta, work, budget,
            max(GUESS * precision * block_scale, inherited[0], inherited[1]))
        if work >= budget and not (up_done and low_done):
            return False, scale, work, 0, 0.0
        if up_done and low_done:
            tight = True
            for s in block:
                tight &= upper[s] - lower[s] <= 2.0 * precision * block_scale
            if tight:
                return True, block_scale, work, 0, 0.0
    return False, scale, work, (1 if low_done else 0) - (1 if up_done else 0), 0.0


@njit(cache=True, nogil=True)
def _shaped_guess(csr, reward, gamma, sign, first, last, values, delta, centre, inherited,
                  lower, upper, room, block_scale, work, budget, leave, longest):
    """The guess ``c + above + d_up * tau`` and ``c - below - d_down * tau`` on the block
    ``first..last - 1`` around ``centre`` (c), tau its time to leave (``leave``, at most
    ``longest``: :func:`_leave_bound`), ``(above, below)`` the ``inherited`` widths and
    ``d_up`` a little more than the largest ``T c - c`` (``d_down``: ``c - T c``), measured
    by one pass; swept as :func:`_guess` sweeps its guesses, if the two bounds lie within
    ``2 * room`` of each other (then their midpoint is within ``room`` of either).
    ``(proven, work, over)``, ``over`` the width between them over ``2 * room``.

    Such a guess is inductive by construction: the rows of T are (sub-)stochastic and ``tau
    >= 1 + gamma * P_block tau``, so ``T u - u <= (T c - c) - d_up <= 0`` for the upper
    guess u (likewise below), where a guess of one width for all fails wherever a state's
    row stays in the block (there ``T u - u = T c - c``): one sweep proves it, as soon as
    the largest residuals times the longest time to leave fit the room."""
    kept = values[first:last].copy()
    values[first:last] = centre
    rise, fall = 0.0, 0.0
    every_row = np.ones(reward.size, np.bool_)      # the copy holds only rows to optimise over
    for i in range(last - first):
        q = _backup(csr, reward, gamma, every_row, sign > 0.0, values, first + i)[0]
        rise, fall = max(rise, q - centre[i]), max(fall, centre[i] - q)
    values[first:last] = kept
    work += last - first
    # a margin over the residuals: the slack that lets rounding not decide the proof
    d_up, d_down = 1.125 * rise + ROUNDING * block_scale, 1.125 * fall + ROUNDING * block_scale
    over = (inherited[0] + inherited[1] + (d_up + d_down) * longest) / (2.0 * room)
    if over > 1.0:
        return False, work, over
    for i in range(last - first):
        s = first + i
        upper[s] = centre[i] + inherited[0] + d_up * leave[s]
        lower[s] = centre[i] - inherited[1] - d_down * leave[s]
    up_done, low_done, work = _sweep_bounds(csr, reward, gamma, sign, first, last, lower, upper,
                                            delta, work, budget, 2.0 * room)
    return up_done and low_done, work, over


@njit(cache=True, nogil=True)
def _sweep_bounds(csr, reward, gamma, sign, first, last, lower, upper, delta, work, budget,
                  width):
    """Sweeps of each guessed bound of the block ``first..last - 1`` (in place), each
    until one sweep proves it (the upper one rises nowhere, the lower one falls nowhere, up
    to :data:`ROUNDING`), :func:`sweeps_again` gives it up, or the ``budget`` of updates runs
    out: ``(upper proven, lower proven, work)``. ``width`` is the guess's, at most, from its
    centre."""
    up_done, low_done = False, False
    up_on, low_on = True, True          # still swept
    up_last, low_last = np.inf, np.inf
    for k in range(VERIFY_MOST):
        if work >= budget:
            break
        if up_on and not up_done:
            rise = _block_sweep(csr, reward, gamma, sign, first, last, upper, delta)[1]
            work += last - first
            up_done = rise <= ROUNDING
            up_on = sweeps_again(rise, up_last, k, width)
            up_last = rise
        if low_on and not low_done:
            fall = _block_sweep(csr, reward, gamma, sign, first, last, lower, delta)[2]
            work += last - first
            low_done = fall <= ROUNDING
            low_on = sweeps_again(fall, low_last, k, width)
            low_last = fall
        if (up_done or not up_on) and (low_done or not low_on):
            break
    return up_done, low_done, work


@njit(cache=True, nogil=True)
def sweeps_again(change, before, k, width):
    """Whether a guessed bound is swept once more after its ``k``-th sweep (from 0), which
    moved it the wrong way (the upper one up, the lower one down) by ``change`` at most,
    relative to ``max(1, |v|)``, the sweep before by ``before`` (infinite before the first).

    Not once a sweep moved it by more than the guess's ``width`` (its largest distance from
    the centre, absolute: at least the relative one, so the test errs towards sweeping on):
    its residual is beyond what the guess allows for. Else for :data:`VERIFY_SWEEPS` sweeps,
    and then on, up to :data:`VERIFY_MOST`, while its moves, shrinking as they shrank in the
    last sweep, are predicted to fall within :data:`ROUNDING` in the sweeps left: a bound of
    a block that leaks little settles as its moves reach the states that leak, faster than
    geometrically, and one sweep short of its proof it would be thrown away with the work it
    took (at 10^5 states, the long-run minimum in 78 sweeps instead of 95)."""
    if change > width:
        return False
    if k + 1 < VERIFY_SWEEPS:
        return True
    return k + 1 < VERIFY_MOST and change < before and \
        change * (change / before) ** (VERIFY_MOST - k - 1) <= ROUNDING


@njit(cache=True, nogil=True)
def _leave_bound(csr, gamma, first, last, leave):
    """The time to leave the block ``first..last - 1`` (a Markov chain's, ``leave``: 0
    outside it), iterated by :func:`_block_sweep` from 1 until no value rose by
    :data:`LEAVE_SETTLED`, made a super-solution of its equation, ``tau >= 1 + gamma *
    sum_t P(t | s) tau(t)`` in each state s of the block: such a sub-solution has ``tau -
    gamma P tau >= 1 - LEAVE_SETTLED > 0`` (a sweep's later rises add at most that to ``P
    tau``), and ``tau / min(tau - gamma P tau)`` is a super-solution, P being linear and
    positive. Scales ``leave`` so and returns its largest value; a discount below 1 caps it
    at ``1 / (1 - gamma)``, which is one too.

    (An MDP's guesses would need the longest time over all rows: tried so, every MDP form
    of ``analyses/bench/check.py`` took more sweeps, ``Pmax`` with 20 % traps at 10^5
    states 116 instead of 68, so an MDP's guesses keep their constant widths.)"""
    row_start, indptr, indices, data = csr.row_start, csr.indptr, csr.indices, csr.data
    least, top = np.inf, 0.0
    for s in range(first, last):
        for r in range(row_start[s], row_start[s + 1]):
            ahead = 0.0
            for j in range(indptr[r], indptr[r + 1]):
                ahead += data[j] * leave[indices[j]]
            least, top = min(least, leave[s] - gamma * ahead), max(top, leave[s])
    cap = 1.0 / (1.0 - gamma) if gamma < 1.0 else np.inf
    least -= 4.0 * ROUNDING * top          # the sums' rounding
    if not least > 0.0:
        return cap
    stretch = (1.0 + 4.0 * ROUNDING) / least
    for s in range(first, last):
        leave[s] = min(leave[s] * stretch, cap)
    return min(top * stretch, cap)


@njit(cache=True, nogil=True)
def _may_settle(rise, before, sweeps):
    """Whether the time to leave, rising by ``rise`` in its last sweep and ``before`` in the
    one before, may settle (rise by :data:`LEAVE_SETTLED` at most) within ``sweeps`` more:
    its rises shrink geometrically, as the values' changes do."""
    if not np.isfinite(rise) or sweeps <= 0:
        return False
    if not np.isfinite(before):
        return True
    rate = rise / before
    return rate < 1.0 and np.log(LEAVE_SETTLED / rise) / np.log(rate) <= sweeps


@njit(cache=True, nogil=True)
def _one_row(csr, first, last):
    """Whether every state of the block ``first..last - 1`` has one row: a Markov chain
    there."""
    for s in range(first, last):
        if csr.row_start[s + 1] - csr.row_start[s] != 1:
            return False
    return True


@njit(cache=True, nogil=True)
def _lone_bounds(csr, reward, gamma, sign, s, lower, upper):
    """The update of :func:`_block_sweep` on the bounds of a state that is a block alone,
    both in one pass over its rows; whether it solved them (no row returns surely, so
    they are the fixpoint from the successors' bounds, and proven as those are)."""
    row_start, indptr, indices, data = csr.row_start, csr.indptr, csr.indices, csr.data
    low, high, solved = -np.inf, -np.inf, True
    for r in range(row_start[s], row_start[s + 1]):
        out_low, out_high, back = 0.0, 0.0, 0.0
        for j in range(indptr[r], indptr[r + 1]):
            t = indices[j]
            if t == s:
                back += data[j]
            else:
                out_low += data[j] * lower[t]
                out_high += data[j] * upper[t]
        loop = gamma * back
        if loop >= 1.0:
            solved = False
            continue
        low = max(low, sign * (reward[r] + gamma * out_low) / (1.0 - loop))
        high = max(high, sign * (reward[r] + gamma * out_high) / (1.0 - loop))
    if solved:
        lower[s], upper[s] = sign * low, sign * high
    return solved


@njit(cache=True, nogil=True)
def _inherited(csr, first, last, block_of, lower, upper, values):
    """How far the bounds of the successors outside the block ``first..last - 1`` lie
    from their values, above and below, at most: ``(above, below)``. A guess narrower than
    that cannot hold where the block leaks little."""
    row_start, indptr, indices, data = csr.row_start, csr.indptr, csr.indices, csr.data
    above, below = 0.0, 0.0
    own = block_of[first]
    for s in range(first, last):
        for r in range(row_start[s], row_start[s + 1]):
            for j in range(indptr[r], indptr[r + 1]):
                t = indices[j]
                if data[j] > 0.0 and block_of[t] != own:
                    above = max(above, upper[t] - values[t])
                    below = max(below, values[t] - lower[t])
    return above, below


@njit(cache=True, nogil=True)
def _block_sweep(csr, reward, gamma, sign, first, last, values, delta, leave=None, unit=None):
    """One Gauss-Seidel sweep over the states ``first..last - 1`` of :func:`swept_rows`'
    copy, whose rows have their self-loops solved (see :func:`verified_iteration`):
    ``(change, rise, fall, leave_rise)``, the largest change, rise and fall relative to
    ``max(1, |v|)`` (0 if none; each state's change is written to ``delta``), and, with
    ``leave`` and the rows' ``unit`` (on a block of a Markov chain, ``leave`` 0 outside it),
    the largest rise of the time to leave updated along the same rows, ``leave(s) =
    unit[r] + gamma * sum_t P(t | r) leave(t)`` (the copy's rows: infinite where a row
    returns surely): the rows are loaded once for both. (The update is written out here: a
    call per state to a compiled helper, even inlined, takes ~1.4 times as long.)"""
    row_start, indptr, indices, data = csr.row_start, csr.indptr, csr.indices, csr.data
    rise, fall, leave_rise = 0.0, 0.0, 0.0
    timed = leave is not None and unit is not None
    for s in range(first, last):
        best = -np.inf
        for r in range(row_start[s], row_start[s + 1]):
            out, ahead = 0.0, 0.0
            for j in range(indptr[r], indptr[r + 1]):
                out += data[j] * values[indices[j]]
                if timed:
                    ahead += data[j] * leave[indices[j]]
            best = max(best, sign * (reward[r] + gamma * out))   # no branch on the data
            if timed:
                steps = unit[r] + gamma * ahead
                leave_rise = max(leave_rise, steps - leave[s])
                leave[s] = steps
        t = sign * best
        delta[s] = t - values[s]
        step = delta[s] / max(1.0, abs(t))
        rise, fall = max(rise, step), max(fall, -step)
        values[s] = t
    return max(rise, fall), rise, fall, leave_rise
