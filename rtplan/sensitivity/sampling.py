"""Uncertainty: models drawn row-wise from Dirichlet(C * nominal row), each solved exactly.

C reads as "each row was estimated from C observations". For each drawn model the compiled
kernel's structure is kept (the successor table of the decision states, the forced rows); only
P(s' | s, a) changes. One backward sweep per model, numba-compiled and parallel over models,
computes at once:

* the optimal value V*_0 and the optimal first-round action of every PwD state (at the k a
  session decides with, trigger 1),
* P(stop) under that model's optimal strategy,
* the value of the *nominal* optimal strategy in that model (its regret is V*_0 minus it).

Rounds are limited to the states reachable from the start and from the strategy table's
states, which is all these answers read.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit, prange

from ..compile import EpisodicModel
from ..errors import OptionError, check_float, check_int
from ..mdp import Solution, forward_layers
from ..threads import worker_pool

MAX_SAMPLES = 10**7          # drawn models; each costs ~1 ms
# beyond this a Dirichlet draw is the nominal row to double precision (and inf gives NaN)
MAX_CONCENTRATION = 1e15


# reassociation lets the 18-term dot products vectorise; no flag that assumes finite values
@njit(parallel=True, cache=True, fastmath={"reassoc", "contract", "nsz", "arcp"},
      error_model="numpy")
def solve_batch(P, R, gamma, T, dec, s_dec, succ, f_states, f_targets, f_probs, f_rewards,
                 stopped, n, active_dec, active_f, nominal, table_idx, initial):
    """One backward sweep per drawn model of ``P`` (shape (B, S, A, S')), in parallel over
    models: the optimal value, P(stop) under the optimum and the nominal strategy's value
    from ``initial``, and the optimal first-round action of the states ``table_idx`` (indices
    into the decision states). The arguments are the kernel's structure, laid out by
    :func:`sample_models`."""
    B, A, S = P.shape[0], R.shape[0], R.shape[1]        # P: (B, S, A, S'), rows of s together
    value = np.empty(B)
    p_stop = np.empty(B)
    nominal_value = np.empty(B)
    table = np.empty((B, table_idx.size), dtype=np.int64)
    for b in prange(B):
        Pb = P[b]
        V, W, U = np.zeros(n), np.zeros(n), np.zeros(n)
        V2, W2, U2 = np.zeros(n), np.zeros(n), np.zeros(n)
        W[stopped] = 1.0
        W2[stopped] = 1.0
        gv, gw, gu = np.empty(S), np.empty(S), np.empty(S)
        first = np.zeros(dec.size, dtype=np.int64)
        r_sa = np.zeros((S, A))            # expected immediate reward: the same every round
        for s in range(S):
            for a in range(A):
                for s2 in range(S):
                    r_sa[s, a] += Pb[s, a, s2] * R[a, s2]
        for t in range(T - 1, -1, -1):
            for f in range(f_states.size):
                if active_f[t, f]:
                    x = f_states[f]
                    v, w, u = 0.0, 0.0, 0.0
                    for j in range(f_targets.shape[1]):
                        p, y, r = f_probs[f, j], f_targets[f, j], f_rewards[f, j]
                        v += p * (r + gamma * V[y])
                        u += p * (r + gamma * U[y])
                        w += p * W[y]
                    V2[x], U2[x], W2[x] = v, u, w
            for i in range(dec.size):
                if not active_dec[t, i]:
                    continue
                x, s = dec[i], s_dec[i]
                for s2 in range(S):
                    y = succ[i, s2]
                    gv[s2] = gamma * V[y]
                    gu[s2] = gamma * U[y]
                    gw[s2] = W[y]
                best, best_a = 0.0, -1
                for a in range(A):
                    q = r_sa[s, a]
                    for s2 in range(S):
                        q += Pb[s, a, s2] * gv[s2]
                    if best_a < 0 or q > best:
                        best, best_a = q, a
                an = nominal[t, i]
                w, u = 0.0, r_sa[s, an]
                for s2 in range(S):
                    w += Pb[s, best_a, s2] * gw[s2]
                    u += Pb[s, an, s2] * gu[s2]
                V2[x], W2[x], U2[x] = best, w, u
                if t == 0:
                    first[i] = best_a
            V, V2 = V2, V
            W, W2 = W2, W
            U, U2 = U2, U
        value[b], p_stop[b], nominal_value[b] = V[initial], W[initial], U[initial]
        for k in range(table_idx.size):
            table[b, k] = first[table_idx[k]]
    return value, p_stop, nominal_value, table


@dataclass(frozen=True, eq=False)
class Samples:
    """The drawn models' answers (see the module docstring)."""

    concentration: float | np.ndarray     # one C, or per row (A, S): a posterior
    value: np.ndarray            # (n,) optimal value of each drawn model
    p_stop: np.ndarray           # (n,) P(stop) under each model's optimal strategy
    nominal_value: np.ndarray    # (n,) value of the nominal optimal strategy in each model
    strategy: np.ndarray         # (n, S) optimal first-round action per PwD state
    nominal_strategy: np.ndarray  # (S,)

    @property
    def regret(self) -> np.ndarray:
        """V* of each drawn model minus the nominal strategy's value in it (>= 0)."""
        return self.value - self.nominal_value

    @property
    def stability(self) -> np.ndarray:
        """Per PwD state: the share of drawn models in which the nominal action stays optimal."""
        return (self.strategy == self.nominal_strategy[None, :]).mean(axis=0)


def draw(P: np.ndarray, concentration, n: int, rng: np.random.Generator) -> np.ndarray:
    """``n`` tables with each row ~ Dirichlet(C * nominal row) (zero entries stay zero),
    returned as (n, S, A, S'): the rows of one PwD state side by side. ``concentration`` is
    one C for every row, or one per row (shape (A, S): a fitted model's posterior); a row of
    concentration 0 carries no uncertainty and stays the nominal row."""
    per_row = np.broadcast_to(np.asarray(concentration, dtype=float), P.shape[:2])
    fixed = (per_row == 0).T                                   # (S, A)
    alpha = (np.where(per_row == 0, 1.0, per_row)[..., None] * P).transpose(1, 0, 2)
    gam = rng.standard_gamma(np.broadcast_to(alpha, (n, *alpha.shape)))
    total = gam.sum(axis=-1, keepdims=True)
    if not np.all(total > 0):
        # every entry of a row drew 0: at this concentration the draws underflow
        raise OptionError("concentration", concentration, "is too small: some rows' Dirichlet "
                          "draws underflow to 0 (use a larger concentration)")
    gam /= total
    if fixed.any():
        gam[:, fixed] = P.transpose(1, 0, 2)[fixed]
    return gam


def sample_models(aug: EpisodicModel, solution: Solution, at_k: dict[str, int], n: int,
                  concentration, seed: int, batch: int = 500, progress=None) -> Samples:
    """Solve ``n`` models drawn around ``aug``'s (episodic form, backward-induction optimum
    ``solution``), reproducibly from ``seed``; ``concentration``: one C, or one per row
    (:func:`draw`)."""
    if np.ndim(concentration) == 0:
        check_float("concentration", concentration, 0.0, MAX_CONCENTRATION, low_open=True)
    check_int("samples", n, 0, MAX_SAMPLES)
    check_int("seed", seed, 0, 2**63 - 1)
    mdp, model, T = aug.mdp, aug.model, aug.horizon
    A = model.n_actions
    R = model.reward_table(aug.reward_set)[:A]
    dec = aug.decision_states
    index_of = np.full(mdp.n_states, -1)
    index_of[dec] = np.arange(dec.size)
    table_states = np.array([aug.state(s, at_k[st.name], 1) for s, st in enumerate(model.states)])
    start = np.zeros(mdp.n_states, dtype=bool)
    start[table_states] = True
    start[mdp.initial] = True
    active = forward_layers(mdp, start, T)[:T]
    forced = np.flatnonzero(mdp.labels["forced"])
    targets, probs = mdp.padded_rows
    rows = mdp.row_start[forced]
    width = int(np.diff(mdp.indptr)[rows].max())
    f_targets, f_probs = targets[rows, :width], probs[rows, :width]
    f_rewards = mdp.padded(mdp.entry_reward)[rows, :width]
    nominal = mdp.row_action[solution.policy[:, dec]]
    nominal_strategy = mdp.row_action[solution.policy[0, table_states]]
    # each batch draws from its own stream spawned from the seed (the same numbers whatever
    # the threads); the next batch is drawn while this one is solved
    sizes = [min(batch, n - lo) for lo in range(0, n, batch)]
    rngs = [np.random.default_rng(s) for s in np.random.SeedSequence(seed).spawn(len(sizes))]
    parts = []
    with worker_pool(1) as pool:
        def submit(i: int):
            return pool.submit(draw, model.transitions, concentration, sizes[i], rngs[i])

        # one batch drawn ahead, no more: a batch holds batch x S x A x S floats
        pending = [submit(0)] if sizes else []
        for i in range(len(sizes)):
            drawn = pending.pop().result()
            if i + 1 < len(sizes):
                pending.append(submit(i + 1))
            parts.append(solve_batch(
                drawn, R, mdp.gamma, T, dec, aug.pwd[dec], aug.successor, forced, f_targets,
                f_probs, f_rewards, aug.stopped, mdp.n_states, active[:, dec],
                active[:, forced], nominal, index_of[table_states], mdp.initial))
            if progress:
                progress(len(drawn))
    value, p_stop, nominal_value, strategy = (np.concatenate(x) for x in zip(*parts, strict=True))
    return Samples(concentration=concentration, value=value, p_stop=p_stop,
                   nominal_value=nominal_value, strategy=strategy,
                   nominal_strategy=nominal_strategy)
