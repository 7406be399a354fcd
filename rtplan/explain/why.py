"""Why the optimum acts as it does in one PwD state, and where a rule departs from it.

For a PwD state s, at every round t, run k and trigger m a session can be in (episodic form),
each learnable action's Q-value ``Q_t(x, a) = r(x, a) + gamma * sum_j P(j | x, a) V*_{t+1}(j)``
(from round t's own discounting: the value of the rest of the session), the best action, the
runner-up and the margin between them.
"""

from __future__ import annotations

import numpy as np

from ..mdp.errors import OptionError
from ..pwd.forms import EpisodicModel


def why(aug: EpisodicModel, state: str) -> list[dict]:
    """One row per (round, run, trigger) where a session can be in ``state`` deciding: each
    action's Q-value, the best, the runner-up and the margin."""
    model = aug.model
    try:
        s = model.space.index(state)
    except ValueError as exc:
        raise OptionError("state", state, str(exc)) from None
    K = aug.choice_after
    q_all = row_values(aug, aug.finite.optimum().values)
    here = (aug.pwd == s) & (aug.k < K)
    rows_out = []
    for t, x in zip(*np.nonzero(aug.live & here[None, :]), strict=True):
        rows = aug.action_rows[x, :model.n_actions]
        q = q_all[t, rows]
        order = np.argsort(-q, kind="stable")
        rows_out.append({"round": int(t) + 1, "run": int(aug.k[x]), "changes": int(aug.m[x]) - 1,
                         "q": {model.actions[a]: float(q[a]) for a in range(model.n_actions)},
                         "best": model.actions[order[0]], "runner_up": model.actions[order[1]],
                         "margin": float(q[order[0]] - q[order[1]])})
    return rows_out


def row_values(aug: EpisodicModel, values: np.ndarray) -> np.ndarray:
    """``Q[t, r] = reward[r] + gamma * sum_j P(j | r) V_{t+1}(j)`` for every round and kernel
    row, from the optimum's values ``V`` (shape (horizon + 1, n_states))."""
    mdp = aug.mdp
    return np.stack([mdp.reward + mdp.gamma * mdp.expect(values[t + 1])
                     for t in range(aug.horizon)])


def departures(aug: EpisodicModel, rows: np.ndarray) -> list[dict]:
    """Where the strategy ``rows`` (per round and state) takes another action than the
    optimum in a deciding state a session under it reaches: round, state, run, changes, both
    actions, the chance a session under the strategy is there and what the optimum's action
    is worth more there (its Q-value minus the strategy's), likeliest first."""
    model, mdp, K = aug.model, aug.mdp, aug.choice_after
    solution = aug.finite.optimum()
    d = aug.finite.distributions(rows)[:aug.horizon]
    deciding = (aug.pwd >= 0) & (aug.k < K)
    theirs, best = mdp.row_action[rows], mdp.row_action[solution.policy]
    apart = (theirs != best) & deciding[None, :] & (d > 0)
    t, x = np.nonzero(apart)
    q = row_values(aug, solution.values)
    worth = q[t, solution.policy[t, x]] - q[t, rows[t, x]]
    order = np.lexsort((x, t, -d[t, x]))
    return [{"round": int(t[i]) + 1, "state": model.state_names[aug.pwd[x[i]]],
             "run": int(aug.k[x[i]]), "changes": int(aug.m[x[i]]) - 1,
             "rule": model.actions[theirs[t[i], x[i]]],
             "optimum": model.actions[best[t[i], x[i]]], "probability": float(d[t[i], x[i]]),
             "worth": float(worth[i])} for i in order]
