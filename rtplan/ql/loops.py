"""The compiled inner loops of the learners (numba): training sessions (``learn``), sessions
of a fixed strategy (``play``), and the paper's protocol as its training epochs
(``train_epochs``) and their evaluations (``evaluate_epochs``), which read separate streams
and so can run side by side.

The loops see only plain arrays and random-stream states; the Python side
(:mod:`rtplan.ql.protocol`) builds them. ``env`` is a :class:`rtplan.ql.contract.Env`
(:attr:`rtplan.ql.arrays.SimArrays.env`); the constants they share are in
:mod:`rtplan.ql.contract`.

``q_rows[x]`` names the Q row of state x: the row a decision at x reads, and the row whose
maximum bootstraps a target that lands on x; -1 where that target is 0 (``stopped``, ``ended``
unless bootstrapped, and, for COUNTER, a forced state reached at truncation).

Why the loops look as they do: a training step is one chain of dependent loads (state ->
Q row -> kernel row -> sampled entry -> next state), so it costs what its latency and its
mispredicted branches cost. The alias draw is branch-free (a select), the variant's
observation is a table lookup rather than a branch, and sessions run many to a call (a call
that passes arrays costs reference counting). Sessions of a fixed strategy run ``LANES`` at a
time over a per-state row table, so the CPU overlaps their chains; that loop runs about twice
as fast on 32-bit index arrays as on 64-bit ones, hence ``arrays.IDX``.

Random numbers and draws are the engine's one sampler's (:mod:`rtplan.mdp.sampleloops`):
training draws from its own splitmix64 stream (a one-element ``uint64`` array), and each
session of a fixed strategy from the stream of its number in the run of the evaluation seed,
so every run is reproducible from its seeds, an evaluation switched on or off never changes
what is learned, threads share no state, and a fixed strategy's sessions are the ones
``rtplan simulate`` draws with that seed.

Variants (``variant``)
----------------------
REVISED  the paper's Algorithm 1: Q over (PwD state, action); when the forced choice is taken
         at step t, the update goes to the previous learnable pair:
         Q(s_{t-1}, a_{t-1}) += alpha [r_t + gamma max_a Q(s_{t+1}, a) - Q(s_{t-1}, a_{t-1})];
         otherwise the ordinary update of (s_t, a_t).
STANDARD the same Q, but the forced step is credited to no one.
COUNTER  Q over (PwD state, k < choice_after); a forced choice that follows an action is part
         of that action's transition (its reward discounted once more, the bootstrap after it).

At truncation (the round limit) the target bootstraps.

Where the robot chooses the trigger kind it offers with the choice (``Qo.shape[1] > 1``, one
forced row per offer), every variant picks the offer epsilon-greedily from ``Qo`` (PwD state x
offer) and learns it by the ordinary one-step update of the forced row,
``Qo(s, o) += alpha [r + gamma max_a Q(s', a) - Qo(s, o)]``; a strategy table then has a
column more, ``k = choice_after``: the offer where the choice falls due.

Where the session opens with the first kind drawn or chosen (``env.opening``), a training
session starts in the start state of its kind: drawn from the training stream, or chosen with
the first prompt epsilon-greedily over every (kind, action) by Q at the kinds' start states
(learned there as any other state's). The greedy first kind is the one whose start state has
the largest Q; a strategy table then has a last column, the same in every row: that kind.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ..mdp.sampleloops import draw, run_sessions, uniform
from .contract import (
    COUNTER,
    LIVE,
    N_LOG,
    REVISED,
)


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def _best(Q, q):
    """(argmax, max) of row ``q`` of Q, the first of equal maxima."""
    arg, best = 0, Q[q, 0]
    for a in range(1, Q.shape[1]):
        v = Q[q, a]
        if v > best:
            arg, best = a, v
    return arg, best


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def _max(Q, q) -> float:
    """max_a Q(q, a), 0 where ``q`` is -1."""
    return _best(Q, q)[1] if q >= 0 else 0.0


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def _offer(Qo, s, epsilon, rng) -> int:
    """The offer at a forced choice in PwD state ``s``: epsilon-greedy on ``Qo`` (0 where
    there is one offer, with no draw)."""
    n = Qo.shape[1]
    if n == 1:
        return 0
    if uniform(rng, 0) < epsilon:
        return min(int(uniform(rng, 0) * n), n - 1)
    return _best(Qo, s)[0]


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def _open(env, Q, q_rows, epsilon, rng):
    """Where a training session starts and the first prompt where the robot chooses it with
    the kind (-1: the action is chosen as in any state): the opening resolved (see the module
    docstring), or the initial state where there is none."""
    starts = env.starts
    if env.opening < 0:
        return starts[0], -1
    if not env.chooses_first:
        return starts[draw(env.stand.indptr, env.stand.keep, env.stand.alias, 0, rng, 0)], -1
    J, A = starts.size, Q.shape[1]
    if uniform(rng, 0) < epsilon:
        c = min(int(uniform(rng, 0) * J * A), J * A - 1)
        return starts[c // A], c % A
    best_j, best_a, best = 0, 0, 0.0
    for j in range(J):
        a, v = _best(Q, q_rows[starts[j]])
        if j == 0 or v > best:
            best_j, best_a, best = j, a, v
    return starts[best_j], best_a


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def _log_round(log, t, pwd, k, action, q, a):
    log[t, 0], log[t, 1], log[t, 2], log[t, 3], log[t, 4], log[t, 5] = t, pwd, k, action, q, a


@njit(cache=True, nogil=True, error_model="numpy")
def learn(env, q_rows, variant, Q, Qo, alpha, epsilon, initial, horizon, gamma, rng, returns,
          qsum, log):
    """``len(returns)`` epsilon-greedy training sessions from ``initial``, updating Q (and
    ``Qo``, the offers', where the robot chooses the trigger kind) in place. ``returns[i]``
    gets session i's (undiscounted, discounted) return and ``qsum[i]`` the sum of Q after it.
    ``log``, when it has rows, gets one row per round (contract.LOG_FIELDS) of the last
    session."""
    indptr, indices, keep, alias, rew = env.indptr, env.indices, env.keep, env.alias, env.reward
    action_rows, forced_row, pwd, kk, kind = env.action_rows, env.forced_row, env.pwd, env.k, \
        env.kind
    A = Q.shape[1]
    logging = log.shape[0] > 0
    for i in range(returns.shape[0]):
        x, opened = _open(env, Q, q_rows, epsilon, rng)
        t = 0
        G, Gd, disc = 0.0, 0.0, 1.0
        prev_q, prev_a = -1, -1
        while t < horizon and kind[x] == LIVE:
            fr = forced_row[x]
            if fr >= 0:
                o = _offer(Qo, pwd[x], epsilon, rng)
                j = draw(indptr, keep, alias, fr + o, rng, 0)
                x2, r = indices[j], rew[j]
                if Qo.shape[1] > 1:
                    target = r + gamma * _max(Q, q_rows[x2])
                    Qo[pwd[x], o] += alpha * (target - Qo[pwd[x], o])
                cq, ca = -1, -1
                if variant == REVISED and prev_q >= 0:
                    target = r + gamma * _max(Q, q_rows[x2])
                    Q[prev_q, prev_a] += alpha * (target - Q[prev_q, prev_a])
                    cq, ca = prev_q, prev_a
                if logging:
                    _log_round(log, t, pwd[x], kk[x], A, cq, ca)
                t += 1
                G, Gd, disc = G + r, Gd + disc * r, disc * gamma
                x = x2
                continue

            q = q_rows[x]
            if opened >= 0:             # the first prompt, chosen with the first kind
                a, opened = opened, -1
            elif uniform(rng, 0) < epsilon:
                a = min(int(uniform(rng, 0) * A), A - 1)
            else:
                a = _best(Q, q)[0]
            j = draw(indptr, keep, alias, action_rows[x, a], rng, 0)
            x2, r = indices[j], rew[j]
            if logging:
                _log_round(log, t, pwd[x], kk[x], a, q, a)
            t += 1
            G, Gd, disc = G + r, Gd + disc * r, disc * gamma
            target_reward, g = r, gamma
            if variant == COUNTER:
                # the forced choice belongs to this transition
                while forced_row[x2] >= 0 and kind[x2] == LIVE and t < horizon:
                    o = _offer(Qo, pwd[x2], epsilon, rng)
                    j = draw(indptr, keep, alias, forced_row[x2] + o, rng, 0)
                    r2 = rew[j]
                    if Qo.shape[1] > 1:
                        target = r2 + gamma * _max(Q, q_rows[indices[j]])
                        Qo[pwd[x2], o] += alpha * (target - Qo[pwd[x2], o])
                    if logging:
                        _log_round(log, t, pwd[x2], kk[x2], A, -1, -1)
                    t += 1
                    G, Gd, disc = G + r2, Gd + disc * r2, disc * gamma
                    target_reward += g * r2
                    g *= gamma
                    x2 = indices[j]
            Q[q, a] += alpha * (target_reward + g * _max(Q, q_rows[x2]) - Q[q, a])
            prev_q, prev_a = q, a
            x = x2
        returns[i, 0], returns[i, 1] = G, Gd
        qsum[i] = Q.sum()


@njit(cache=True, nogil=True, error_model="numpy")
def greedy_policy(Q, Qo, variant, S, K, first_pwd):
    """The greedy strategy per (PwD state, k), and where the robot chooses the trigger kind
    (``Qo`` has several columns) its greedy offer per PwD state in a column ``k = K``; where
    it chooses the first kind (``first_pwd``: the PwD state each kind starts in, else empty)
    a last column, that kind."""
    offers = Qo.shape[1] > 1
    width = K + (1 if offers else 0) + (1 if first_pwd.size > 0 else 0)
    out = np.zeros((S, width), dtype=np.int64)
    for s in range(S):
        for k in range(K):
            out[s, k] = _best(Q, s * K + k if variant == COUNTER else s)[0]
        if offers:
            out[s, K] = _best(Qo, s)[0]
    best_j, best = 0, 0.0
    for j in range(first_pwd.size):
        s = first_pwd[j]
        v = _best(Q, s * K if variant == COUNTER else s)[1]
        if j == 0 or v > best:
            best_j, best = j, v
    if first_pwd.size > 0:
        out[:, width - 1] = best_j
    return out


@njit(cache=True, nogil=True, error_model="numpy")
def first_pwd(env):
    """The PwD state each kind starts in where the robot chooses the first kind (empty
    otherwise): :func:`greedy_policy`'s argument."""
    if env.opening < 0 or not env.chooses_first:
        return np.zeros(0, dtype=np.int64)
    return env.pwd[env.starts].astype(np.int64)


@njit(cache=True, nogil=True, error_model="numpy")
def _opening_row(env, policy):
    """The opening row of a strategy table: the row whose action under each kind it takes is
    the table's at that kind's start (k = 0), and, where the robot chooses the first kind,
    that takes only the kind in the table's last column."""
    starts, acts = env.starts, env.open_actions
    J = starts.size
    first = policy[0, policy.shape[1] - 1] if env.chooses_first else -1
    for i in range(acts.shape[0]):
        match = True
        for j in range(J):
            want = policy[env.pwd[starts[j]], 0] if first < 0 or j == first else -1
            if acts[i, j] != want:
                match = False
                break
        if match:
            return env.stand.first + i
    return -1


@njit(cache=True, nogil=True, error_model="numpy")
def policy_rows(env, policy):
    """The kernel row a fixed strategy ``policy[pwd, k]`` samples in each state: the forced
    choice's row where it is due (the offer ``policy[pwd, choice_after]`` where the table
    has that column), -1 where the session is over."""
    action_rows, forced_row, pwd, kk, kind = env.action_rows, env.forced_row, env.pwd, env.k, \
        env.kind
    rows = np.full_like(forced_row, -1)
    for x in range(kind.size):
        if x == env.opening:
            rows[x] = _opening_row(env, policy)
        elif kind[x] == LIVE:
            if forced_row[x] >= 0:
                several = env.row_start[x + 1] - env.row_start[x] > 1      # one per offer
                offer = policy[pwd[x], kk[x]] if several else 0
                rows[x] = forced_row[x] + offer
            else:
                rows[x] = action_rows[x, policy[pwd[x], kk[x]]]
    return rows


@njit(cache=True, nogil=True, error_model="numpy")
def play(env, rows, initial, horizon, gamma, seed, first, returns):
    """Sessions ``first .. first + len(returns) - 1`` of the run with ``seed``, of the
    strategy whose row in state x is ``rows[x]`` (:func:`policy_rows`), or, if ``rows`` is
    None, of the uniformly random strategy: the engine's sampler
    (:func:`rtplan.mdp.sampleloops.run_sessions`). ``returns[i]`` gets session i's
    (undiscounted, discounted) return."""
    n = returns.shape[0]
    steps, last = np.zeros(n, dtype=np.int64), np.zeros(n, dtype=np.int64)
    if rows is None:
        run_sessions(env.indptr, env.indices, env.keep, env.alias, env.reward, None,
                     env.row_start, env.random_keep, env.random_alias, env.over, initial,
                     horizon, gamma, seed, first, returns, steps, last, None, None, None,
                     env.stand)
    else:
        run_sessions(env.indptr, env.indices, env.keep, env.alias, env.reward,
                     rows.reshape((1, rows.size)), env.row_start, env.random_keep,
                     env.random_alias, env.over, initial, horizon, gamma, seed, first,
                     returns, steps, last, None, None, None, env.stand)


@njit(cache=True, nogil=True, error_model="numpy")
def train_epochs(env, q_rows, variant, Q, Qo, alpha, epsilon, initial, horizon, gamma,
                 greedy_after, first_kept, e0, rng, train, sums, greedy_policies, last):
    """Epochs ``e0, e0 + 1, ...`` of the paper's training (Section 3.3), as many as ``train``
    (shape (epochs, episodes, 2)) holds. Per epoch: ``episodes`` epsilon-greedy sessions, each
    one's returns into ``train`` and the Q sum after it into ``sums``; the greedy strategy
    after the ``greedy_after``-th into ``greedy_policies``. The greedy strategy after each
    session from number ``first_kept`` on (counting from epoch 0) goes to
    ``last[number - first_kept]``."""
    S = greedy_policies.shape[1]
    firsts = first_pwd(env)
    K = greedy_policies.shape[2] - (1 if Qo.shape[1] > 1 else 0) - (1 if firsts.size else 0)
    episodes = train.shape[1]
    no_log = np.zeros((0, N_LOG), dtype=np.int64)
    for c in range(train.shape[0]):
        e = e0 + c
        # the epoch's sessions run in chunks that end where a measurement is due
        i = 0
        while i < episodes:
            n = e * episodes + i                      # sessions finished so far
            if n >= first_kept:
                end = i + 1
            else:
                end = min(greedy_after if i < greedy_after else episodes, i + first_kept - n)
            learn(env, q_rows, variant, Q, Qo, alpha, epsilon, initial, horizon, gamma, rng,
                  train[c, i:end], sums[c, i:end], no_log)
            if end == greedy_after:
                greedy_policies[c] = greedy_policy(Q, Qo, variant, S, K, firsts)
            if n + end - i > first_kept:              # the session just finished is kept
                last[n + end - i - 1 - first_kept] = greedy_policy(Q, Qo, variant, S, K, firsts)
            i = end


@njit(cache=True, nogil=True, error_model="numpy")
def evaluate_epochs(env, greedy_policies, initial, horizon, gamma, greedy_runs, random_runs,
                    seed, e0, greedy, random):
    """The paper's per-epoch evaluations of epochs ``e0, e0 + 1, ...``: the epoch's greedy
    strategy run ``greedy_runs`` times, then ``random_runs`` sessions of the random strategy
    (epoch e's sessions numbered from ``e * (greedy_runs + random_runs)`` in the run of
    ``seed``); their mean (undiscounted, discounted) returns into ``greedy`` and
    ``random``."""
    greedy_out = np.zeros((greedy_runs, 2))
    random_out = np.zeros((random_runs, 2))
    for c in range(greedy_policies.shape[0]):
        first = (e0 + c) * (greedy_runs + random_runs)
        play(env, policy_rows(env, greedy_policies[c]), initial, horizon, gamma, seed, first,
             greedy_out)
        greedy[c, 0], greedy[c, 1] = greedy_out[:, 0].mean(), greedy_out[:, 1].mean()
        play(env, None, initial, horizon, gamma, seed, first + greedy_runs, random_out)
        random[c, 0], random[c, 1] = random_out[:, 0].mean(), random_out[:, 1].mean()
