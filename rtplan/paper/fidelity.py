"""How closely a PwD model reproduces what Yuan et al. (2021) report, measured exactly.

Three measures, each computed from the model's exact optimum (episodic form, first round,
trigger 1, each PwD state at the first k with which a session decides there):

* **strategy facts**: the Results text's seven (:data:`rtplan.paper.facts.POLICY_FACTS`) and
  Table 2's state -> action pairs under R1 (read from the bundled session log). A fact's
  *margin* is ``Q*(s, paper's action) - max_{b != paper's} Q*(s, b)``: positive where the
  optimum takes the paper's action, and how much the model may move before it stops doing so;
* **the R1/R2 difference**: the PwD states whose first-round optimal actions under R1 and R2
  differ. A state's *agreement margin* is ``max_a min(m_R1(s, a), m_R2(s, a))`` with
  ``m(s, a)`` the margin of action a: positive exactly where one action is optimal under both;
* **the likelihood of Table 2**: :func:`rtplan.data.log.log_likelihood` of the paper's logged
  session (its 49 transitions and the choice at step 4).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..data.log import SessionLog
from ..mdp import backward_induction
from ..mdp.errors import ModelError
from ..model import PwdModel
from ..model.reader import BUNDLED
from ..pwd.forms import compile_episodic
from .facts import POLICY_FACTS

TABLE2_LOG = BUNDLED / "yuan2021_table2.csv"
TABLE2_REWARD = "R1"          # Table 2 logs the final R1 strategy (Sec. 4)


@dataclass(frozen=True)
class FactCheck:
    """One strategy fact and how the model's exact optimum stands to it."""

    source: str            # "text" or "Table 2"
    reward_set: str
    state: str
    action: str            # the paper's
    optimum: str           # the exact optimum's
    margin: float          # > 0: met

    @property
    def met(self) -> bool:
        """Whether the optimum takes the paper's action (by a positive margin)."""
        return self.margin > 0


@dataclass(frozen=True)
class Fidelity:
    """All three measures for one model (see the module docstring)."""

    facts: tuple[FactCheck, ...]
    differing: tuple[str, ...]          # states where R1's and R2's optima differ
    agreement: dict[str, float]         # per state: the agreement margin
    log_likelihood: float
    transitions: int                    # logged rows the likelihood sums over


def table2_facts(model: PwdModel, log: SessionLog) -> tuple[tuple[str, str, str], ...]:
    """Table 2's (reward set, state, action) pairs from its log: each state where the logged
    strategy chose a learnable action, once, in order of first appearance. Raises ModelError
    if the log gives one state two actions (a stationary strategy cannot)."""
    chosen: dict[int, int] = {}
    for state, action, line in zip(log.state, log.action, log.line, strict=True):
        if action >= model.n_actions:
            continue                        # the forced choice is no fact about the strategy
        if chosen.setdefault(int(state), int(action)) != action:
            raise ModelError(model.name, f"Table 2 log, line {line}",
                             f"state {model.state_names[state]} has two actions")
    return tuple((TABLE2_REWARD, model.state_names[s], model.actions[a])
                 for s, a in chosen.items())


def paper_facts(model: PwdModel, log: SessionLog | None = None) -> tuple[tuple[str, ...], ...]:
    """Every strategy fact as (source, reward set, state, action): the text's, then Table 2's
    (from ``log``, default the bundled Table 2 log)."""
    from ..data.log import read_log
    log = read_log(TABLE2_LOG, model) if log is None else log
    return (tuple(("text", *f) for f in POLICY_FACTS)
            + tuple(("Table 2", *f) for f in table2_facts(model, log)))


def facts_met(facts, strategies: dict[str, dict[str, str]]) -> list[bool]:
    """Per fact (:func:`paper_facts`), whether ``strategies[reward set][state]`` is the
    paper's action."""
    return [strategies[r][state] == action for _, r, state, action in facts]


