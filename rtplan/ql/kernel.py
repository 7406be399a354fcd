"""The compiled inner loops of the learners (numba): sessions, updates, the paper's protocol.

The kernel sees only plain arrays (:class:`rtplan.ql.arrays.SimArrays`, passed as the tuple
``env``: CSR rows with their alias tables, rewards, and flags) and random-stream states; the
Python side (:mod:`rtplan.ql.protocol`) builds them.

Small helpers are inlined (``inline="always"``) and take single arrays, not the ``env`` tuple:
a call that passes arrays costs reference counting, which dominated the learning step.
Evaluation sessions run ``LANES`` at a time, so their memory-latency chains overlap.

Random numbers come from splitmix64 streams held in one-element ``uint64`` arrays, so every
run is reproducible from its seeds, training and evaluation draw from separate streams (an
evaluation switched on or off never changes what is learned), and threads share no state.

Variants (``variant``)
----------------------
REVISED  the paper's Algorithm 1: Q over (PwD state, action); when the forced choice is taken
         at step t, the update goes to the previous learnable pair:
         Q(s_{t-1}, a_{t-1}) += alpha [r_t + gamma max_a Q(s_{t+1}, a) - Q(s_{t-1}, a_{t-1})];
         otherwise the ordinary update of (s_t, a_t).
STANDARD the same Q, but the forced step is credited to no one.
COUNTER  Q over (PwD state, k < choice_after); a forced choice that follows an action is part
         of that action's transition (its reward discounted once more, the bootstrap after it).

The target is 0 past ``stopped`` and past ``ended``; at truncation (the round limit) it
bootstraps. ``boot_ended`` bootstraps at ``ended`` too, from NR-Neu-No, as if the session could
go on with a new trigger.
"""

from __future__ import annotations

import numpy as np
from numba import njit

REVISED, STANDARD, COUNTER = 0, 1, 2
VARIANTS = {"revised": REVISED, "standard": STANDARD, "counter-aware": COUNTER}
EPS_GREEDY, POLICY, RANDOM = 0, 1, 2      # how a session picks its actions
TRAJ_FIELDS = ("step", "pwd", "k", "action", "outcome")   # outcome: 0 stop 1 continue 2 change

_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_MIX1 = np.uint64(0xBF58476D1CE4E5B9)
_MIX2 = np.uint64(0x94D049BB133111EB)


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def uniform(rng) -> float:
    """A uniform draw in [0, 1) from the splitmix64 stream ``rng`` (advanced in place)."""
    rng[0] += _GOLDEN
    z = rng[0]
    z = (z ^ (z >> np.uint64(30))) * _MIX1
    z = (z ^ (z >> np.uint64(27))) * _MIX2
    z = z ^ (z >> np.uint64(31))
    return (z >> np.uint64(11)) * (1.0 / 9007199254740992.0)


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
            if scaled[i] < 1.0:
                small[ns] = i
                ns += 1
            else:
                large[nl] = i
                nl += 1
        while ns > 0 and nl > 0:
            ns -= 1
            nl -= 1
            s, g = small[ns], large[nl]
            keep[lo + s] = scaled[s]
            alias[lo + s] = lo + g
            scaled[g] = scaled[g] + scaled[s] - 1.0
            if scaled[g] < 1.0:
                small[ns] = g
                ns += 1
            else:
                large[nl] = g
                nl += 1
        # what is left holds (up to rounding) exactly its slot: keep it always
    return keep, alias


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def _sample(indptr, keep, alias, row, rng) -> int:
    """An entry of ``row``, drawn by its probabilities (alias method: one uniform, O(1))."""
    lo = indptr[row]
    v = uniform(rng) * (indptr[row + 1] - lo)
    i = int(v)
    j = lo + i
    return j if v - i < keep[j] else alias[j]


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def _obs(x, pwd, kk, variant, K) -> int:
    return pwd[x] * K + kk[x] if variant == COUNTER else pwd[x]


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def _argmax(Q, q) -> int:
    best, arg = Q[q, 0], 0
    for a in range(1, Q.shape[1]):
        if Q[q, a] > best:
            best, arg = Q[q, a], a
    return arg


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def _value(Q, x, forced_row, pwd, kk, kind, variant, K, reset, boot_ended) -> float:
    """max_a Q at x, or 0 where the target does not bootstrap."""
    if kind[x] == 2 and boot_ended:
        return Q[reset, _argmax(Q, reset)] if variant != COUNTER else \
            Q[reset * K, _argmax(Q, reset * K)]
    if kind[x] != 0:
        return 0.0
    if variant == COUNTER and forced_row[x] >= 0:
        return 0.0          # truncated just before a forced choice: no decision state to use
    q = _obs(x, pwd, kk, variant, K)
    return Q[q, _argmax(Q, q)]


