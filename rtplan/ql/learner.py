"""One Q-learner, step by step from Python: for protocols other than the paper's.

:func:`rtplan.ql.protocol.run_protocol` runs the paper's protocol inside the compiled kernel;
:class:`QLearner` exposes the same pieces (training sessions, the greedy strategy, sessions of a
fixed strategy on the evaluation stream) so a protocol can be written as a Python loop with
any measurement between the calls. Both call the same kernel functions in the same order, so
the paper's protocol written with a QLearner gives the same numbers as ``run_protocol``
(a test checks it).
"""

from __future__ import annotations

import numpy as np

from ..mdp.errors import check_float
from ..pwd.forms import EpisodicModel
from . import loops
from .arrays import SimArrays, sim_arrays
from .contract import COUNTER, N_LOG
from .protocol import check_variant, play, q_rows, streams


class QLearner:
    """Q-learning of ``variant`` ("revised", "standard", "counter-aware") on the episodic
    model ``aug``, zero-initialised, epsilon-greedy, with the training and evaluation streams
    of ``seed`` (:func:`rtplan.ql.protocol.streams`).

    Attributes
    ----------
    q : ndarray, shape (n_pwd, n_actions), or (n_pwd * choice_after, n_actions) for
        counter-aware (row s * choice_after + k)
        The Q table, updated in place by :meth:`train`.
    sessions : int
        Training sessions run so far.
    """

    def __init__(self, aug: EpisodicModel, variant: str = "revised", seed: int = 0,
                 alpha: float = 0.05, epsilon: float = 0.1, boot_ended: bool = False,
                 sim: SimArrays | None = None):
        self._code = check_variant(variant)
        check_float("alpha", alpha, 0.0, 1.0, low_open=True)
        check_float("epsilon", epsilon, 0.0, 1.0)
        self.sim = sim_arrays(aug) if sim is None else sim
        self.variant, self.alpha, self.epsilon = variant, alpha, epsilon
        self._env = self.sim.env
        self._rows = q_rows(self.sim, self._code, boot_ended)
        self._train_rng, self._eval_seed = streams(seed)
        self._played = 0             # sessions drawn on the evaluation's run so far
        K = self.sim.choice_after
        self.q = np.zeros((self.sim.n_pwd * (K if self._code == COUNTER else 1),
                           self.sim.n_actions))
        self.offers = np.zeros((self.sim.n_pwd, self.sim.n_offers))   # where the robot
        self.sessions = 0                                             # chooses the kind

    def train(self, n: int = 1) -> tuple[np.ndarray, np.ndarray]:
        """Run ``n`` training sessions; returns their (undiscounted, discounted) returns,
        shape (n, 2), and the sum of Q after each, shape (n,)."""
        sim = self.sim
        returns, qsum = np.zeros((n, 2)), np.zeros(n)
        loops.learn(self._env, self._rows, self._code, self.q, self.offers, self.alpha,
                    self.epsilon, sim.initial, sim.horizon, sim.gamma, self._train_rng,
                    returns, qsum, np.zeros((0, N_LOG), dtype=np.int64))
        self.sessions += n
        return returns, qsum

    def greedy_policy(self) -> np.ndarray:
        """The greedy strategy, shape (n_pwd, choice_after): the action taken in PwD state s
        with bad-moment run k (the first of equal Q values); where the robot chooses the
        trigger kind, a column more: the offer when the choice falls due in s; where it
        chooses the first kind, a last column: that kind."""
        return loops.greedy_policy(self.q, self.offers, self._code, self.sim.n_pwd,
                                   self.sim.choice_after, loops.first_pwd(self._env))

    def play(self, policy: np.ndarray | None, n: int,
             record: int = 0) -> tuple[np.ndarray, np.ndarray]:
        """``n`` sessions of ``policy`` (shape (n_pwd, choice_after); None: uniformly random)
        on the evaluation's run (the next ``n`` sessions of its seed), so they never change
        what is learned; as :func:`rtplan.ql.protocol.play`."""
        found = play(self.sim, policy, n, self._eval_seed, self._played, record)
        self._played += n
        return found
