"""How many logged sessions a study needs before the optimal strategy is known: simulated
studies, fitted and judged exactly.

For each study size n and each replicate: n sessions are drawn from the true model under the
logging strategy (:func:`rtplan.pwd.simulate.record`), the posterior-mean model is fitted to them
(:func:`rtplan.data.fit.fit`, prior: the model's structure with uniform rows unless given, so
that the study learns nothing from the truth), its exact optimum is found by backward
induction, and that strategy is evaluated exactly on the *true* model. Reported per n:

* ``agreement[s]``: the share of replicates whose fitted first-round action in PwD state s
  (at the k a session decides with, trigger 1) is the true optimum's; ``all_agree``: the share
  where every state agrees;
* ``regret``: ``(V* - V_true(fitted optimum)) / |V*|`` in percent, its mean and 10 %/90 %
  quantiles over replicates;
* ``p_stop``: P(stop) under the fitted optimum, on the true model.

Every replicate has its own stream (``SeedSequence(seed).spawn``): the same seed gives the same
study.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..mdp import backward_induction
from ..mdp.errors import OptionError, check_int
from ..model import PwdModel
from ..pwd.evaluate import evaluate
from ..pwd.forms import compile_episodic
from ..pwd.simulate import record
from ..strategies.named import kernel_strategy
from .fit import fit
from .simulated import as_log

MAX_REPLICATES = 10**5
MAX_SESSIONS = 10**6


@dataclass(frozen=True, eq=False)
class StudySize:
    """The replicates of one study size (see the module docstring)."""

    sessions: int
    agreement: np.ndarray        # (S,)
    all_agree: float
    regret_pct: np.ndarray       # (replicates,)
    p_stop: np.ndarray           # (replicates,)


@dataclass(frozen=True, eq=False)
class Study:
    """Every study size, the truth they are judged against and the settings."""

    model: PwdModel
    reward_set: str
    policy: str
    prior_strength: float
    replicates: int
    seed: int
    true_value: float
    true_p_stop: float
    sizes: list[StudySize]

    def first_size(self, agreement: float = 0.95, regret_pct: float = 1.0) -> int | None:
        """The smallest n whose mean agreement over states reaches ``agreement`` and whose
        mean regret is below ``regret_pct``; None if no size does."""
        for size in self.sizes:
            if size.agreement.mean() >= agreement and size.regret_pct.mean() < regret_pct:
                return size.sessions
        return None


def uniform_prior(model: PwdModel) -> PwdModel:
    """The model with every transition row uniform: a prior that knows the states, actions,
    rewards and rules, and nothing of the dynamics."""
    can = model.can_move()
    rows = np.broadcast_to(can / can.sum(axis=1, keepdims=True), model.transitions.shape).copy()
    rows.setflags(write=False)
    return dataclasses.replace(model, name=f"{model.name}-uniform", transitions=rows,
                               family=None, knobs={}, posterior=None)


def run_study(model: PwdModel, reward_set: str | None = None,
              sessions: Sequence[int] = (10, 30, 100, 300, 1000), replicates: int = 200,
              policy: str = "random", prior: PwdModel | None = None,
              prior_strength: float = 1.0, seed: int = 0, progress=None) -> Study:
    """The study of the module docstring; ``progress(1)`` after each replicate."""
    check_int("replicates", replicates, 1, MAX_REPLICATES)
    if not sessions:
        raise OptionError("sessions", "", "give at least one study size")
    for n in sessions:
        check_int("sessions", n, 1, MAX_SESSIONS)
    check_int("seed", seed, 0, 2**63 - 1)
    aug = compile_episodic(model, reward_set)
    truth = backward_induction(aug.mdp, aug.horizon)
    true_eval = evaluate(aug, truth.policy)
    at_k = aug.decision_k
    table = np.array([aug.state(s, int(k), 1) for s, k in enumerate(at_k)])
    true_first = aug.mdp.row_action[truth.policy[0, table]]
    logging = kernel_strategy(aug, policy)
    prior = uniform_prior(model) if prior is None else prior
    streams = np.random.SeedSequence(seed).spawn(len(sessions) * replicates)
    sizes = []
    for i, n in enumerate(sessions):
        agree = np.zeros(model.n_states)
        every, regret, p_stop = 0, np.zeros(replicates), np.zeros(replicates)
        for r in range(replicates):
            stream = streams[i * replicates + r].generate_state(1)[0]
            log = as_log(aug, record(aug, logging, n, int(stream)))
            fitted = compile_episodic(fit(log, prior, prior_strength).model, aug.reward_set)
            if not (np.array_equal(fitted.mdp.row_state, aug.mdp.row_state)
                    and np.array_equal(fitted.mdp.row_action, aug.mdp.row_action)):
                raise OptionError("prior", prior.name, "the fitted model's kernel has other "
                                  "rows than the true model's (another space or actions?)")
            found = backward_induction(fitted.mdp, fitted.horizon)
            same = fitted.mdp.row_action[found.policy[0, table]] == true_first
            agree += same
            every += bool(same.all())
            on_truth = evaluate(aug, found.policy)
            regret[r] = 100 * (true_eval.value - on_truth.value) / abs(true_eval.value)
            p_stop[r] = on_truth.p_stop
            if progress is not None:
                progress(1)
        sizes.append(StudySize(sessions=n, agreement=agree / replicates,
                               all_agree=every / replicates, regret_pct=regret, p_stop=p_stop))
    return Study(model=model, reward_set=aug.reward_set, policy=policy,
                 prior_strength=prior_strength, replicates=replicates, seed=seed,
                 true_value=true_eval.value, true_p_stop=true_eval.p_stop, sizes=sizes)
