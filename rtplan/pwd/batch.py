"""Many episodic models of one shape, solved at once by one compiled backward sweep each.

Models of one *shape* (:func:`shape_key`: the same states, actions, episode sizes and the same
zero pattern of their tables) compile to kernels with the same rows and the same successor
table; only the probabilities and rewards on the rows differ. So the structure is laid out
once (:class:`Shape`: the compile's :func:`~rtplan.pwd.forms.layout` and forced rows, and what
each round can reach; no row is built) and every model contributes only its arrays: its
tables ``P[a, s, s']``, its reward table and the probabilities and rewards of its forced rows
(:func:`~rtplan.pwd.forms.forced_entries`, the compile's own rule). A decision state's round is
then a few dense 18-term products.

One backward sweep per model (numba, serial and without the GIL: callers parallelise over
processes or threads) computes, from the start state:

* ``value``: V*_0, the optimum's expected discounted return (first row that attains the
  maximum on ties, as :func:`~rtplan.mdp.backward_induction`);
* ``p_stop`` and ``rounds``: P(the PwD stops within the session) and the expected number of
  rounds under that optimum;
* ``p_min``, ``p_max``: the smallest and largest P(stop) over all strategies (optional);
* ``first_round``: the optimal first-round action of every PwD state, at the k a session
  decides there with and trigger 1 (:attr:`~rtplan.pwd.forms.CompiledModel.decision_k`);
* ``nominal_value``: the value of a given time-dependent strategy (optional).

The rounds are limited to the states reachable from the start and from the strategy table's
states (closed forward, so the values there are exact). The numbers equal the generic path's
(:func:`~rtplan.pwd.exact.solve_exact`) to rounding; a test compares them on random models.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numba import njit

from ..mdp.loops import multiplier_range
from ..model import PwdModel
from .forms import (
    EpisodicModel,
    Layout,
    augmented_index,
    first_decision_k,
    forced_entries,
    layout,
)


# reassociation lets the 18-term dot products vectorise; no flag that assumes finite values
@njit(cache=True, nogil=True, fastmath={"reassoc", "contract", "nsz", "arcp"},
      error_model="numpy")
def sweep_models(P, R, f_probs, f_rewards, gamma, T, dec, s_dec, succ, f_states, f_targets,
                 stopped, n, active_dec, active_f, nominal, table_idx, initial, bounds):
    """The backward sweeps of :mod:`rtplan.pwd.batch`, one per model b.

    ``P`` (B, S, A, S'): the rows of one PwD state side by side; ``R`` (B, A, S'): R(a, s');
    ``f_probs``, ``f_rewards`` (B, F, W): the forced rows' entries (to ``f_targets`` (F, W));
    ``gamma`` (B,). ``nominal`` (T, n_dec) action ids, or zero rows for none. Returns
    value, p_stop, rounds, nominal_value, p_min, p_max (each (B,)) and the first-round
    actions of the decision states ``table_idx`` (B, len(table_idx))."""
    B, A, S = P.shape[0], R.shape[1], R.shape[2]
    with_nominal = nominal.shape[0] > 0
    out = np.zeros((6, B))
    table = np.empty((B, table_idx.size), dtype=np.int64)
    first = np.zeros(dec.size, dtype=np.int64)
    # per state: 0 value, 1 p_stop, 2 rounds, 3 nominal value, 4 p_max, 5 p_min (one cache
    # line per successor); "old" is round t + 1, "new" round t
    old, new = np.zeros((n, 6)), np.zeros((n, 6))
    g = np.empty((6, S))
    r_sa = np.empty((S, A))
    for b in range(B):
        Pb, gam = P[b], gamma[b]
        old[:] = 0.0
        new[:] = 0.0
        for j in (1, 4, 5):          # P(stop) is 1 in `stopped`, whatever the round
            old[stopped, j] = 1.0
            new[stopped, j] = 1.0
        for s in range(S):           # expected immediate reward: the same every round
            for a in range(A):
                acc = 0.0
                for s2 in range(S):
                    acc += Pb[s, a, s2] * R[b, a, s2]
                r_sa[s, a] = acc
        for t in range(T - 1, -1, -1):
            for f in range(f_states.size):
                if active_f[t, f]:
                    x = f_states[f]
                    for j in range(6):
                        new[x, j] = 0.0
                    new[x, 2] = 1.0
                    for e in range(f_targets.shape[1]):
                        p, y, r = f_probs[b, f, e], f_targets[f, e], f_rewards[b, f, e]
                        new[x, 0] += p * (r + gam * old[y, 0])
                        new[x, 3] += p * (r + gam * old[y, 3])
                        for j in (1, 2, 4, 5):
                            new[x, j] += p * old[y, j]
            for i in range(dec.size):
                if not active_dec[t, i]:
                    continue
                x, s = dec[i], s_dec[i]
                for s2 in range(S):
                    y = succ[i, s2]
                    g[0, s2], g[1, s2], g[2, s2] = old[y, 0], old[y, 1], old[y, 2]
                    if with_nominal:
                        g[3, s2] = old[y, 3]
                    if bounds:
                        g[4, s2], g[5, s2] = old[y, 4], old[y, 5]
                best, best_a = 0.0, -1
                hi, lo = 0.0, 0.0
                for a in range(A):
                    q = 0.0
                    for s2 in range(S):
                        q += Pb[s, a, s2] * g[0, s2]
                    q = r_sa[s, a] + gam * q
                    if best_a < 0 or q > best:
                        best, best_a = q, a
                    if bounds:
                        w_hi, w_lo = 0.0, 0.0
                        for s2 in range(S):
                            w_hi += Pb[s, a, s2] * g[4, s2]
                            w_lo += Pb[s, a, s2] * g[5, s2]
                        hi = w_hi if a == 0 else max(hi, w_hi)
                        lo = w_lo if a == 0 else min(lo, w_lo)
                w, rounds = 0.0, 1.0
                for s2 in range(S):
                    w += Pb[s, best_a, s2] * g[1, s2]
                    rounds += Pb[s, best_a, s2] * g[2, s2]
                u = 0.0
                if with_nominal:
                    an = nominal[t, i]
                    for s2 in range(S):
                        u += Pb[s, an, s2] * g[3, s2]
                    u = r_sa[s, an] + gam * u
                new[x, 0], new[x, 1], new[x, 2], new[x, 3] = best, w, rounds, u
                new[x, 4], new[x, 5] = hi, lo
                if t == 0:
                    first[i] = best_a
            old, new = new, old
        for j in range(6):
            out[j, b] = old[initial, j]
        for k in range(table_idx.size):
            table[b, k] = first[table_idx[k]]
    return out, table


@njit(cache=True, nogil=True)
def reach_layers(T, n, start, dec, s_dec, succ, support, f_states, f_targets, f_support,
                 absorbing):
    """``layers[t]``: the states a session can be in after exactly t rounds from ``start``
    (bool, shape (T + 1, n)), over the kernel's positive entries: a decision state's
    successors ``succ[i, s']`` where some action reaches s' (``support[s, s']``), a forced
    state's outcomes where they have probability (``f_support``), and the ``absorbing``
    states themselves."""
    layers = np.zeros((T + 1, n), dtype=np.bool_)
    layers[0] = start
    S = succ.shape[1]
    for t in range(T):
        now, nxt = layers[t], layers[t + 1]
        for i in range(dec.size):
            if now[dec[i]]:
                s = s_dec[i]
                for s2 in range(S):
                    if support[s, s2]:
                        nxt[succ[i, s2]] = True
        for f in range(f_states.size):
            if now[f_states[f]]:
                for e in range(f_targets.shape[1]):
                    if f_support[f, e]:
                        nxt[f_targets[f, e]] = True
        for x in absorbing:
            if now[x]:
                nxt[x] = True
    return layers


def shape_key(model: PwdModel) -> tuple:
    """What must be equal for two models to share a :class:`Shape`: their space, their episode
    sizes and where their tables are zero (which decides what a session can reach)."""
    ep = model.episode
    return (tuple(model.state_names), model.initial, model.actions, model.forced_action,
            ep.max_rounds, ep.max_triggers, ep.choice_after, (model.transitions > 0).tobytes(),
            (model.choice > 0).tobytes())


@dataclass(frozen=True, eq=False)
class Shape:
    """The structure models of one :func:`shape_key` share, laid out for :func:`sweep_models`:
    the episodic form's :class:`~rtplan.pwd.forms.Layout` and forced rows, and the rounds in
    which each state can be reached. No row of the kernel is built.

    Attributes
    ----------
    layout : Layout
    horizon : int
    forced, forced_targets : ndarray
        The forced states and their outcomes' targets (:func:`~rtplan.pwd.forms.forced_entries`).
    decision_k : ndarray of int, shape (S,)
        Per PwD state, the first k < K a session can decide there with (0 where none does), as
        :attr:`~rtplan.pwd.forms.CompiledModel.decision_k`.
    table_states : ndarray of int, shape (S,)
        Per PwD state, the augmented state its first-round action is read at.
    active : ndarray of bool, shape (horizon, n)
        The states reachable in round t from the start or from the table's states.
    """

    layout: Layout
    horizon: int
    forced: np.ndarray
    forced_targets: np.ndarray
    decision_k: np.ndarray
    table_states: np.ndarray
    active: np.ndarray

    @classmethod
    def of_model(cls, model: PwdModel, at_k: np.ndarray | None = None) -> Shape:
        """The shape of ``model``'s episodic form; its strategy table is read at ``at_k`` (per
        PwD state; default :attr:`decision_k`)."""
        ep = model.episode
        S, K, T, M = model.n_states, ep.choice_after, ep.max_rounds, ep.max_triggers
        lay = layout(model, M, True)
        forced, targets, probs, _ = forced_entries(model, model.reward_table(), lay)
        dec = lay.decision_states
        support = (model.transitions > 0).any(axis=0)      # some action reaches s' from s

        def reach(start: np.ndarray) -> np.ndarray:
            return reach_layers(T, lay.n, start, dec, lay.pwd[dec], lay.successor, support,
                                forced, targets, probs > 0, np.array([lay.stopped, lay.ended]))

        start = np.zeros(lay.n, dtype=bool)
        start[lay.initial] = True
        seen = np.asarray(reach(start).any(axis=0))
        decision_k = first_decision_k(lay.pwd, lay.k, seen, S, K)
        at_k = decision_k if at_k is None else np.asarray(at_k)
        table_states = augmented_index(np.arange(S), at_k, 1, S, K)
        start[table_states] = True
        return cls(layout=lay, horizon=T, forced=forced, forced_targets=targets,
                   decision_k=decision_k, table_states=table_states,
                   active=reach(start)[:T])


@dataclass(frozen=True)
class BatchSolution:
    """Per model, what :mod:`rtplan.pwd.batch` computes (each array has one entry per model)."""

    value: np.ndarray
    p_stop: np.ndarray
    rounds: np.ndarray
    p_min: np.ndarray | None
    p_max: np.ndarray | None
    nominal_value: np.ndarray | None
    first_round: np.ndarray          # (B, S) action ids


def solve_arrays(shape: Shape, P: np.ndarray, R: np.ndarray, f_probs: np.ndarray,
                 f_rewards: np.ndarray, gamma: np.ndarray, bounds: bool = True,
                 nominal: np.ndarray | None = None) -> BatchSolution:
    """:func:`sweep_models` on ``shape`` for models given as arrays: ``P`` (B, S, A, S'),
    ``R`` (B, A, S') the learnable actions' rewards, ``f_probs``/``f_rewards`` (B, F, 3)
    and ``gamma`` (B,). ``nominal``: the action id of a time-dependent strategy in every
    round and decision state (shape (horizon, n_decision)), whose value in each model is
    wanted."""
    lay = shape.layout
    dec = lay.decision_states
    index_of = np.full(lay.n, -1)
    index_of[dec] = np.arange(dec.size)
    nominal_actions = np.zeros((0, dec.size), dtype=np.int64) if nominal is None else nominal
    out, table = sweep_models(
        P, R, f_probs, f_rewards, gamma, shape.horizon, dec, lay.pwd[dec], lay.successor,
        shape.forced, shape.forced_targets, lay.stopped, lay.n, shape.active[:, dec],
        shape.active[:, shape.forced], nominal_actions, index_of[shape.table_states],
        lay.initial, bounds)
    return BatchSolution(value=out[0], p_stop=out[1], rounds=out[2],
                         nominal_value=out[3] if nominal is not None else None,
                         p_max=out[4] if bounds else None, p_min=out[5] if bounds else None,
                         first_round=table)


def solve_models(shape: Shape, models: Sequence[PwdModel],
                 reward_sets: Sequence[str | None] | None = None,
                 bounds: bool = True) -> BatchSolution:
    """Solve ``models`` (each of ``shape``'s :func:`shape_key`), each under its reward set
    (default: its own default)."""
    reward_sets = [None] * len(models) if reward_sets is None else reward_sets
    A = models[0].n_actions
    tables = [m.reward_table(r) for m, r in zip(models, reward_sets, strict=True)]
    forced = [forced_entries(m, R, shape.layout) for m, R in zip(models, tables, strict=True)]
    P = np.stack([m.transitions.transpose(1, 0, 2) for m in models])
    R = np.stack([t[:A] for t in tables])
    f_probs = np.stack([f[2] for f in forced])
    f_rewards = np.stack([f[3] for f in forced])
    gamma = np.array([m.episode.gamma for m in models], dtype=float)
    return solve_arrays(shape, P, R, f_probs, f_rewards, gamma, bounds)


# reassociation lets the 18-term dot products vectorise; no flag that assumes finite values
@njit(cache=True, nogil=True, fastmath={"reassoc", "contract", "nsz", "arcp"})
def scalarised_sweep(P, gamma, T, dec, s_dec, succ, r_dec, c_dec, row_start, indptr, indices,
                     data, reward, cost, others, active, lam, cheapest, tie,
                     initial):  # pragma: no cover - compiled
    """:func:`rtplan.mdp.loops.scalarised_pass` on an episodic kernel laid out by the
    compile: decision state ``dec[i]`` has a row per action a (``row_start[dec[i]] + a``)
    with probabilities ``P[s_dec[i], a]`` over the successors ``succ[i]`` and per-row reward
    and cost ``r_dec[i, a]``, ``c_dec[i, a]``; every other state (``others``) has one row,
    read from the CSR arrays. The same choices, ties included, as the generic pass."""
    n = row_start.size - 1
    S, A = succ.shape[1], r_dec.shape[1]
    rows = np.empty((T, n), dtype=np.int64)
    for t in range(T):
        rows[t] = row_start[:-1]
    v_r, v_c, n_r, n_c = np.zeros(n), np.zeros(n), np.zeros(n), np.zeros(n)
    q_r, q_c = np.empty((dec.size, A)), np.empty((dec.size, A))
    g_r, g_c = np.empty(S), np.empty(S)
    best = np.empty(dec.size)
    lo, hi = -np.inf, np.inf
    for t in range(T - 1, -1, -1):
        g = gamma ** t
        biggest = 0.0
        n_r[:] = 0.0
        n_c[:] = 0.0
        for x in others:            # one row each: nothing to choose
            if active[t, x]:
                r = row_start[x]
                a, c = g * reward[r], cost[r]
                for e in range(indptr[r], indptr[r + 1]):
                    a += data[e] * v_r[indices[e]]
                    c += data[e] * v_c[indices[e]]
                n_r[x], n_c[x] = a, c
                biggest = max(biggest, abs(-c if cheapest else a - lam * c))
        for i in range(dec.size):
            if not active[t, dec[i]]:
                continue
            for s2 in range(S):
                y = succ[i, s2]
                g_r[s2], g_c[s2] = v_r[y], v_c[y]
            s, b = s_dec[i], -np.inf
            for a in range(A):
                qr, qc = g * r_dec[i, a], c_dec[i, a]
                for s2 in range(S):
                    qr += P[s, a, s2] * g_r[s2]
                    qc += P[s, a, s2] * g_c[s2]
                q_r[i, a], q_c[i, a] = qr, qc
                q = -qc if cheapest else qr - lam * qc
                if q > b:
                    b = q
            best[i] = b
            biggest = max(biggest, abs(b))
        scale = tie * max(1.0, biggest)
        for i in range(dec.size):
            x = dec[i]
            if not active[t, x]:
                continue
            pick, key = -1, -np.inf
            for a in range(A):
                q = -q_c[i, a] if cheapest else q_r[i, a] - lam * q_c[i, a]
                if q >= best[i] - scale:
                    k = q_r[i, a] if cheapest else -q_c[i, a]
                    if pick < 0 or k > key:
                        pick, key = a, k
            rows[t, x] = row_start[x] + pick
            n_r[x], n_c[x] = q_r[i, pick], q_c[i, pick]
            low, high = multiplier_range(q_r[i], q_c[i], q_r[i, pick], q_c[i, pick])
            lo, hi = max(lo, low), min(hi, high)
        v_r, n_r = n_r, v_r
        v_c, n_c = n_c, v_c
    return rows, v_r[initial], v_c[initial], lo, hi


def scalarised_solver(aug: EpisodicModel, reward: np.ndarray, cost: np.ndarray,
                      gamma: float):
    """The ``best(lam)`` of :func:`rtplan.mdp.constrained.lagrangian` and
    :func:`~rtplan.mdp.constrained.pareto_front` on the episodic kernel ``aug`` (per-row
    ``reward`` discounted by ``gamma``, ``cost`` undiscounted): :func:`scalarised_sweep`,
    over the states the start reaches in each round."""
    from ..mdp.constrained import TIE, Strategy
    mdp, model = aug.mdp, aug.model
    A, dec = model.n_actions, aug.decision_states
    first = mdp.row_start[dec]
    if not np.all(mdp.row_start[dec + 1] - first == A) or \
            not np.all(mdp.row_action[first[:, None] + np.arange(A)] == np.arange(A)):
        raise ValueError("the kernel's decision rows are not one per action in order")
    on_rows = first[:, None] + np.arange(A)                    # (n_dec, A)
    reward = np.asarray(reward, dtype=float)
    cost = np.asarray(cost, dtype=float)
    others = np.setdiff1d(np.arange(mdp.n_states), dec)
    P = np.ascontiguousarray(model.transitions.transpose(1, 0, 2))
    active = aug.layers[:aug.horizon]

    def best(lam: float | None) -> Strategy:
        rows, v_r, v_c, lo, hi = scalarised_sweep(
            P, float(gamma), aug.horizon, dec, aug.pwd[dec], aug.successor, reward[on_rows],
            cost[on_rows], mdp.row_start, mdp.indptr, mdp.indices, mdp.data, reward, cost,
            others, active, 0.0 if lam is None else float(lam), lam is None, TIE,
            mdp.initial)
        return Strategy(rows=rows, reward=float(v_r), cost=float(v_c),
                        multipliers=(float(lo), float(hi)))

    return best
