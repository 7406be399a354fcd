"""The one row sampler of rtplan, compiled (numba): every run of a model that rtplan draws (a
simulated session, a Gymnasium episode, a learner's training or evaluation session) draws its
next entries here, from the same tables and the same kind of random stream.

* **Streams**: splitmix64 (Steele, Lea & Flood 2014), a 64-bit state advanced by a constant
  and finalised by two multiply-xorshifts; a uniform draw is its top 53 bits. Session ``i`` of
  a run with seed ``s`` draws from its own stream, :func:`session_state` (s, i): sessions are
  independent of one another and of the order in which they run (lanes, threads), and the
  same seed gives the same sessions whoever draws them.
* **Rows**: Walker's alias tables of every row (Vose's construction): one uniform a draw,
  O(1), branch-free. A randomised strategy's row is drawn the same way from the alias tables
  of its weights over each state's rows, one uniform before the entry's.

Per round a session draws, in this order: its row (a randomised strategy only), the kind a
stand-in row takes where it is drawn (:class:`~rtplan.mdp.sampling.StandIns`), then the row's
entry.
"""

from __future__ import annotations

import numpy as np
from numba import njit

_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_MIX1 = np.uint64(0xBF58476D1CE4E5B9)
_MIX2 = np.uint64(0x94D049BB133111EB)
LANES = 8   # sessions advanced side by side, so that the CPU overlaps their chains of loads


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def _mix(z):
    z = (z ^ (z >> np.uint64(30))) * _MIX1
    z = (z ^ (z >> np.uint64(27))) * _MIX2
    return z ^ (z >> np.uint64(31))


@njit(cache=True, nogil=True, error_model="numpy")
def session_state(seed, session):
    """The stream state of session ``session`` of the run with seed ``seed`` (both taken as
    64-bit unsigned integers)."""
    return _mix(np.uint64(seed) ^ (np.uint64(session) * _GOLDEN + _GOLDEN))


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def uniform(states, i) -> float:
    """A uniform draw in [0, 1) from the stream ``states[i]`` (advanced in place)."""
    states[i] += _GOLDEN
    return (_mix(states[i]) >> np.uint64(11)) * (1.0 / 9007199254740992.0)


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def _push(i, scaled, small, large, ns, nl):
    """Slot i onto the stack of under-full (``small``) or full (``large``) slots."""
    if scaled[i] < 1.0:
        small[ns] = i
        return ns + 1, nl
    large[nl] = i
    return ns, nl + 1


@njit(cache=True, nogil=True, error_model="numpy")
def alias_tables(indptr, data):
    """Walker's alias tables of every row (Vose's construction): entry j of a row of n entries
    is kept with probability ``keep[j]`` when a draw lands on it, else replaced by
    ``alias[j]``; each of the n slots is drawn with probability 1/n."""
    keep = np.ones(data.size)
    alias = np.arange(data.size)
    for r in range(indptr.size - 1):
        lo, hi = indptr[r], indptr[r + 1]
        n = hi - lo
        scaled = data[lo:hi] * n
        small = np.empty(n, dtype=np.int64)
        large = np.empty(n, dtype=np.int64)
        ns, nl = 0, 0
        for i in range(n):
            ns, nl = _push(i, scaled, small, large, ns, nl)
        while ns > 0 and nl > 0:
            ns -= 1
            nl -= 1
            s, g = small[ns], large[nl]
            keep[lo + s] = scaled[s]
            alias[lo + s] = lo + g
            scaled[g] = scaled[g] + scaled[s] - 1.0
            ns, nl = _push(g, scaled, small, large, ns, nl)
        # what is left holds (up to rounding) exactly its slot: keep it always
    return keep, alias


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def draw(indptr, keep, alias, row, states, i) -> int:
    """An entry of ``row``, drawn by its probabilities from the stream ``states[i]`` (the
    alias method: one uniform)."""
    lo = indptr[row]
    v = uniform(states, i) * (indptr[row + 1] - lo)
    k = int(v)
    j = lo + k
    other = alias[j]
    # a select, not a branch: whether the slot is kept is a coin flip the CPU cannot predict
    return other + (j - other) * np.int64(v - k < keep[j])