def first_round_q(model: PwdModel, reward_set: str) -> np.ndarray:
    """``Q*[s, a]`` in the first round at trigger 1, each PwD state at its decision k, shape
    (S, A); -inf for an action a state does not offer."""
    aug = compile_episodic(model, reward_set)
    mdp = aug.mdp
    q_rows = mdp.q_values(backward_induction(mdp, aug.horizon).values[1])
    q = np.full((model.n_states, model.n_actions), -np.inf)
    for s, k in enumerate(aug.decision_k):
        x = aug.state(s, int(k), 1)
        rows = np.arange(mdp.row_start[x], mdp.row_start[x + 1])
        q[s, mdp.row_action[rows]] = q_rows[rows]
    return q


def action_margins(q: np.ndarray) -> np.ndarray:
    """``m[s, a] = q[s, a] - max_{b != a} q[s, b]`` for a table of Q-values ``q[s, a]``."""
    margins = np.empty_like(q)
    for a in range(q.shape[1]):
        margins[:, a] = q[:, a] - np.delete(q, a, axis=1).max(axis=1)
    return margins


def agreement_margins(r1: np.ndarray, r2: np.ndarray) -> np.ndarray:
    """Per state, ``max_a min(m_R1(s, a), m_R2(s, a))`` from two tables of
    :func:`action_margins`: positive exactly where one action is optimal under both."""
    return np.minimum(r1, r2).max(axis=1)


def decision_margins(model: PwdModel, reward_set: str) -> np.ndarray:
    """``m[s, a]``: the margin of action a in PwD state s under ``reward_set`` (see the module
    docstring), shape (S, A); -inf for an action a state does not offer."""
    return action_margins(first_round_q(model, reward_set))


def fidelity(model: PwdModel, log_path: Path = TABLE2_LOG) -> Fidelity:
    """The three measures for ``model``, which needs the reward sets R1 and R2 and the
    paper's state and action names."""
    from ..data.log import counted_rows, log_likelihood, read_log
    missing = {"R1", "R2"} - set(model.reward_sets)
    if missing:
        raise ModelError(model.name, "rewards.relevance", f"fidelity to the paper needs the "
                         f"reward sets R1 and R2 (missing: {', '.join(sorted(missing))})")
    margins = {r: decision_margins(model, r) for r in ("R1", "R2")}
    names = list(model.state_names)

    def check(source: str, reward_set: str, state: str, action: str) -> FactCheck:
        m = margins[reward_set][names.index(state)]
        return FactCheck(source=source, reward_set=reward_set, state=state, action=action,
                         optimum=model.actions[int(np.argmax(m))],
                         margin=float(m[model.actions.index(action)]))

    log = read_log(log_path, model)
    facts = tuple(check(*f) for f in paper_facts(model, log))
    best = {r: np.argmax(m, axis=1) for r, m in margins.items()}
    differing = tuple(names[s] for s in np.flatnonzero(best["R1"] != best["R2"]))
    both = agreement_margins(margins["R1"], margins["R2"])
    transitions, choices = counted_rows(model, log)
    return Fidelity(facts=facts, differing=differing,
                    agreement={n: float(x) for n, x in zip(names, both, strict=True)},
                    log_likelihood=log_likelihood(model, log),
                    transitions=int(transitions.sum() + choices.sum()))


def report_lines(f: Fidelity) -> list[str]:
    """The measures as the lines a model file's header states them (and its test re-derives):
    one per fact, met or not with its margin, then the R1/R2 difference and the likelihood."""
    lines = []
    for c in f.facts:
        verdict = "met    " if c.met else "not met"
        other = "" if c.met else f"the optimum takes {c.optimum}, "
        lines.append(f"{verdict} {c.source:<7} {c.reward_set} {c.state} {c.action} "
                     f"({other}margin {c.margin:.3f})")
    lines.append(f"R1 and R2 optima differ in {len(f.differing)} states: "
                 f"{', '.join(f.differing) or 'none'}")
    lines.append(f"log-likelihood of Table 2: {f.log_likelihood:.2f} over {f.transitions} "
                 f"logged transitions ({f.log_likelihood / f.transitions:.3f} a step)")
    return lines