@njit(cache=True, nogil=True, error_model="numpy")
def session(env, initial, horizon, gamma, K, reset, Q, variant, alpha, epsilon, learn, mode,
            policy, boot_ended, rng, log, traj):
    """One session from ``initial``; returns (undiscounted return, discounted return).

    ``mode`` EPS_GREEDY acts epsilon-greedily on Q (and updates it if ``learn``); POLICY follows
    ``policy[pwd, k]``; RANDOM picks uniformly. ``log`` (rows: step, forced, q, a; one row per
    round) records which Q entry each round updated (-1: none), when it has rows; ``traj``
    (rows: TRAJ_FIELDS) records the session, when it has rows.
    """
    indptr, indices, keep, alias, rew, row_of, forced_row, pwd, kk, kind = env
    A = row_of.shape[1]
    x, t = initial, 0
    G, Gd, disc = 0.0, 0.0, 1.0
    prev_q, prev_a = -1, -1
    while t < horizon and kind[x] == 0:
        fr = forced_row[x]
        if fr >= 0:
            j = _sample(indptr, keep, alias, fr, rng)
            x2, r = indices[j], rew[j]
            if traj.shape[0] > 0:
                outcome = 0 if kind[x2] == 1 else (2 if kind[x2] == 2 or kk[x2] == 0 else 1)
                traj[t, 0], traj[t, 1], traj[t, 2], traj[t, 3], traj[t, 4] = \
                    t, pwd[x], kk[x], A, outcome
            t += 1
            G += r
            Gd += disc * r
            disc *= gamma
            updated_q, updated_a = -1, -1
            if learn and variant == REVISED and prev_q >= 0:
                target = r + gamma * _value(Q, x2, forced_row, pwd, kk, kind, variant, K,
                                            reset, boot_ended)
                Q[prev_q, prev_a] += alpha * (target - Q[prev_q, prev_a])
                updated_q, updated_a = prev_q, prev_a
            if log.shape[0] > 0:
                log[t - 1, 0], log[t - 1, 1], log[t - 1, 2], log[t - 1, 3] = \
                    t - 1, 1, updated_q, updated_a
            x = x2
            continue

        q = _obs(x, pwd, kk, variant, K)
        if mode == POLICY:
            a = policy[pwd[x], kk[x]]
        elif mode == RANDOM or (mode == EPS_GREEDY and uniform(rng) < epsilon):
            a = min(int(uniform(rng) * A), A - 1)
        else:
            a = _argmax(Q, q)
        j = _sample(indptr, keep, alias, row_of[x, a], rng)
        x2, r = indices[j], rew[j]
        if traj.shape[0] > 0:
            traj[t, 0], traj[t, 1], traj[t, 2], traj[t, 3], traj[t, 4] = t, pwd[x], kk[x], a, -1
        action_round = t
        t += 1
        G += r
        Gd += disc * r
        disc *= gamma
        if learn:
            target_reward, g = r, gamma
            if variant == COUNTER:
                # the forced choice belongs to this transition
                while forced_row[x2] >= 0 and kind[x2] == 0 and t < horizon:
                    j = _sample(indptr, keep, alias, forced_row[x2], rng)
                    x3, r2 = indices[j], rew[j]
                    if traj.shape[0] > 0:
                        outcome = 0 if kind[x3] == 1 else (2 if kind[x3] == 2 or kk[x3] == 0
                                                           else 1)
                        traj[t, 0], traj[t, 1], traj[t, 2], traj[t, 3], traj[t, 4] = \
                            t, pwd[x2], kk[x2], A, outcome
                    if log.shape[0] > 0:
                        log[t, 0], log[t, 1], log[t, 2], log[t, 3] = t, 1, -1, -1
                    t += 1
                    G += r2
                    Gd += disc * r2
                    disc *= gamma
                    target_reward += g * r2
                    g *= gamma
                    x2 = x3
            target = target_reward + g * _value(Q, x2, forced_row, pwd, kk, kind, variant, K,
                                                reset, boot_ended)
            Q[q, a] += alpha * (target - Q[q, a])
            if log.shape[0] > 0:
                log[action_round, 0], log[action_round, 1] = action_round, 0
                log[action_round, 2], log[action_round, 3] = q, a
        prev_q, prev_a = q, a
        x = x2
    return G, Gd


@njit(cache=True, nogil=True, error_model="numpy")
def greedy_policy(Q, variant, S, K):
    """The greedy strategy per (PwD state, k)."""
    out = np.zeros((S, K), dtype=np.int64)
    for s in range(S):
        for k in range(K):
            out[s, k] = _argmax(Q, s * K + k if variant == COUNTER else s)
    return out


LANES = 8   # sessions advanced side by side: their memory-latency chains overlap