@njit(cache=True, nogil=True, error_model="numpy")
def draw_one(indptr, keep, alias, row, state):
    """:func:`draw` for a caller that draws one entry at a time (a Gymnasium step): the
    entry, and the stream's next state."""
    states = np.empty(1, dtype=np.uint64)
    states[0] = state
    j = draw(indptr, keep, alias, row, states, 0)
    return j, states[0]


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def resolve(stand, row, states, i) -> int:
    """The row that ``row`` stands for (itself unless it is one of the stand-ins ``stand``, a
    :class:`~rtplan.mdp.sampling.StandIns`): the row of the kind it chooses, or of a kind drawn
    from the stream ``states[i]``."""
    k = row - stand.first
    if stand.first < 0 or k < 0 or k >= stand.chosen.size:
        return row
    j = stand.chosen[k]
    if j < 0:
        j = draw(stand.indptr, stand.keep, stand.alias, 0, states, i)
    return stand.rows[k, j]


@njit(cache=True, nogil=True, error_model="numpy")
def run_sessions(indptr, indices, keep, alias, reward, rows, row_start, row_keep, row_alias,
                 over, initial, horizon, gamma, seed, first, returns, steps, last, offsets,
                 rec_row, rec_entry, stand):  # pragma: no cover - compiled
    """Sessions ``first .. first + len(steps) - 1`` of the run with seed ``seed`` from
    ``initial``: each round t the row ``rows[t, x]`` (``rows`` of one line: the same every
    round; -1 where the session is over), or, ``rows`` None, a row drawn from the alias
    tables ``row_keep``/``row_alias`` of the strategy's weights over the state's rows
    ``row_start[x]:row_start[x+1]``, then its entry; a session ends in an ``over`` state
    or after ``horizon`` rounds.

    Per session s: ``returns[s]`` its (undiscounted, discounted) return, ``steps[s]`` its
    rounds, ``last[s]`` its final state. With ``offsets`` (not None; length len(steps) + 1:
    the sessions' rounds' places, from a run without them), the rounds' rows and entries go
    to ``rec_row``/``rec_entry`` at ``offsets[s] + t``, session after session. Whether
    ``rows`` and ``offsets`` are None is known when numba compiles, so the loop of a given
    strategy that records nothing carries no trace of either. A stand-in row (``stand``) is
    resolved to the row it stands for before its entry is drawn, and recorded so."""
    n = steps.shape[0]
    per_round = rows is not None and rows.shape[0] > 1
    x = np.full(LANES, initial, dtype=np.int64)
    t = np.zeros(LANES, dtype=np.int64)
    G = np.zeros(LANES)
    Gd = np.zeros(LANES)
    disc = np.ones(LANES)
    streams = np.zeros(LANES, dtype=np.uint64)
    sid = np.arange(LANES)          # the session each lane runs; >= n: idle
    for lane in range(min(LANES, n)):
        streams[lane] = session_state(seed, first + lane)
    started = LANES
    open_lanes = min(LANES, n)
    while open_lanes > 0:
        for lane in range(LANES):
            s = sid[lane]
            if s >= n:
                continue
            xl = x[lane]
            if rows is None:
                done = over[xl]
            else:
                row = rows[t[lane] if per_round else 0, xl]
                done = row < 0
            if t[lane] >= horizon or done:
                returns[s, 0], returns[s, 1] = G[lane], Gd[lane]
                steps[s], last[s] = t[lane], xl
                sid[lane] = started
                started += 1
                if sid[lane] >= n:
                    open_lanes -= 1
                else:
                    streams[lane] = session_state(seed, first + sid[lane])
                x[lane], t[lane], G[lane], Gd[lane], disc[lane] = initial, 0, 0.0, 0.0, 1.0
                continue
            if rows is None:
                row = draw(row_start, row_keep, row_alias, xl, streams, lane)
            row = resolve(stand, row, streams, lane)
            j = draw(indptr, keep, alias, row, streams, lane)
            if offsets is not None:
                at = offsets[s] + t[lane]
                rec_row[at], rec_entry[at] = row, j
            r = reward[j]
            x[lane] = indices[j]
            t[lane] += 1
            G[lane] += r
            Gd[lane] += disc[lane] * r
            disc[lane] *= gamma
