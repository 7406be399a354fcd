"""Strategies as rows of a compiled model: a table of actions per PwD state (or per PwD state
and k) as the rows it takes, the random strategy's row weights, and the clinician rule."""

from __future__ import annotations

import numpy as np

from ..pwd.forms import CompiledModel


def strategy_rows(aug: CompiledModel, actions, offers=None) -> np.ndarray:
    """Kernel rows of a stationary strategy given per PwD state (shape (S,)) or per (PwD
    state, k) (shape (S, K)), as action ids or action names. Where the robot chooses the
    trigger kind it offers with the choice, ``offers`` gives it per PwD state (indices into
    ``model.offers``; default: the first kind everywhere), or a last column of ``actions``
    (shape (S, K + 1), as the learners' tables have it)."""
    model = aug.model
    actions = np.asarray(actions)
    if actions.dtype.kind in "US":
        ids = {a: i for i, a in enumerate(model.actions)}
        unknown = [a for a in actions.ravel() if a not in ids]
        if unknown:
            raise ValueError(f"unknown action {unknown[0]!r} (actions: {', '.join(model.actions)})")
        actions = np.vectorize(ids.__getitem__)(actions)
    S, K = model.n_states, aug.choice_after
    if actions.shape == (S, K + 1) and len(model.offers) > 1 and offers is None:
        actions, offers = actions[:, :K], actions[:, K]    # a learner's table: offers last
    if actions.shape == (S,):
        actions = np.repeat(actions[:, None], K, axis=1)
    if actions.shape != (S, K):
        raise ValueError(f"a strategy gives one action per PwD state (shape ({S},)) or per "
                         f"(state, k) (shape ({S}, {K})), not shape {actions.shape}")
    if actions.min() < 0 or actions.max() >= model.n_actions:
        raise ValueError("action ids must be learnable actions 0..n_actions-1")
    per_state = np.full(aug.n_states, -1)
    deciding = (aug.pwd >= 0) & (aug.k < K)
    per_state[deciding] = actions[aug.pwd[deciding], aug.k[deciding]]
    if offers is not None:
        offers = np.asarray(offers)
        if offers.shape != (S,) or offers.min() < 0 or offers.max() >= len(model.offers):
            raise ValueError(f"offers are one of 0..{len(model.offers) - 1} per PwD state")
        forced = (aug.pwd >= 0) & (aug.k == K)
        per_state[forced] = model.n_actions + offers[aug.pwd[forced]]
    return aug.mdp.policy_rows(per_state)


def uniform_random(aug: CompiledModel) -> np.ndarray:
    """Row weights of the random strategy: each learnable action with equal probability where
    the robot decides (the forced choice, and absorbing self-loops, with probability 1)."""
    mdp = aug.mdp
    counts = np.diff(mdp.row_start)
    return 1.0 / counts[mdp.row_state]
