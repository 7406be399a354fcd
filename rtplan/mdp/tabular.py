"""The engine's fast path for kernels laid out by classes: many models of one structure, each
solved by one compiled backward sweep.

A :class:`Tabular` kernel has *choice states*, each of a *class*, whose row for action a goes
to the state's j-th successor with the probability ``P[class, a, j]`` (one table per class,
shared by every state of the class), and *single-row states* whose one row goes to fixed
targets with probabilities of their own; one absorbing *target* state is counted. Many models
of one structure differ only in those arrays, so a round of a choice state is a few dense
products of length S, and nothing is built per model. What the sweep computes from the
initial state, per model (:meth:`Tabular.sweep`):

* ``value``: the optimum's expected discounted return (the first row that attains the
  maximum on ties, as :meth:`~rtplan.mdp.horizon.FiniteHorizon.optimum`);
* ``p_target`` and ``steps``: the probability of reaching the target within the horizon and
  the expected number of rounds before an absorbing state, under that optimum;
* ``p_min``, ``p_max``: the smallest and largest probability of reaching the target over all
  strategies (optional);
* ``first_round``: the optimal first-round action of the choice states asked for;
* ``nominal_value``: the value of a given time-dependent strategy (optional).

And the scalarised pass of the constrained search on one such kernel
(:meth:`Tabular.scalarised`). Both equal the generic finite-horizon engine's answers to
rounding (the choices, ties included); the tests compare them on random models.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numba import njit

from .core import MDP
from .horizon import TIE, FiniteHorizon, Scalarised
from .horizonloops import multiplier_range


class Layout(NamedTuple):
    """The structure of a :class:`Tabular` kernel, as the compiled sweeps read it.

    Attributes
    ----------
    choice : ndarray of int, shape (n_choice,)
        The choice states.
    cls : ndarray of int, shape (n_choice,)
        Each one's class: the table ``P[cls]`` its rows follow.
    succ : ndarray of int, shape (n_choice, S)
        Each one's successors: the j-th outcome of a row goes to ``succ[i, j]``.
    fixed : ndarray of int, shape (F,)
        The rows of the states that are no choice states and not absorbing, each by its
        state; a state with several such rows has them one after the other, and the sweep
        takes the best (the forced choice where the robot picks among offers).
    fixed_targets : ndarray of int, shape (F, W)
        Their rows' targets.
    fixed_first : ndarray of bool, shape (F,)
        Whether a row is its state's first.
    rgroup : ndarray of int, shape (C,)
        Each class's reward table (``R[b, rgroup[c]]``).
    target : int
        The absorbing state whose reachability is counted.
    n : int
        The number of states.
    initial : int
    """

    choice: np.ndarray
    cls: np.ndarray
    succ: np.ndarray
    fixed: np.ndarray
    fixed_targets: np.ndarray
    fixed_first: np.ndarray
    rgroup: np.ndarray
    target: int
    n: int
    initial: int


# reassociation lets the 18-term dot products vectorise; no flag that assumes finite values
@njit(cache=True, nogil=True)
def tabular_layers(T, n, start, choice, cls, succ, support, fixed, fixed_targets,
                   fixed_support, absorbing):  # pragma: no cover - compiled
    """:meth:`Tabular.layers`, compiled: ``layers[t]`` (bool, shape (T + 1, n))."""
    layers = np.zeros((T + 1, n), dtype=np.bool_)
    layers[0] = start
    S = succ.shape[1]
    for t in range(T):
        now, nxt = layers[t], layers[t + 1]
        for i in range(choice.size):
            if now[choice[i]]:
                c = cls[i]
                for j in range(S):
                    if support[c, j]:
                        nxt[succ[i, j]] = True
        for f in range(fixed.size):
            if now[fixed[f]]:
                for e in range(fixed_targets.shape[1]):
                    if fixed_support[f, e]:
                        nxt[fixed_targets[f, e]] = True
        for x in absorbing:
            if now[x]:
                nxt[x] = True
    return layers


@njit(cache=True, nogil=True, fastmath={"reassoc", "contract", "nsz", "arcp"},
      error_model="numpy")
def sweep_many(layout, P, R, f_probs, f_rewards, gamma, T, active_dec, active_f, nominal,
               nominal_f, table_idx, bounds, by_class):  # pragma: no cover - compiled
    """:meth:`Tabular.sweep`: the backward sweep of each model b of the ``layout`` (a
    :class:`Layout`).

    ``P`` (B, C, A, S): the rows of one class side by side; ``R`` (B, G, A, S): the reward
    of action a into the j-th successor, per reward group (``layout.rgroup``); ``f_probs``,
    ``f_rewards`` (B, F, W): the fixed rows' entries; ``gamma`` (B,). ``nominal`` (T,
    n_choice) action ids, or zero rows for none; ``nominal_f`` (T, F): whether the nominal
    strategy takes a fixed row (every row of a single-row state). ``by_class``: the choice
    states ordered by class, the order a round visits them in (the states of one class read
    the same table rows, which stay in cache). Returns value, p_target, steps,
    nominal_value, p_min, p_max (each (B,)) and the first-round actions of the choice states
    ``table_idx`` (B, len(table_idx))."""
    dec, s_dec, succ = layout.choice, layout.cls, layout.succ
    f_states, f_targets, f_first = layout.fixed, layout.fixed_targets, layout.fixed_first
    rgroup = layout.rgroup
    stopped, n, initial = layout.target, layout.n, layout.initial
    B, A, S = P.shape[0], R.shape[2], R.shape[3]
    C = P.shape[1]
    cand = np.empty(6)
    with_nominal = nominal.shape[0] > 0
    out = np.zeros((6, B))
    table = np.empty((B, table_idx.size), dtype=np.int64)
    first = np.zeros(dec.size, dtype=np.int64)
    # per state: 0 value, 1 p_stop, 2 rounds, 3 nominal value, 4 p_max, 5 p_min (one cache
    # line per successor); "old" is round t + 1, "new" round t
    old, new = np.zeros((n, 6)), np.zeros((n, 6))
    g = np.empty((6, S))
    r_sa = np.empty((C, A))
    for b in range(B):
        Pb, gam = P[b], gamma[b]
        old[:] = 0.0
        new[:] = 0.0
        for j in (1, 4, 5):          # P(stop) is 1 in `stopped`, whatever the round
            old[stopped, j] = 1.0
            new[stopped, j] = 1.0
        for s in range(C):           # expected immediate reward: the same every round
            Rg = R[b, rgroup[s]]
            for a in range(A):
                acc = 0.0
                for s2 in range(S):
                    acc += Pb[s, a, s2] * Rg[a, s2]
                r_sa[s, a] = acc
        for t in range(T - 1, -1, -1):
            for f in range(f_states.size):
                if active_f[t, f]:
                    x = f_states[f]
                    for j in range(6):
                        cand[j] = 0.0
                    cand[2] = 1.0
                    for e in range(f_targets.shape[1]):
                        p, y, r = f_probs[b, f, e], f_targets[f, e], f_rewards[b, f, e]
                        cand[0] += p * (r + gam * old[y, 0])
                        cand[3] += p * (r + gam * old[y, 3])
                        for j in (1, 2, 4, 5):
                            cand[j] += p * old[y, j]
                    if f_first[f]:
                        for j in range(6):
                            new[x, j] = cand[j]
                    else:                # another row of the same state: keep the best
                        if cand[0] > new[x, 0]:
                            new[x, 0], new[x, 1], new[x, 2] = cand[0], cand[1], cand[2]
                        new[x, 4] = max(new[x, 4], cand[4])
                        new[x, 5] = min(new[x, 5], cand[5])
                    if with_nominal and nominal_f[t, f]:
                        new[x, 3] = cand[3]
            for i in by_class:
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
                    if bounds:      # one pass over the row for all three: it is read once
                        w_hi, w_lo = 0.0, 0.0
                        for s2 in range(S):
                            p = Pb[s, a, s2]
                            q += p * g[0, s2]
                            w_hi += p * g[4, s2]
                            w_lo += p * g[5, s2]
                        hi = w_hi if a == 0 else max(hi, w_hi)
                        lo = w_lo if a == 0 else min(lo, w_lo)
                    else:
                        for s2 in range(S):
                            q += Pb[s, a, s2] * g[0, s2]
                    q = r_sa[s, a] + gam * q
                    if best_a < 0 or q > best:
                        best, best_a = q, a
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


# reassociation lets the 18-term dot products vectorise; no flag that assumes finite values
@njit(cache=True, nogil=True, fastmath={"reassoc", "contract", "nsz", "arcp"})
def scalarised_sweep(layout, csr, P, gamma, T, r_dec, c_dec, reward, cost, others, active,
                     lam, cheapest, tie):  # pragma: no cover - compiled
    """:meth:`Tabular.scalarised`: :func:`rtplan.mdp.horizonloops.scalarised_pass` on the
    ``layout`` (a :class:`Layout`): choice state ``choice[i]`` has a row per action a
    (``row_start[choice[i]] + a``) with probabilities ``P[cls[i], a]`` over its successors
    ``succ[i]`` and per-row reward and cost ``r_dec[i, a]``, ``c_dec[i, a]``; every other
    state (``others``) has one row, read from the kernel's CSR arrays ``csr`` (a
    :class:`~rtplan.mdp.core.CSR`). The same choices, ties included, as the generic pass."""
    dec, s_dec, succ, initial = layout.choice, layout.cls, layout.succ, layout.initial
    row_start, indptr, indices, data = csr.row_start, csr.indptr, csr.indices, csr.data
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


@dataclass(frozen=True)
class TabularSolution:
    """Per model, what :meth:`Tabular.sweep` computes (each array one entry per model)."""

    value: np.ndarray
    p_target: np.ndarray
    steps: np.ndarray
    p_min: np.ndarray | None
    p_max: np.ndarray | None
    nominal_value: np.ndarray | None
    first_round: np.ndarray          # (B, len(table)) action ids


@dataclass(frozen=True, eq=False)
class Tabular:
    """A kernel laid out by classes (see the module docstring), applied for ``horizon``
    rounds within ``active`` (the states each round can be in, closed forward).

    Attributes
    ----------
    layout : Layout
    horizon : int
    active : ndarray of bool, shape (horizon, n)
    """

    layout: Layout
    horizon: int
    active: np.ndarray

    @staticmethod
    def layers(layout: Layout, start: np.ndarray, horizon: int, support: np.ndarray,
               fixed_support: np.ndarray, absorbing: np.ndarray) -> np.ndarray:
        """``layers[t]``: the states a run can be in after exactly t rounds from ``start``,
        over the kernel's positive entries: a choice state's successors ``succ[i, j]`` where
        some action of its class reaches j (``support[cls, j]``), a single-row state's
        targets where they have probability (``fixed_support``), and the ``absorbing``
        states themselves.

        The same layers as :func:`rtplan.mdp.graph.layers_from_edges` on those edges (a test
        holds them equal), by :func:`tabular_layers`, which reads the layout instead of
        building and sweeping the edges (the bundled model's structure: 0.6 ms instead of
        1.4 ms)."""
        return tabular_layers(horizon, layout.n, np.asarray(start, dtype=np.bool_),
                              layout.choice, layout.cls, layout.succ,
                              np.asarray(support, dtype=np.bool_), layout.fixed,
                              layout.fixed_targets, np.asarray(fixed_support, dtype=np.bool_),
                              np.asarray(absorbing, dtype=np.int64))

    def sweep(self, P: np.ndarray, R: np.ndarray, fixed_probs: np.ndarray,
              fixed_rewards: np.ndarray, gamma: np.ndarray, table: np.ndarray,
              bounds: bool = True, nominal: np.ndarray | None = None,
              nominal_fixed: np.ndarray | None = None) -> TabularSolution:
        """:func:`sweep_many` for models given as arrays: ``P`` (B, C, A, S), ``R`` (B, G, A,
        S), ``fixed_probs``/``fixed_rewards`` (B, F, W) and ``gamma`` (B,); ``table`` the
        choice states (indices into ``layout.choice``) whose first-round action is wanted;
        ``nominal`` the action of a time-dependent strategy in every round and choice state
        (shape (horizon, n_choice)), whose value in each model is wanted, and ``nominal_fixed``
        which fixed rows it takes (shape (horizon, F); default every one: single rows)."""
        lay = self.layout
        nominal_actions = np.zeros((0, lay.choice.size), dtype=np.int64) if nominal is None \
            else nominal
        if nominal is None:
            nominal_fixed = np.zeros((0, lay.fixed.size), dtype=np.bool_)
        elif nominal_fixed is None:
            nominal_fixed = np.ones((self.horizon, lay.fixed.size), dtype=np.bool_)
        out, first = sweep_many(lay, P, R, fixed_probs, fixed_rewards, gamma, self.horizon,
                                self.active[:, lay.choice], self.active[:, lay.fixed],
                                nominal_actions, nominal_fixed, table, bounds,
                                np.argsort(lay.cls, kind="stable"))
        return TabularSolution(value=out[0], p_target=out[1], steps=out[2],
                               nominal_value=out[3] if nominal is not None else None,
                               p_max=out[4] if bounds else None,
                               p_min=out[5] if bounds else None, first_round=first)

    def scalarised(self, kernel: MDP, P: np.ndarray, reward: np.ndarray, cost: np.ndarray,
                   gamma: float):
        """:meth:`~rtplan.mdp.horizon.FiniteHorizon.scalarised` of ``kernel`` (this layout's
        rows: a choice state's row of action a is its a-th), by :func:`scalarised_sweep`.

        Raises
        ------
        ValueError
            If the kernel's choice states do not have one row per action, in order.
        """
        lay = self.layout
        A = P.shape[1]
        first = kernel.row_start[lay.choice]
        if not np.all(kernel.row_start[lay.choice + 1] - first == A) or \
                not np.all(kernel.row_action[first[:, None] + np.arange(A)] == np.arange(A)):
            raise ValueError("the kernel's choice rows are not one per action in order")
        on_rows = first[:, None] + np.arange(A)                    # (n_choice, A)
        reward = np.asarray(reward, dtype=float)
        cost = np.asarray(cost, dtype=float)
        others = np.setdiff1d(np.arange(kernel.n_states), lay.choice)
        P = np.ascontiguousarray(P)

        def best(lam: float | None) -> Scalarised:
            rows, v_r, v_c, lo, hi = scalarised_sweep(
                lay, kernel.csr_arrays, P, float(gamma), self.horizon, reward[on_rows],
                cost[on_rows], reward, cost, others, self.active,
                0.0 if lam is None else float(lam), lam is None, TIE)
            return Scalarised(rows=rows, reward=float(v_r), cost=float(v_c),
                              multipliers=(float(lo), float(hi)))

        return best

    def horizon_of(self, kernel: MDP) -> FiniteHorizon:
        """The generic engine on ``kernel`` with this one's rounds: what the fast paths
        equal."""
        return FiniteHorizon(kernel, self.horizon, self.active)
