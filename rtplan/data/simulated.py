"""Session logs drawn from a model: :func:`rtplan.simulate.record`'s rounds as the columns of
a session log (:mod:`rtplan.data.log`), and as its CSV text."""

from __future__ import annotations

import numpy as np

from ..compile import EpisodicModel
from ..model import CHOICE_OUTCOMES
from ..output.csvcodes import csv_bytes
from ..simulate import Rounds
from .log import COLUMNS


def log_csv(aug: EpisodicModel, rounds: Rounds) -> bytes:
    """The rounds as a session log's CSV text: one row per robot action, the forced choice
    with its outcome (read off the state it leads to), the reward drawn."""
    model, mdp = aug.model, aug.mdp
    action = mdp.row_action[rounds.row]                      # the forced choice: n_actions
    forced = action == model.n_actions
    after = rounds.next_state
    stop, keep_on, change = (CHOICE_OUTCOMES.index(o) for o in ("stop", "continue", "change"))
    changed = (after == aug.ended) | (aug.m[np.maximum(after, 0)] > aug.m[rounds.state])
    outcome = np.where(after == aug.stopped, stop, np.where(changed, change, keep_on))
    outcome = np.where(forced, outcome, -1)
    next_pwd = np.where(aug.terminal[after], -1, aug.pwd[after])
    values, reward = np.unique(mdp.entry_reward[rounds.entry], return_inverse=True)
    T, M = aug.horizon, model.episode.max_triggers
    n_sessions = int(rounds.session.max()) + 1 if rounds.session.size else 0
    columns = [
        (rounds.session, [str(i) for i in range(n_sessions)]),
        (rounds.step, [str(i) for i in range(T)]),
        (aug.m[rounds.state] - 1, [str(i) for i in range(1, M + 1)]),
        (aug.pwd[rounds.state], model.state_names),
        (action, [*model.actions, model.forced_action]),
        (outcome, CHOICE_OUTCOMES),
        (next_pwd, model.state_names),
        (reward, [repr(float(v)) for v in values]),
    ]
    return csv_bytes(COLUMNS, columns)
