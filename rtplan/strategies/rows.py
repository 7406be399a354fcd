"""Strategies as rows of a compiled model: a table of actions per PwD state (or per PwD state
and k) as the rows it takes, the random strategy's row weights, and the clinician rule."""

from __future__ import annotations

import numpy as np

from ..pwd.forms import CompiledModel


def strategy_rows(aug: CompiledModel, actions, offers=None, first: int | None = None
                  ) -> np.ndarray:
    """The kernel rows of a stationary strategy.

    In the opening the strategy takes the action of the start state of the kind (drawn or
    chosen); the forced choice is taken wherever it is due.

    Parameters
    ----------
    aug : CompiledModel
        The compiled model.
    actions : array_like of int or str, shape (S,) or (S, K)
        The action per PwD state, or per (PwD state, k), as action ids or names; a learner's
        table may carry extra columns after the K: the offer, then the first kind.
    offers : array_like of int, shape (S,), optional
        Where the robot chooses the trigger kind it offers with the choice: the offer per PwD
        state (indices into ``model.offers``; default: the first kind everywhere).
    first : int, optional
        Where the robot chooses the first trigger's kind: that kind (default: the first).

    Returns
    -------
    ndarray of int, shape (n_states,)
        The row each augmented state takes, for :func:`~rtplan.pwd.evaluate.evaluate`.

    Raises
    ------
    ValueError
        For an unknown action name or a table of the wrong shape.
    """
    model = aug.model
    actions = np.asarray(actions)
    if actions.dtype.kind in "US":
        ids = {a: i for i, a in enumerate(model.actions)}
        unknown = [a for a in actions.ravel() if a not in ids]
        if unknown:
            raise ValueError(f"unknown action {unknown[0]!r} (actions: {', '.join(model.actions)})")
        actions = np.vectorize(ids.__getitem__)(actions)
    S, K = model.n_states, aug.choice_after
    opening = aug.opening
    chooses_first = opening is not None and not opening.drawn
    if actions.ndim == 2 and actions.shape[1] > K:        # a learner's table: extra columns
        extra = [len(model.offers) > 1 and offers is None, chooses_first and first is None]
        if actions.shape == (S, K + sum(extra)):
            column = K
            if extra[0]:
                offers, column = actions[:, K], K + 1
            if extra[1]:
                first = int(actions[0, column])
            actions = actions[:, :K]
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
    if first is not None and not chooses_first:
        raise ValueError(f"model {model.name!r}: the robot does not choose the first kind")
    if opening is not None:
        if first is not None and not 0 <= first < opening.starts.size:
            raise ValueError(f"the first kind is one of 0..{opening.starts.size - 1}")
        at_start = actions[aug.pwd[opening.starts], 0]
        row = opening.rows_for(at_start[None], None if opening.drawn else [first or 0])[0]
        per_state[opening.state] = opening.first_action + row
    return aug.mdp.policy_rows(per_state)


def uniform_random(aug: CompiledModel) -> np.ndarray:
    """Row weights of the random strategy: each learnable action with equal probability where
    the robot decides (the forced choice, and absorbing self-loops, with probability 1)."""
    mdp = aug.mdp
    counts = np.diff(mdp.row_start)
    return 1.0 / counts[mdp.row_state]
