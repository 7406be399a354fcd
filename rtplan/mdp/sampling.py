"""Runs of an MDP drawn by the one row sampler (:mod:`rtplan.mdp.sampleloops`): a
:class:`Sampler` holds a model's alias tables, and draws sessions of a strategy, each from its
own stream of the run's seed (see there for the stream discipline and the order of draws).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from .core import MDP


class StandIns(NamedTuple):
    """Rows that stand for rows of other states, resolved before their round is drawn (the
    compiled loops read it): row ``first + i`` takes row ``rows[i, j]``, j the kind
    ``chosen[i]`` or, where that is -1, one drawn by the alias tables ``keep``/``alias`` (a
    one-row CSR, ``indptr``) of the kinds' probabilities. ``first`` is -1 where there are
    none (:meth:`none`). rtplan's stand-ins are the opening's rows
    (:class:`rtplan.pwd.forms.Opening`), so a session's first round is drawn, and
    recorded, in the start state of its kind."""

    first: int
    rows: np.ndarray
    chosen: np.ndarray
    indptr: np.ndarray
    keep: np.ndarray
    alias: np.ndarray

    @classmethod
    def none(cls) -> StandIns:
        return cls.of(-1, np.zeros((0, 1), dtype=np.int64), np.zeros(0, dtype=np.int64),
                      np.ones(1))

    @classmethod
    def of(cls, first: int, rows: np.ndarray, chosen: np.ndarray,
           probabilities: np.ndarray) -> StandIns:
        from .sampleloops import alias_tables
        indptr = np.array([0, probabilities.size], dtype=np.int64)
        keep, alias = alias_tables(indptr, np.asarray(probabilities, dtype=np.float64))
        return cls(first=int(first), rows=np.ascontiguousarray(rows, dtype=np.int64),
                   chosen=np.asarray(chosen, dtype=np.int64), indptr=indptr, keep=keep,
                   alias=alias)


@dataclass(frozen=True)
class Runs:
    """Sessions drawn by :meth:`Sampler.runs`.

    Attributes
    ----------
    returns : ndarray, shape (n, 2)
        Each session's undiscounted and discounted return.
    steps : ndarray of int, shape (n,)
        Its rounds.
    last : ndarray of int, shape (n,)
        The state it ended in.
    session, step, row, entry : ndarray of int or None
        With ``record``: every round of every session, session after session, each in round
        order: the row taken and the entry drawn.
    """

    returns: np.ndarray
    steps: np.ndarray
    last: np.ndarray
    session: np.ndarray | None = None
    step: np.ndarray | None = None
    row: np.ndarray | None = None
    entry: np.ndarray | None = None


@dataclass(frozen=True, eq=False)
class Sampler:
    """An MDP's rows as the sampler draws them: CSR arrays (32-bit indices where they fit:
    the session loops run about twice as fast on them), each row's alias tables, and each
    entry's reward.

    Attributes
    ----------
    indptr, indices : ndarray of int
    keep, alias : ndarray
        The rows' alias tables (:func:`~rtplan.mdp.sampleloops.alias_tables`).
    reward : ndarray of float
        Per entry.
    row_start : ndarray of int
        Each state's rows (for a randomised strategy's draw of a row).
    """

    indptr: np.ndarray
    indices: np.ndarray
    keep: np.ndarray
    alias: np.ndarray
    reward: np.ndarray
    row_start: np.ndarray

    @classmethod
    def of(cls, mdp: MDP) -> Sampler:
        """The sampler of ``mdp``'s rows."""
        from .sampleloops import alias_tables
        index = np.int32 if mdp.indptr[-1] < 2**31 and mdp.n_rows < 2**31 else np.int64
        keep, alias = alias_tables(mdp.indptr.astype(np.int64), mdp.data.astype(np.float64))
        return cls(indptr=mdp.indptr.astype(index), indices=mdp.indices.astype(index),
                   keep=keep, alias=alias.astype(index),
                   reward=mdp.entry_reward.astype(np.float64),
                   row_start=mdp.row_start.astype(index))

    def draw(self, row: int, state: int) -> tuple[int, int]:
        """One entry of ``row`` from the stream state ``state``: the entry, and the stream's
        next state (for a caller that draws a round at a time)."""
        from .sampleloops import draw_one
        j, nxt = draw_one(self.indptr, self.keep, self.alias, row, np.uint64(state))
        return int(j), int(nxt)

    def runs(self, strategy: np.ndarray, n: int, seed: int, initial: int,
             over: np.ndarray, horizon: int, gamma: float, first: int = 0,
             record: bool = False, stand: StandIns | None = None) -> Runs:
        """Sessions ``first .. first + n - 1`` of the run with ``seed`` from ``initial``, of
        ``strategy`` (a row per state, a row per round and state, or a weight per row),
        each until an ``over`` state or ``horizon`` rounds; with ``record``, every round
        (a stand-in row, ``stand``, as the row it stood for)."""
        from .sampleloops import alias_tables, run_sessions
        strategy = np.asarray(strategy)
        over = np.asarray(over, dtype=bool)
        rows: np.ndarray | None = None
        if strategy.dtype.kind == "f":
            row_keep, row_alias = alias_tables(self.row_start.astype(np.int64), strategy)
        else:
            row_keep, row_alias = np.zeros(0), np.zeros(0, dtype=np.int64)
            # -1 where a session is over: the loop reads one table to know both
            rows = np.where(over, -1, np.atleast_2d(strategy)).astype(self.indices.dtype)
        returns, steps = np.zeros((n, 2)), np.zeros(n, dtype=np.int64)
        last = np.zeros(n, dtype=np.int64)
        args = (self.indptr, self.indices, self.keep, self.alias, self.reward, rows,
                self.row_start.astype(np.int64), row_keep, row_alias, over, initial, horizon,
                gamma, np.uint64(seed), first, returns, steps, last)
        stand = StandIns.none() if stand is None else stand
        run_sessions(*args, None, None, None, stand)
        if not record:
            return Runs(returns=returns, steps=steps, last=last)
        # the same sessions again, their rounds written where the first run says they go
        offsets = np.concatenate([[0], np.cumsum(steps)])
        row, entry = np.zeros(offsets[-1], dtype=np.int64), np.zeros(offsets[-1], dtype=np.int64)
        run_sessions(*args, offsets, row, entry, stand)
        session = np.repeat(np.arange(n), steps)
        return Runs(returns=returns, steps=steps, last=last, session=session,
                    step=np.arange(offsets[-1]) - offsets[session], row=row, entry=entry)
