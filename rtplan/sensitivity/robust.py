"""Robust dynamic programming: each row P(.|s, a) may move within an L1 ball of radius rho.

The adversary picks, in every round and every augmented state separately (an (s,a)-
rectangular set per round), the worst distribution q with ||q - p||_1 <= rho. For values z of
the successors the inner problem

    min_q q . z   s.t.  q in the simplex,  ||q - p||_1 <= rho

is solved exactly by moving delta = min(rho / 2, 1 - p_min) of mass onto the successor of
lowest z, taken from the successors of highest z first (Iyengar 2005; Nilim & El Ghaoui 2005).
The choice model (stop / continue / change) is not perturbed.
"""

from __future__ import annotations

import numpy as np

from ..pwd.forms import EpisodicModel


def worst_case(p: np.ndarray, z: np.ndarray, rho: float) -> tuple[np.ndarray, np.ndarray]:
    r"""The inner problem of robust dynamic programming, row by row.

    .. math::

        \min_q\; q \cdot z \quad \text{s.t.}\quad q \in \Delta,\;
        \lVert q - p \rVert_1 \le \rho

    solved exactly by moving :math:`\delta = \min(\rho/2, 1 - p_{\min})` of mass onto the
    successor of lowest z, taken from the successors of highest z first.

    Parameters
    ----------
    p : ndarray, shape (..., n)
        The nominal rows (last axis: successors).
    z : ndarray, shape (..., n)
        The successors' values.
    rho : float
        The L1 radius.

    Returns
    -------
    q : ndarray, shape (..., n)
        The minimising rows.
    value : ndarray, shape (...)
        :math:`q \cdot z`.
    """
    low = np.argmin(z, axis=-1)
    p_low = np.take_along_axis(p, low[..., None], -1)[..., 0]
    delta = np.minimum(rho / 2.0, 1.0 - p_low)
    order = np.argsort(-z, axis=-1, kind="stable")             # highest value first
    ps = np.take_along_axis(p, order, -1)
    is_low = order == low[..., None]
    ps_other = np.where(is_low, 0.0, ps)
    before = np.cumsum(ps_other, axis=-1) - ps_other
    removed = np.clip(delta[..., None] - before, 0.0, ps_other)
    qs = ps - removed
    q = np.empty_like(p)
    np.put_along_axis(q, order, qs, -1)
    np.put_along_axis(q, low[..., None],
                      np.take_along_axis(q, low[..., None], -1) + delta[..., None], -1)
    return q, (q * z).sum(axis=-1)


def robust_backward_induction(aug: EpisodicModel, rho: float,
                              actions: np.ndarray | None = None,
                              offers: np.ndarray | None = None
                              ) -> tuple[np.ndarray, np.ndarray]:
    """Robust backward induction: every row may move within an L1 ball of radius ``rho``, the
    adversary choosing in every round and state (:func:`worst_case`).

    Where the robot chooses the trigger kind it offers, the robust optimum takes the best
    offer; in the session's opening, the best row (each row's worst case is the weighted sum of
    its prompts' in the start states).

    Parameters
    ----------
    aug : EpisodicModel
    rho : float
        The L1 radius.
    actions : ndarray of int, shape (horizon, n_decision), optional
        A fixed strategy's learnable action per round and decision state: its worst case
        instead of the robust optimum.
    offers : ndarray of int, optional
        With ``actions``: the forced row per round and forced state (:func:`nominal_offers`).

    Returns
    -------
    values : ndarray, shape (horizon + 1, n_states)
        The robust values ``V[t]``.
    actions : ndarray of int, shape (horizon, n_decision)
        The robust-optimal (or the given) learnable action per round and decision state.
    """
    if rho < 0:
        raise ValueError("the radius must be non-negative")
    mdp, T, gamma = aug.mdp, aug.horizon, aug.mdp.gamma
    model = aug.model
    A = model.n_actions
    R = model.reward_table(aug.reward_set)[:A]
    dec, succ = aug.decision_states, aug.successor
    P = model.transitions[:, aug.pwd[dec], :].transpose(1, 0, 2)      # (n_dec, A, S)
    forced = np.flatnonzero(mdp.labels["forced"])
    forced_rows = mdp.rows_of(forced)            # one per state, or one per offer
    V = np.zeros((T + 1, mdp.n_states))
    chosen = np.zeros((T, dec.size), dtype=np.int64)
    for t in range(T - 1, -1, -1):
        z = R[None, :, :] + gamma * V[t + 1][succ][:, None, :]          # (n_dec, A, S)
        _, q = worst_case(P, z, rho)                                     # (n_dec, A)
        if actions is None:
            chosen[t] = np.argmax(q, axis=1)
        else:
            chosen[t] = actions[t]
        V[t, dec] = q[np.arange(dec.size), chosen[t]]
        if offers is None:
            q_f = mdp.reward[forced_rows] + gamma * mdp.expect(V[t + 1], forced_rows)
            V[t, forced] = mdp.group_max(q_f, False, forced)[0]
        else:
            rows = offers[t, :forced.size]
            V[t, forced] = mdp.reward[rows] + gamma * mdp.expect(V[t + 1], rows)
    opening = aug.opening
    if opening is not None:         # each row a weighted sum of its prompts' worst cases
        q0 = q[np.searchsorted(dec, opening.starts)[None, :], np.maximum(opening.actions, 0)]
        per_row = (opening.weights * q0).sum(axis=1)
        V[0, opening.state] = per_row.max() if offers is None else \
            per_row[mdp.row_action[offers[0, -1]] - opening.first_action]
    return V, chosen


def nominal_offers(aug: EpisodicModel, policy_rows: np.ndarray) -> np.ndarray:
    """A backward-induction policy's forced row per round and forced state (its offer where
    the robot chooses the trigger kind), then, where the session has an opening, its row
    there."""
    fixed = np.flatnonzero(aug.mdp.labels["forced"])
    if aug.opening is not None:
        fixed = np.append(fixed, aug.opening.state)
    return policy_rows[:, fixed]


def nominal_actions(aug: EpisodicModel, policy_rows: np.ndarray) -> np.ndarray:
    """A backward-induction policy (rows per round and state) as the learnable action per
    round and decision state."""
    return aug.mdp.row_action[policy_rows[:, aug.decision_states]]