@njit(cache=True, nogil=True, error_model="numpy")
def _run_lanes(env, initial, horizon, gamma, policy, mode, n, rng, returns, discounted):
    """``n`` sessions of a fixed strategy (POLICY) or of RANDOM, ``LANES`` at a time: each
    round advances every open session by one step, so the CPU overlaps their lookups."""
    indptr, indices, keep, alias, rew, row_of, forced_row, pwd, kk, kind = env
    A = row_of.shape[1]
    x = np.empty(LANES, dtype=np.int64)
    t = np.zeros(LANES, dtype=np.int64)
    G = np.zeros(LANES)
    Gd = np.zeros(LANES)
    disc = np.ones(LANES)
    sid = np.full(LANES, -1, dtype=np.int64)
    started = 0
    for lane in range(LANES):
        if started < n:
            sid[lane], x[lane] = started, initial
            started += 1
    open_lanes = min(LANES, n)
    while open_lanes > 0:
        for lane in range(LANES):
            if sid[lane] < 0:
                continue
            xl = x[lane]
            if t[lane] >= horizon or kind[xl] != 0:
                returns[sid[lane]], discounted[sid[lane]] = G[lane], Gd[lane]
                if started < n:
                    sid[lane], x[lane], t[lane] = started, initial, 0
                    G[lane], Gd[lane], disc[lane] = 0.0, 0.0, 1.0
                    started += 1
                else:
                    sid[lane] = -1
                    open_lanes -= 1
                continue
            fr = forced_row[xl]
            if fr >= 0:
                row = fr
            elif mode == POLICY:
                row = row_of[xl, policy[pwd[xl], kk[xl]]]
            else:
                row = row_of[xl, min(int(uniform(rng) * A), A - 1)]
            j = _sample(indptr, keep, alias, row, rng)
            r = rew[j]
            x[lane] = indices[j]
            t[lane] += 1
            G[lane] += r
            Gd[lane] += disc[lane] * r
            disc[lane] *= gamma


@njit(cache=True, nogil=True, error_model="numpy")
def run_policy(env, initial, horizon, gamma, K, reset, policy, mode, n, rng, record):
    """``n`` sessions of a fixed strategy (or RANDOM); returns the undiscounted and discounted
    returns, and the first ``record`` sessions' rows as (record, horizon, 5), -1 padded (the
    recorded sessions run one after another, the rest side by side)."""
    Q = np.zeros((1, 1))
    returns = np.zeros(n)
    discounted = np.zeros(n)
    trajs = np.full((record, horizon, 5), -1, dtype=np.int64)
    no_log = np.zeros((0, 4), dtype=np.int64)
    for i in range(min(record, n)):
        returns[i], discounted[i] = session(env, initial, horizon, gamma, K, reset, Q, 0, 0.0,
                                            0.0, False, mode, policy, False, rng, no_log,
                                            trajs[i])
    if n > record:
        _run_lanes(env, initial, horizon, gamma, policy, mode, n - record, rng,
                   returns[record:], discounted[record:])
    return returns, discounted, trajs


@njit(cache=True, nogil=True, error_model="numpy")
def protocol(env, initial, horizon, gamma, K, reset, S, variant, alpha, epsilon, epochs,
             episodes, greedy_after, greedy_runs, random_runs, last_n, boot_ended, train_rng,
             eval_rng):
    """The paper's training protocol (Section 3.3) for one seed. Per epoch: ``episodes``
    epsilon-greedy training sessions; after the ``greedy_after``-th, the greedy strategy is run
    ``greedy_runs`` times; ``random_runs`` sessions of the random strategy; the Q-table sum
    averaged over the epoch. The greedy strategy after each of the last ``last_n`` training
    sessions is kept."""
    A = env[5].shape[1]
    Q = np.zeros((S * K if variant == COUNTER else S, A))
    train = np.zeros((epochs, episodes, 2))
    greedy = np.zeros((epochs, 2))
    random = np.zeros((epochs, 2))
    qsum = np.zeros(epochs)
    greedy_policies = np.zeros((epochs, S, K), dtype=np.int64)
    last = np.zeros((last_n, S, K), dtype=np.int64)
    no_log = np.zeros((0, 4), dtype=np.int64)
    no_traj = np.zeros((0, 5), dtype=np.int64)
    no_policy = np.zeros((1, 1), dtype=np.int64)
    total = epochs * episodes
    for e in range(epochs):
        acc = 0.0
        for i in range(episodes):
            train[e, i, 0], train[e, i, 1] = session(
                env, initial, horizon, gamma, K, reset, Q, variant, alpha, epsilon, True,
                EPS_GREEDY, no_policy, boot_ended, train_rng, no_log, no_traj)
            acc += Q.sum()
            if i == greedy_after - 1:
                pol = greedy_policy(Q, variant, S, K)
                greedy_policies[e] = pol
                g = run_policy(env, initial, horizon, gamma, K, reset, pol, POLICY,
                               greedy_runs, eval_rng, 0)
                greedy[e, 0], greedy[e, 1] = g[0].mean(), g[1].mean()
            n = e * episodes + i
            if n >= total - last_n:
                last[n - (total - last_n)] = greedy_policy(Q, variant, S, K)
        rnd = run_policy(env, initial, horizon, gamma, K, reset, no_policy, RANDOM,
                         random_runs, eval_rng, 0)
        random[e, 0], random[e, 1] = rnd[0].mean(), rnd[1].mean()
        qsum[e] = acc / episodes
    return Q, train, greedy, random, qsum, greedy_policies, last
