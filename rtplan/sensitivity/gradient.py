"""Local sensitivity of the optimal value and of P(stop) to the transition probabilities.

For the episodic form with optimal strategy pi (backward induction), occupancies d_t (the
distribution of the augmented state after t rounds under pi), values V_t and the probability
W_t of stopping in the remaining rounds under pi, the partial derivatives with respect to one
entry P(s' | s, a) of the PwD model, all other entries held fixed, are

    dV_0 / dP(s'|s,a) = sum_t gamma^t sum_x d_t(x) [pi_t(x) = a, pwd(x) = s]
                                   (R(a, s') + gamma V_{t+1}(succ(x, s')))
    dP(stop) / dP(s'|s,a) = sum_t sum_x d_t(x) [pi_t(x) = a, pwd(x) = s] W_{t+1}(succ(x, s'))

where succ(x, s') is the augmented state the rules lead to. A row of the session's opening
(where the first kind is drawn or chosen: :class:`rtplan.pwd.forms.Opening`) counts as the
prompt it takes in each kind's start state x, weighted by that kind's probability. The first
is the derivative of the *optimal* value wherever the optimal action is unique (envelope
theorem); the second is that of P(stop) under the optimal strategy held fixed. A direction
that keeps rows stochastic (mass moved from s1 to s2 in the row (s, a)) has derivative
G[a, s, s2] - G[a, s, s1]. A knob theta of a parametric family acts through all entries:
dV/dtheta = sum G * dP/dtheta, with dP/dtheta from central differences of the family's tables.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..mdp import Solution
from ..model.family import knobs_of, with_knobs
from ..pwd.forms import EpisodicModel


@dataclass(frozen=True, eq=False)
class Gradients:
    """The partial derivatives of the module docstring, per (action, s, s')."""

    value: np.ndarray      # (n_actions, S, S): dV_0 / dP(s'|s,a)
    p_stop: np.ndarray     # (n_actions, S, S): dP(stop) / dP(s'|s,a), strategy held fixed


def stop_values(aug: EpisodicModel, rows: np.ndarray) -> np.ndarray:
    """``W[t]``: probability of stopping within the remaining rounds, under the strategy
    ``rows`` (per round and state); shape (horizon + 1, n)."""
    return aug.finite.evaluate(rows, aug.stop_step, 1.0)


def gradients(aug: EpisodicModel, solution: Solution) -> Gradients:
    """The partial derivatives at the model ``aug`` was compiled from; ``solution`` is its
    backward-induction optimum."""
    mdp, T, gamma = aug.mdp, aug.horizon, aug.mdp.gamma
    model = aug.model
    A, S = model.n_actions, model.n_states
    rows, V = solution.policy, solution.values
    d = aug.finite.distributions(rows)
    W = stop_values(aug, rows)
    R = model.reward_table(aug.reward_set)[:A]
    dec, succ = aug.decision_states, aug.successor
    s_dec = aug.pwd[dec]
    G = np.zeros((A, S, S))
    Gs = np.zeros((A, S, S))
    for t in range(T):
        w = d[t, dec]
        on = w > 0
        if not on.any():
            continue
        a = mdp.row_action[rows[t, dec[on]]]
        nxt = succ[on]
        np.add.at(G, (a, s_dec[on]), (gamma ** t * w[on])[:, None]
                  * (R[a] + gamma * V[t + 1][nxt]))
        np.add.at(Gs, (a, s_dec[on]), w[on][:, None] * W[t + 1][nxt])
    opening = aug.opening
    if opening is not None:         # its prompts, in the start states (round 0 only)
        mass = d[0, opening.state]
        i = mdp.row_action[rows[0, opening.state]] - opening.first_action
        on = opening.weights[i] > 0
        x, a = opening.starts[on], opening.actions[i, on]
        w = mass * opening.weights[i, on]
        nxt = succ[np.searchsorted(dec, x)]
        np.add.at(G, (a, aug.pwd[x]), w[:, None] * (R[a] + gamma * V[1][nxt]))
        np.add.at(Gs, (a, aug.pwd[x]), w[:, None] * W[1][nxt])
    return Gradients(value=G, p_stop=Gs)


def knob_gradients(aug: EpisodicModel, grads: Gradients, step: float = 1e-6) -> dict:
    """dV/dtheta and dP(stop)/dtheta for every knob of a parametric model."""
    model = aug.model
    out = {}
    for name, (_, _, _, value) in knobs_of(model).items():
        h = step * max(1.0, abs(value))
        up = with_knobs(model, {name: value + h}).transitions
        down = with_knobs(model, {name: value - h}).transitions
        dP = (up - down) / (2 * h)
        out[name] = {"value": float((grads.value * dP).sum()),
                     "p_stop": float((grads.p_stop * dP).sum())}
    return out


def top_directions(aug: EpisodicModel, grads: Gradients, n: int = 20) -> list[dict]:
    """The row-stochastic directions of largest effect on the value: in each row (s, a), mass
    moved from the successor with the smallest derivative that has mass to spare to the one
    with the largest. Ranked by |dV|; each with its dP(stop)."""
    model = aug.model
    P = model.transitions
    out = []
    for a, action in enumerate(model.actions):
        for s, st in enumerate(model.states):
            g = grads.value[a, s]
            donors = np.flatnonzero(P[a, s] > 0)
            lo = donors[np.argmin(g[donors])]
            hi = int(np.argmax(g))
            if lo == hi:
                continue
            out.append({"action": action, "state": st.name, "from": model.states[lo].name,
                        "to": model.states[hi].name, "dvalue": float(g[hi] - g[lo]),
                        "dp_stop": float(grads.p_stop[a, s, hi] - grads.p_stop[a, s, lo])})
    out.sort(key=lambda r: -abs(r["dvalue"]))
    return out[:n]
