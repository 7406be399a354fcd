"""The exact answer for one model, reward set and form: what ``rtplan solve --exact`` reports.

It composes the pieces: compile, solve, evaluate the optimal strategy exactly, bound the
probability of stopping over all strategies, and read the strategy per PwD state and k.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .compile import AugmentedMDP, compile_model
from .evaluate import Evaluation, StopBounds, evaluate, stop_bounds
from .model import PwdModel
from .solve import (Solution, backward_induction, linear_program, policy_iteration,
                    value_iteration)

METHODS = {"episodic": ("backward-induction", "lp"),
           "stationary": ("policy-iteration", "value-iteration", "lp")}


@dataclass(frozen=True, eq=False)
class ExactResult:
    aug: AugmentedMDP
    solution: Solution
    evaluation: Evaluation
    bounds: StopBounds
    cross_check: dict | None = None      # the episodic LP: its numbers beside the optimum

    @property
    def model(self) -> PwdModel:
        return self.aug.model

    @property
    def value(self) -> float:
        """The solver's optimal value at the start (what its method, residual and bound
        describe); the evaluation of its strategy agrees to rounding."""
        v = self.solution.values
        return float((v[0] if v.ndim == 2 else v)[self.aug.mdp.initial])

    def kernel_rows(self, t: int = 0) -> np.ndarray:
        p = self.solution.policy
        return p[t] if p.ndim == 2 else p

    def action_at(self, pwd: int, k: int, m: int = 1, t: int = 0) -> str:
        row = self.kernel_rows(t)[self.aug.state(pwd, k, m)]
        return self.aug.mdp.action_names[self.aug.mdp.row_action[row]]

    def strategy(self) -> dict[str, dict[str, str]]:
        """First-round action (m = 1) per PwD state name and k (as a string)."""
        K = self.aug.choice_after
        return {st.name: {str(k): self.action_at(s, k) for k in range(K)}
                for s, st in enumerate(self.model.states)}

    def margins(self, t: int = 0, m: int = 1) -> dict[str, dict[str, dict]]:
        """Per PwD state and k: the best action, the runner-up and the decision margin
        Q*(best) - Q*(runner-up) at round t (episodic form) and trigger m; a small margin
        means a small error in the model (or in a learner's Q) can flip the choice."""
        aug, K = self.aug, self.aug.choice_after
        mdp = aug.mdp
        v = self.solution.values
        q = mdp.q_values(v[t + 1] if v.ndim == 2 else v)
        names = mdp.action_names
        out = {}
        for s, st in enumerate(self.model.states):
            per_k = {}
            for k in range(K):
                x = aug.state(s, k, m)
                rows = np.arange(mdp.row_start[x], mdp.row_start[x + 1])
                order = rows[np.argsort(-q[rows], kind="stable")]
                best, second = order[0], order[1] if order.size > 1 else order[0]
                per_k[str(k)] = {"best": names[mdp.row_action[best]],
                                 "runner_up": names[mdp.row_action[second]],
                                 "margin": float(q[best] - q[second])}
            out[st.name] = per_k
        return out

    def reachable(self) -> dict[str, list[int]]:
        """Per PwD state, the k < choice_after with which the session can be in it."""
        aug, K = self.aug, self.aug.choice_after
        seen = aug.mdp.labels["reachable"]
        out = {}
        for s, st in enumerate(self.model.states):
            out[st.name] = [k for k in range(K)
                            if seen[(aug.pwd == s) & (aug.k == k)].any()]
        return out

    def decision_k(self) -> dict[str, int]:
        """Per PwD state, the first k with which a session decides there (0 where it never
        does): where its action in a table stands for the state."""
        return {state: ks[0] if ks else 0 for state, ks in self.reachable().items()}

    def changes(self) -> dict[str, dict[str, list[dict]]]:
        """Episodic form: per state and k (m = 1), the rounds at which the optimal action
        changes, ``[{"round": t, "action": a}, ...]``, and the triggers m where the first-round
        action differs from m = 1 (``"triggers"``)."""
        if self.aug.form != "episodic":
            return {}
        aug, K = self.aug, self.aug.choice_after
        names = np.asarray(aug.mdp.action_names)
        acts = aug.mdp.row_action[self.solution.policy]           # (T, n)
        out = {}
        for s, st in enumerate(self.model.states):
            per_k = {}
            for k in range(K):
                seq = acts[:, aug.state(s, k, 1)]
                switch = np.flatnonzero(seq[1:] != seq[:-1]) + 1
                triggers = [m for m in range(2, self.model.episode.max_triggers + 1)
                            if acts[0, aug.state(s, k, m)] != seq[0]]
                per_k[str(k)] = {"rounds": [{"round": int(t), "action": str(names[seq[t]])}
                                            for t in switch],
                                 "triggers": triggers}
            out[st.name] = per_k
        return out


def solve_exact(model: PwdModel, reward_set: str | None = None, form: str = "episodic",
                method: str | None = None, tol: float = 1e-10) -> ExactResult:
    """Compile and solve exactly; evaluate the optimal strategy; bound P(stop)."""
    method = METHODS[form][0] if method is None else method
    if method not in METHODS[form]:
        raise ValueError(f"method {method!r} does not apply to the {form} form "
                         f"(use one of {', '.join(METHODS[form])})")
    aug = compile_model(model, reward_set, form)
    cross = None
    if form == "episodic":
        solution = backward_induction(aug.mdp, aug.horizon)
        if method == "lp":
            cross = _episodic_lp(aug, solution)
    else:
        solution = {"policy-iteration": policy_iteration, "lp": linear_program,
                    "value-iteration": lambda mdp: value_iteration(mdp, tol=tol)}[method](aug.mdp)
    return ExactResult(aug, solution, evaluate(aug, solution.policy), stop_bounds(aug), cross)


def _episodic_lp(aug: AugmentedMDP, bi: Solution) -> dict:
    """The LP on the unrolled episodic MDP, compared state by state with backward induction."""
    unrolled = aug.unroll()
    lp = linear_program(unrolled)
    t_of, x_of = np.nonzero(aug.layers[:aug.horizon]
                            & ~(aug.mdp.labels["stopped"] | aug.mdp.labels["ended"]))
    diff = float(np.max(np.abs(lp.values[:t_of.size] - bi.values[t_of, x_of])))
    return {"method": "lp", "value": float(lp.values[unrolled.initial]),
            "unrolled_states": unrolled.n_states, "max_abs_diff_vs_backward_induction": diff,
            **lp.summary()}
