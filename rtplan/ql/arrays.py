"""The simulator's view of a compiled episodic model: plain arrays for the compiled loops.

Everything the learners need is derived here from the :class:`~rtplan.pwd.forms.EpisodicModel`
(the same arrays the exact solvers read), so the dynamics exist once.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from ..mdp.sampling import Sampler
from ..pwd.forms import EpisodicModel
from .contract import ENDED, IDX, LIVE, STOPPED, Env


@dataclass(frozen=True, eq=False)
class SimArrays:
    """The simulator's view of one compiled episodic model: the arrays the loops sample
    (``env``, a :class:`~rtplan.ql.contract.Env`: the kernel's CSR rows and their alias tables
    as the engine's one sampler holds them (:class:`rtplan.mdp.sampling.Sampler`), the row each
    action takes in each state, each state's PwD state, k and kind, and the random strategy's
    alias tables), and the sizes the Python side needs.
    """

    env: Env
    sampler: Sampler
    initial: int
    horizon: int
    gamma: float
    n_pwd: int
    n_actions: int
    choice_after: int
    reset: int
    n_offers: int = 1               # the forced choice's rows: one per trigger kind offered
    n_first: int = 1                # the kinds the robot may open with (1: none to choose)

    @property
    def policy_width(self) -> int:
        """Columns of a strategy table: k < choice_after, the offer where there are several,
        and the first kind where the robot chooses it (:mod:`rtplan.ql.loops`)."""
        return self.choice_after + (1 if self.n_offers > 1 else 0) + \
            (1 if self.n_first > 1 else 0)


def sim_arrays(aug: EpisodicModel) -> SimArrays:
    """The kernel's arrays of ``aug``. Indices are 32-bit: the session loops run about twice
    as fast on them as on 64-bit ones (measured in ``analyses/bench/ql.py``)."""
    from ..mdp.sampleloops import alias_tables
    from ..strategies.rows import uniform_random
    mdp, model = aug.mdp, aug.model
    if mdp.indptr[-1] >= 2**31:
        raise ValueError(f"the kernel has {mdp.indptr[-1]} entries: more than the simulator's "
                         "32-bit indices hold")
    sampler = aug.sampler
    random_keep, random_alias = alias_tables(mdp.row_start.astype(np.int64), uniform_random(aug))
    A = model.n_actions
    action_rows = np.full((mdp.n_states, A), -1, dtype=IDX)
    forced_row = np.full(mdp.n_states, -1, dtype=IDX)
    rows = np.arange(mdp.n_rows)
    learnable = (mdp.row_action >= 0) & (mdp.row_action < A)
    action_rows[mdp.row_state[learnable], mdp.row_action[learnable]] = rows[learnable]
    forced = mdp.row_action == A            # the first offer's row, where there are several
    forced_row[mdp.row_state[forced]] = rows[forced]
    action_rows[mdp.row_state[forced]] = rows[forced, None]
    kind = np.full(mdp.n_states, LIVE, dtype=IDX)
    kind[aug.stopped], kind[aug.ended] = STOPPED, ENDED
    opening = aug.opening
    chooses_first = opening is not None and not opening.drawn
    return SimArrays(
        env=Env(indptr=sampler.indptr.astype(IDX), indices=sampler.indices.astype(IDX),
                keep=sampler.keep, alias=sampler.alias.astype(IDX), reward=sampler.reward,
                action_rows=action_rows, forced_row=forced_row,
                row_action=mdp.row_action.astype(IDX), pwd=np.maximum(aug.pwd, 0).astype(IDX),
                k=aug.k.astype(IDX), kind=kind, row_start=mdp.row_start.astype(IDX),
                row_state=mdp.row_state.astype(IDX), random_keep=random_keep,
                random_alias=random_alias.astype(IDX), over=aug.terminal.copy(),
                opening=-1 if opening is None else opening.state,
                starts=(np.array([mdp.initial]) if opening is None else opening.starts
                        ).astype(IDX),
                open_actions=np.zeros((0, 1), dtype=np.int64) if opening is None else
                opening.actions.astype(np.int64), chooses_first=chooses_first,
                stand=aug.stand_ins),
        sampler=sampler, initial=int(mdp.initial), horizon=int(aug.horizon),
        gamma=float(mdp.gamma),
        n_pwd=model.n_states, n_actions=A, choice_after=aug.choice_after, reset=model.change_to,
        n_offers=len(model.offers),
        n_first=opening.starts.size if chooses_first and opening is not None else 1)


def perceived_arrays(product: SimArrays, perceived: np.ndarray, n_pwd: int,
                     reset: int) -> SimArrays:
    """The arrays of a product chain of true and perceived states
    (:mod:`rtplan.perception.product`) as a learner that acts on what it perceives samples
    them: the sessions follow the product, the learner's tables are indexed by the perceived
    PwD state ``perceived[x]`` (one of ``n_pwd``) and the perceived run."""
    env = product.env._replace(pwd=np.maximum(perceived, 0).astype(IDX))
    return replace(product, env=env, n_pwd=n_pwd, reset=reset)
