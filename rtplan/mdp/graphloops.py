"""Compiled loops of the graph pre-computation (:mod:`rtplan.mdp.graph`) on an MDP's CSR arrays.

Every loop reads the positive-probability entries only and runs in time linear in them
(``prob1e`` and :func:`end_components` once per round of their outer fixpoint). The backward
searches read :func:`rows_by_target`, the rows with an entry into each state.

Arguments, as in :class:`~rtplan.mdp.MDP`: ``row_start`` (n_states + 1), ``row_state``
(n_rows), ``indptr`` (n_rows + 1), ``indices`` and ``data`` (one per entry); ``offsets``,
``into`` and ``source`` are :func:`rows_by_target`'s index. The searches' inner loops read
that index in order and test a state's mark (one byte) before anything else: on large
models the time goes to cache misses, not arithmetic.
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True, nogil=True)
def distinct_grouped_edges(src, dst, n):
    """The edges ``src -> dst`` with the repeats within each run of one source dropped
    (``mark[d]``: the last source that reached d); a source whose edges are in several runs
    keeps a repeat per run, which a sweep over the edges does not mind."""
    mark = np.full(n, -1, np.int64)
    out_src = np.empty(src.size, np.int64)
    out_dst = np.empty(src.size, np.int64)
    k = 0
    for e in range(src.size):
        s, d = src[e], dst[e]
        if mark[d] != s:
            mark[d] = s
            out_src[k], out_dst[k] = s, d
            k += 1
    return out_src[:k], out_dst[:k]


@njit(cache=True, nogil=True)
def rows_by_target(n_states, row_state, csr, like):
    """``(offsets, into, source)``: the rows with a positive entry into state t are
    ``into[offsets[t]:offsets[t+1]]``, a row once per such entry (a counting sort), and
    ``source`` their states (``row_state[into]``); of the integer type of ``like``."""
    indptr, indices, data = csr.indptr, csr.indices, csr.data
    counts = np.zeros(n_states + 1, like.dtype)
    for j in range(indices.size):
        if data[j] > 0:
            counts[indices[j] + 1] += 1
    offsets = np.cumsum(counts).astype(like.dtype)
    fill = offsets[:-1].copy()
    into = np.empty(offsets[-1], like.dtype)
    source = np.empty(offsets[-1], like.dtype)
    for r in range(indptr.size - 1):
        for j in range(indptr[r], indptr[r + 1]):
            if data[j] > 0:
                t = indices[j]
                into[fill[t]] = r
                source[fill[t]] = row_state[r]
                fill[t] += 1
    return offsets, into, source


@njit(cache=True, nogil=True)
def backward_search(offsets, into, source, start, blocked, row_ok, row_of):
    """The states with a path into ``start`` along rows with ``row_ok`` that enters no
    ``blocked`` state before it arrives (``start`` included). ``row_of[s]`` is set, for each
    state s found, to the row that its path leaves by (``row_of`` is written in place; the
    start states keep theirs): an attractor strategy."""
    n = start.size
    closed = np.zeros(n, np.uint8)         # found or blocked: not to be entered again
    stack = np.empty(n, np.int64)
    top = 0
    for s in range(n):
        if start[s]:
            closed[s] = 1
            stack[top] = s
            top += 1
        elif blocked[s]:
            closed[s] = 2
    while top:
        top -= 1
        t = stack[top]
        for i in range(offsets[t], offsets[t + 1]):
            s = source[i]
            if closed[s] == 0 and row_ok[into[i]]:
                closed[s] = 1
                row_of[s] = into[i]
                stack[top] = s
                top += 1
    return closed == 1


@njit(cache=True, nogil=True)
def _drop(offsets, into, source, u, keep, leaving, allowed, stack, top):
    """Remove the ``top`` states on ``stack`` from ``u`` (already unmarked there), and with
    them, state by state, every state whose last row that stays in ``u`` goes: ``leaving``
    counts each row's entries out of ``u``, ``allowed`` each state's rows with none. The
    ``keep`` states are never dropped."""
    while top:
        top -= 1
        t = stack[top]
        for i in range(offsets[t], offsets[t + 1]):
            r = into[i]
            if leaving[r] == 0:
                s = source[i]
                allowed[s] -= 1
                if allowed[s] == 0 and u[s] and not keep[s]:
                    u[s] = False
                    stack[top] = s
                    top += 1
            leaving[r] += 1


@njit(cache=True, nogil=True)
def _peel(row_state, csr, offsets, into, source, u, keep, row_ok):
    """Shrink ``u`` (in place) to its greatest subset in which every state outside ``keep``
    has a row (among the ``row_ok`` ones) that stays in it: a row counts its entries that
    lead out of ``u`` (a row not ok starts at 1, so it never stays), a state its rows with
    none; states go as their last such row goes, and with them, backwards, what relied on
    them. Returns the counts, ``(leaving, allowed)``, for :func:`_drop` to go on with."""
    indptr, indices, data = csr.indptr, csr.indices, csr.data
    n = u.size
    leaving = np.zeros(row_state.size, np.int64)
    allowed = np.zeros(n, np.int64)
    for r in range(row_state.size):
        if not row_ok[r]:
            leaving[r] = 1
        for j in range(indptr[r], indptr[r + 1]):
            if data[j] > 0 and not u[indices[j]]:
                leaving[r] += 1
        if leaving[r] == 0:
            allowed[row_state[r]] += 1
    stack = np.empty(n, np.int64)
    top = 0
    for s in range(n):
        if u[s] and allowed[s] == 0 and not keep[s]:
            u[s] = False
            stack[top] = s
            top += 1
    _drop(offsets, into, source, u, keep, leaving, allowed, stack, top)
    return leaving, allowed


@njit(cache=True, nogil=True)
def prob0e(csr, row_state, offsets, into, source, target):
    """``(states, rows)``: the greatest set of non-target states in which every state has a
    row that stays in the set (P_min(reach target) = 0), and the first such row of each of
    them (elsewhere, the state's first row): a strategy that never leaves."""
    row_start = csr.row_start
    inside = ~target
    leaving, _ = _peel(row_state, csr, offsets, into, source, inside, target,
                       np.ones(row_state.size, np.bool_))
    rows = row_start[:-1].copy()
    for s in range(inside.size):
        if inside[s]:
            for r in range(row_start[s], row_start[s + 1]):
                if leaving[r] == 0:
                    rows[s] = r
                    break
    return inside, rows


@njit(cache=True, nogil=True)
def prob1e(csr, row_state, offsets, into, source, target, reach):
    """``(states, rows)``: the states where some strategy reaches ``target`` almost surely
    (Baier & Katoen, Alg. 47), and such a strategy there: each state's row into a state
    nearer the target that never leaves the set (the target's own states keep their first).

    The outer fixpoint shrinks ``u`` from ``reach``, the states with a path to the target
    (what its first round from all states would give); each round keeps the states that
    reach the target along rows whose every successor is in ``u``. Between rounds, a state
    left without such a row is dropped at once, and so on backwards (no search can keep
    it), so that fewer rounds of searching are needed."""
    row_start = csr.row_start
    n = target.size
    u = reach.copy()
    leaving, allowed = _peel(row_state, csr, offsets, into, source, u, target,
                             np.ones(row_state.size, np.bool_))
    stack = np.empty(n, np.int64)
    while True:
        rows = row_start[:-1].copy()
        found = backward_search(offsets, into, source, target & u, ~u, leaving == 0, rows)
        top = 0
        for s in range(n):
            if u[s] and not found[s]:
                u[s] = False
                stack[top] = s
                top += 1
        if top == 0:
            return u, rows
        _drop(offsets, into, source, u, target, leaving, allowed, stack, top)


@njit(cache=True, nogil=True)
def peeled(csr, offsets, into, source, sink):
    """Kahn's peeling from the sinks (absorbing states), a state's level being one more than
    its successors' highest: the most steps a path takes before it reaches a sink, and the
    states in the order peeled (each after all its successors); -1 and the part peeled if
    the graph has a cycle other than a sink's self-loop."""
    row_start, indptr, data = csr.row_start, csr.indptr, csr.data
    n = sink.size
    # each state's entries, counted along the rows in order (the index would scatter them)
    out_degree = np.zeros(n, np.int64)
    for s in range(n):
        if sink[s]:                             # a sink's self-loop is no edge here
            continue
        for j in range(indptr[row_start[s]], indptr[row_start[s + 1]]):
            if data[j] > 0:
                out_degree[s] += 1
    level = np.zeros(n, np.int64)
    queue = np.empty(n, np.int64)
    head, tail = 0, 0
    for s in range(n):
        if out_degree[s] == 0:
            queue[tail] = s
            tail += 1
    while head < tail:
        t = queue[head]
        head += 1
        for i in range(offsets[t], offsets[t + 1]):
            s = source[i]
            if sink[t] and s == t:
                continue
            level[s] = max(level[s], level[t] + 1)
            out_degree[s] -= 1
            if out_degree[s] == 0:
                queue[tail] = s
                tail += 1
    if tail < n:
        return -1, queue[:tail]
    return (level.max() if n else 0), queue


@njit(cache=True, nogil=True)
def postorder(csr, sink):
    """The states in depth-first postorder (each after all its successors), and True, if
    the graph has no cycle but the ``sink`` states' self-loops (a sink's rows are not
    followed); else the part ordered and False, as soon as a path comes back to a state on
    it. Needs no index of predecessors, and on a graph with cycles stops at the first one
    (a random graph: after ~sqrt(n) states)."""
    row_start, indptr, indices, data = csr.row_start, csr.indptr, csr.indices, csr.data
    n = sink.size
    colour = np.zeros(n, np.uint8)           # 0 unseen, 1 on the path, 2 done
    order = np.empty(n, np.int64)
    path = np.empty(n, np.int64)
    entry = np.empty(n, np.int64)            # the next entry each state on the path follows
    done = 0
    for root in range(n):
        if colour[root]:
            continue
        depth = 0
        path[0], colour[root] = root, 1
        entry[0] = indptr[row_start[root]]
        while depth >= 0:
            s = path[depth]
            end = indptr[row_start[s + 1]]
            j = entry[depth]
            pushed = False
            if not sink[s]:
                while j < end:
                    t = indices[j]
                    j += 1
                    if data[j - 1] <= 0 or colour[t] == 2:
                        continue
                    if colour[t] == 1:
                        return order[:done], False
                    entry[depth] = j
                    depth += 1
                    path[depth], colour[t] = t, 1
                    entry[depth] = indptr[row_start[t]]
                    pushed = True
                    break
            if not pushed:
                colour[s] = 2
                order[done] = s
                done += 1
                depth -= 1
    return order, True


@njit(cache=True, nogil=True)
def _successors(csr, state_ok, row_ok):
    """``(offsets, targets)``: each ``state_ok`` state's successors along its ``row_ok``
    rows' positive entries, among the ``state_ok`` states (a repeat kept; int32), in one
    pass in index order. A depth-first search then reads a state's successors from one
    place, where the rows would send it to four arrays for each."""
    row_start, indptr, indices, data = csr.row_start, csr.indptr, csr.indices, csr.data
    n = state_ok.size
    offsets = np.zeros(n + 1, np.int64)
    targets = np.empty(indices.size, np.int32)
    k = 0
    for s in range(n):
        if state_ok[s]:
            for r in range(row_start[s], row_start[s + 1]):
                if row_ok[r]:
                    for j in range(indptr[r], indptr[r + 1]):
                        t = indices[j]
                        if data[j] > 0 and state_ok[t]:
                            targets[k] = t
                            k += 1
        offsets[s + 1] = k
    return offsets, targets[:k]


@njit(cache=True, nogil=True)
def _components(csr, state_ok, row_ok):
    """Strongly connected components of the graph of ``state_ok`` states along ``row_ok``
    rows (Pearce's variant of Tarjan's algorithm, "A space-efficient algorithm for finding
    strongly connected components", IPL 2016, with an explicit call stack, over
    :func:`_successors`): a component id per state (-1 outside), ids in the order the
    components complete.

    One array, ``rindex``, holds a state's visit number while it is open and its
    component's number, counted down from n - 1, once it is closed; the counts never meet,
    so an edge into a closed component lowers nothing. An edge then reads one 4-byte entry
    at random, where Tarjan's reads three arrays: on large graphs the time is the cache
    misses."""
    n = state_ok.size
    if n >= 2**31 - 1:
        raise ValueError("strongly connected components: at most 2**31 - 2 states")
    offsets, targets = _successors(csr, state_ok, row_ok)
    rindex = np.zeros(n, np.int32)
    for s in range(n):
        if not state_ok[s]:
            rindex[s] = n                  # outside: no search starts there
    root = np.zeros(n, np.bool_)
    stack = np.empty(n, np.int64)          # open states whose component is not yet closed
    call_state = np.empty(n, np.int64)
    call_next = np.empty(n, np.int64)      # the next successor each state on the path takes
    sp, index, closing = 0, 1, n - 1
    for start in range(n):
        if rindex[start] != 0:
            continue
        rindex[start], root[start] = index, True
        index += 1
        call_state[0], call_next[0] = start, offsets[start]
        depth = 1
        while depth:
            v = call_state[depth - 1]
            e, end = call_next[depth - 1], offsets[v + 1]
            child = -1
            while e < end:
                w = targets[e]
                e += 1
                seen = rindex[w]
                if seen == 0:
                    child = w
                    break
                if seen < rindex[v]:
                    rindex[v], root[v] = seen, False
            if child >= 0:                          # descend into it; resume v here later
                call_next[depth - 1] = e
                rindex[child], root[child] = index, True
                index += 1
                call_state[depth], call_next[depth] = child, offsets[child]
                depth += 1
                continue
            if root[v]:                 # v closes its component: it and the states above it
                index -= 1
                while sp and rindex[v] <= rindex[stack[sp - 1]]:
                    sp -= 1
                    rindex[stack[sp]] = closing
                    index -= 1
                rindex[v] = closing
                closing -= 1
            else:
                stack[sp] = v
                sp += 1
            depth -= 1
            if depth:
                u = call_state[depth - 1]
                if rindex[v] < rindex[u]:
                    rindex[u], root[u] = rindex[v], False
    comp = np.full(n, -1, np.int64)
    for s in range(n):
        if state_ok[s]:
            comp[s] = n - 1 - rindex[s]
    return comp


@njit(cache=True, nogil=True)
def downstream_first(csr, inside, row_ok):
    """``(order, component)``: the ``inside`` states, each strongly connected component (of
    the graph along the ``row_ok`` rows) after every component it can reach (Tarjan
    completes components in that order), the states of a component in index order; and
    each state's component (-1 outside). Solved in this order, component by component, a
    state's successors outside its own component have their final values already."""
    comp = _components(csr, inside, row_ok)
    counts = np.zeros(inside.size + 1, np.int64)
    for s in range(inside.size):
        if comp[s] >= 0:
            counts[comp[s] + 1] += 1
    fill = np.cumsum(counts)
    order = np.empty(fill[-1], np.int64)
    for s in range(inside.size):
        if comp[s] >= 0:
            order[fill[comp[s]]] = s
            fill[comp[s]] += 1
    return order, comp


@njit(cache=True, nogil=True)
def reached_range(csr, order, component, marked, value):
    """``(low, high)``: per state, the least and the largest ``value`` of the ``marked``
    states it reaches, itself included (``inf`` and ``-inf`` where none), in one pass over
    the strongly connected components of ``order`` (each after those it leads to, its
    states together; ``component`` each state's): a component's states reach the same
    states, its own and those its entries out of it reach."""
    row_start, indptr, indices, data = csr.row_start, csr.indptr, csr.indices, csr.data
    low = np.full(component.size, np.inf)
    high = np.full(component.size, -np.inf)
    first = 0
    while first < order.size:
        c = component[order[first]]
        last = first
        while last < order.size and component[order[last]] == c:
            last += 1
        least, most = np.inf, -np.inf
        for s in order[first:last]:
            if marked[s]:
                least, most = min(least, value[s]), max(most, value[s])
            for r in range(row_start[s], row_start[s + 1]):
                for j in range(indptr[r], indptr[r + 1]):
                    t = indices[j]
                    if data[j] > 0 and component[t] != c:
                        least, most = min(least, low[t]), max(most, high[t])
        for s in order[first:last]:
            low[s], high[s] = least, most
        first = last
    return low, high


@njit(cache=True, nogil=True)
def end_components(csr, row_state, offsets, into, source, inside, rows):
    """``(component, internal)``: the maximal end components of the sub-MDP on ``inside``
    along the ``rows`` (de Alfaro's algorithm: split into strongly connected components,
    drop the rows that leave their component and the states left without a row, until
    nothing changes). ``component[s]`` numbers the MEC of s from 0 (-1 for a state in none);
    ``internal[r]`` marks the rows that stay in their state's MEC.

    Before each split, the states that cannot stay are peeled backwards (the rows into them
    go, and the states that had only those; ``offsets, into, source`` the rows-by-target
    index): a linear pass, where a split would find them one layer at a time (a random model
    of 10^5 states with 20 % traps: 2 splits, 5 without the peel). On a model without an end
    component the first peel leaves nothing, and no split is made.

    An absorbing state (every one of its rows only returns to it) is an end component of its
    own, and no row of another state into it stays in that state's component: such states
    are set apart first, so that the first peel already sees the rows into them leave (a
    random model of 10^6 states with 20 % absorbing traps: no split at all, where the first
    split of the whole model took 0.4 s)."""
    indptr, indices, data = csr.indptr, csr.indices, csr.data
    n = inside.size
    absorbing = _absorbing(row_state, csr, inside, rows)
    state_ok = inside & ~absorbing
    row_ok = rows.copy()
    comp = np.full(n, -1, np.int64)
    while state_ok.any():
        _peel(row_state, csr, offsets, into, source, state_ok, np.zeros(n, np.bool_), row_ok)
        for r in range(row_state.size):
            if row_ok[r]:
                if not state_ok[row_state[r]]:
                    row_ok[r] = False
                    continue
                for j in range(indptr[r], indptr[r + 1]):
                    if data[j] > 0 and not state_ok[indices[j]]:
                        row_ok[r] = False
                        break
        if not state_ok.any():                  # no other state can stay for ever
            break
        comp = _components(csr, state_ok, row_ok)
        changed = False
        for r in range(row_state.size):
            if row_ok[r]:
                c = comp[row_state[r]]
                for j in range(indptr[r], indptr[r + 1]):
                    if data[j] > 0 and comp[indices[j]] != c:
                        row_ok[r] = False
                        changed = True
                        break
        if not changed:
            break
    for r in range(row_state.size):   # an absorbing state's rows stay in it; no other's
        if absorbing[row_state[r]]:
            row_ok[r] = rows[r]
        elif not state_ok[row_state[r]]:
            row_ok[r] = False
    number = np.full(n + 1, -1, np.int64)        # components renumbered 0, 1, ... in order
    component = np.full(n, -1, np.int64)
    count = 0
    for s in range(n):
        if absorbing[s]:
            component[s] = count
            count += 1
        elif state_ok[s]:
            c = comp[s]
            if number[c] < 0:
                number[c] = count
                count += 1
            component[s] = number[c]
    return component, row_ok


@njit(cache=True, nogil=True)
def _absorbing(row_state, csr, inside, rows):
    """The ``inside`` states with at least one of the ``rows`` and none of them that goes
    anywhere but back to the state (along positive entries)."""
    indptr, indices, data = csr.indptr, csr.indices, csr.data
    n = inside.size
    has = np.zeros(n, np.bool_)
    leaves = np.zeros(n, np.bool_)
    for r in range(row_state.size):
        s = row_state[r]
        if not (rows[r] and inside[s]):
            continue
        has[s] = True
        for j in range(indptr[r], indptr[r + 1]):
            if data[j] > 0 and indices[j] != s:
                leaves[s] = True
                break
    return has & ~leaves


@njit(cache=True, nogil=True)
def eccentricity(csr, block):
    """The largest number of steps from ``block[0]`` to another state of ``block`` along
    the positive entries that stay in it (a breadth-first search; ``block`` strongly
    connected, so every state is met)."""
    row_start, indptr, indices, data = csr.row_start, csr.indptr, csr.indices, csr.data
    n = row_start.size - 1
    depth = np.full(n, -2, np.int64)                  # -2 outside, -1 not yet met
    for s in block:
        depth[s] = -1
    queue = np.empty(block.size, np.int64)
    queue[0], depth[block[0]] = block[0], 0
    head, tail = 0, 1
    while head < tail:
        s = queue[head]
        head += 1
        for r in range(row_start[s], row_start[s + 1]):
            for j in range(indptr[r], indptr[r + 1]):
                t = indices[j]
                if data[j] > 0.0 and depth[t] == -1:
                    depth[t] = depth[s] + 1
                    queue[tail] = t
                    tail += 1
    return depth[queue[tail - 1]]


@njit(cache=True, nogil=True)
def envelope(csr, block):
    """The envelope of the symmetrised pattern of the positive entries among ``block``,
    in its order: ``sum_i (i - first_i)``, first_i the first position joined to position i
    (an LU without pivots fills in within it)."""
    row_start, indptr, indices, data = csr.row_start, csr.indptr, csr.indices, csr.data
    position = np.full(row_start.size - 1, -1, np.int64)
    for i in range(block.size):
        position[block[i]] = i
    first = np.arange(block.size)
    for i in range(block.size):
        s = block[i]
        for r in range(row_start[s], row_start[s + 1]):
            for j in range(indptr[r], indptr[r + 1]):
                k = position[indices[j]]
                if k >= 0 and data[j] > 0.0:
                    first[i] = min(first[i], k)
                    first[k] = min(first[k], i)
    total = 0
    for i in range(block.size):
        total += i - first[i]
    return total


@njit(cache=True, nogil=True)
def lu_cost(indptr, indices, fill_limit, work_limit):
    """What an LU without pivots of the square matrix whose pattern is the CSC ``indptr``,
    ``indices`` costs, eliminated in its order: ``(fill, work)``, the entries of its L (below
    the diagonal) and U, and the multiply-adds of a left-looking elimination (Gilbert &
    Peierls 1988), from the pattern alone (entries that cancel counted too). Column j of L
    and U is the set of rows reached from column j's pattern along L's columns before j,
    and each row reached above j costs its column of L. Stops as soon as either exceeds its
    limit and returns what it has then, so it takes time of the order of ``min(work,
    work_limit)``."""
    m = indptr.size - 1
    l_start = np.zeros(m + 1, np.int64)
    l_rows = np.empty(max(16, 2 * indices.size), np.int64)
    mark = np.full(m, -1, np.int64)
    stack = np.empty(m, np.int64)
    fill, work = 0, 0
    for j in range(m):
        mark[j] = j                      # the diagonal: U's, reached from every column
        fill += 1
        top = _push_unmarked(indices, indptr[j], indptr[j + 1], mark, j, stack, 0)
        n_l = l_start[j]
        while top > 0:
            top -= 1
            k = stack[top]
            fill += 1
            if k > j:
                if n_l >= l_rows.size:
                    grown = np.empty(2 * l_rows.size, np.int64)
                    grown[:n_l] = l_rows[:n_l]
                    l_rows = grown
                l_rows[n_l] = k
                n_l += 1
                continue
            work += l_start[k + 1] - l_start[k] + 1
            top = _push_unmarked(l_rows, l_start[k], l_start[k + 1], mark, j, stack, top)
        l_start[j + 1] = n_l
        if fill > fill_limit or work > work_limit:
            return fill, work
    return fill, work


@njit(cache=True, nogil=True, inline="always")
def _push_unmarked(rows, lo, hi, mark, j, stack, top):
    """``rows[lo:hi]`` not yet marked with j, marked and pushed on ``stack`` above ``top``;
    returns the new top."""
    for e in range(lo, hi):
        i = rows[e]
        if mark[i] != j:
            mark[i] = j
            stack[top] = i
            top += 1
    return top
