"""Session logs drawn from a model: :func:`rtplan.pwd.simulate.record`'s rounds as the columns of
a session log (:mod:`rtplan.data.log`), and as its CSV text."""

from __future__ import annotations

import numpy as np

from ..model import CHOICE_OUTCOMES
from ..output.csvcodes import csv_bytes
from ..pwd.forms import EpisodicModel
from ..pwd.simulate import Rounds
from .log import COLUMNS, SessionLog


def _columns(aug: EpisodicModel, rounds: Rounds,
             reward: np.ndarray | None = None) -> dict[str, np.ndarray]:
    """The log's columns as codes: the forced choice's outcome read off the state it leads
    to, the next PwD state -1 past the end of a session; each round's reward ``reward``, or
    its entry's."""
    model, mdp = aug.model, aug.mdp
    # the forced choice is n_actions, whichever trigger kind the robot offered with it
    action = np.minimum(mdp.row_action[rounds.row], model.n_actions)
    forced = action == model.n_actions
    after = rounds.next_state
    stop, keep_on, change = (CHOICE_OUTCOMES.index(o) for o in ("stop", "continue", "change"))
    changed = (after == aug.ended) | (aug.m[np.maximum(after, 0)] > aug.m[rounds.state])
    outcome = np.where(after == aug.stopped, stop, np.where(changed, change, keep_on))
    return {"session": rounds.session, "step": rounds.step, "trigger": aug.m[rounds.state],
            "state": aug.pwd[rounds.state], "action": action,
            "outcome": np.where(forced, outcome, -1),
            "next_state": np.where(aug.terminal[after], -1, aug.pwd[after]),
            "k": aug.k[rounds.state],
            "reward": mdp.entry_reward[rounds.entry] if reward is None else reward}


def as_log(aug: EpisodicModel, rounds: Rounds) -> SessionLog:
    """The rounds as the :class:`SessionLog` reading their CSV would give (``line``: the
    row's line in that file)."""
    c = _columns(aug, rounds)
    return SessionLog(session=c["session"], step=c["step"], trigger=c["trigger"],
                      state=c["state"], action=c["action"], outcome=c["outcome"],
                      next_state=c["next_state"], k=c["k"], reward=c["reward"],
                      line=np.arange(rounds.session.size) + 2)


def log_csv(aug: EpisodicModel, rounds: Rounds, reward: np.ndarray | None = None) -> bytes:
    """The rounds as a session log's CSV text: one row per robot action, the forced choice
    with its outcome, the reward drawn (``reward``, per round, where it is not the entry's:
    under noisy perception, the true state's)."""
    model = aug.model
    c = _columns(aug, rounds, reward)
    values, reward = np.unique(c["reward"], return_inverse=True)
    T, M = aug.horizon, model.episode.max_triggers
    n_sessions = int(rounds.session.max()) + 1 if rounds.session.size else 0
    columns = [
        (c["session"], [str(i) for i in range(n_sessions)]),
        (c["step"], [str(i) for i in range(T)]),
        (c["trigger"] - 1, [str(i) for i in range(1, M + 1)]),
        (c["state"], model.state_names),
        (c["action"], [*model.actions, model.forced_action]),
        (c["outcome"], CHOICE_OUTCOMES),
        (c["next_state"], model.state_names),
        (reward, [repr(float(v)) for v in values]),
    ]
    return csv_bytes(COLUMNS, columns)
