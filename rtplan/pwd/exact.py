"""The exact answer for one model, reward set and form: what ``rtplan solve --exact`` reports.

It composes the pieces: compile, solve, evaluate the optimal strategy exactly, bound the
probability of stopping over all strategies, and read the strategy per PwD state and k.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ..mdp import (
    LP_VALUE_TOLERANCE,
    Solution,
    backward_induction,
    linear_program,
    policy_iteration,
    value_iteration,
)
from ..mdp.errors import ModelError, OptionError, check_float
from ..model import PwdModel
from .evaluate import Evaluation, StopBounds, evaluate, stop_bounds
from .forms import CompiledModel, EpisodicModel, compile_model

# the methods of each form, its default first
METHODS = {"episodic": ("backward-induction", "lp"),
           "stationary": ("policy-iteration", "value-iteration", "lp")}
# the methods that take a precision (the proven bound on ||v - V*|| they must reach), with
# its default; the others are exact up to rounding (backward induction) or stop when no state
# can improve (policy iteration), and a precision would mean nothing to them
PRECISION = {"value-iteration": 1e-10, "lp": LP_VALUE_TOLERANCE}


@dataclass(frozen=True, eq=False)
class ExactResult:
    """The optimum of one model, reward set and form, evaluated exactly.

    Attributes
    ----------
    aug : CompiledModel
    solution : Solution
        The solver's answer (backward induction for the episodic form).
    evaluation : Evaluation
        Exact evaluation of its strategy.
    bounds : StopBounds
        P_min / P_max of stopping over all strategies.
    cross_check : dict or None
        The episodic LP's numbers beside the optimum (``method="lp"`` on the episodic form).
    """

    aug: CompiledModel
    solution: Solution
    evaluation: Evaluation
    bounds: StopBounds
    cross_check: dict | None = None      # the episodic LP: its numbers beside the optimum

    @property
    def model(self) -> PwdModel:
        """The model solved."""
        return self.aug.model

    @property
    def value(self) -> float:
        """The solver's optimal value at the start (what its method, residual and bound
        describe); the evaluation of its strategy agrees to rounding."""
        v = self.solution.values
        return float((v[0] if v.ndim == 2 else v)[self.aug.mdp.initial])

    def kernel_rows(self, t: int = 0) -> np.ndarray:
        """The optimal row of every state in a round.

        Parameters
        ----------
        t : int
            The round (episodic form); the stationary form has one strategy for all.

        Returns
        -------
        ndarray of int, shape (n_states,)
            The kernel row the optimum takes in each augmented state.
        """
        p = self.solution.policy
        return p[t] if p.ndim == 2 else p

    def action_at(self, pwd: int, k: int, m: int = 1, t: int = 0) -> str:
        """The optimal action's name in one augmented state.

        Parameters
        ----------
        pwd : int
            The PwD state's index.
        k : int
            The run of bad moments.
        m : int
            The trigger (1 is the first).
        t : int
            The round (episodic form).

        Returns
        -------
        str
        """
        row = self.kernel_rows(t)[self.aug.state(pwd, k, m)]
        return self.aug.mdp.action_names[self.aug.mdp.row_action[row]]

    def strategy(self) -> dict[str, dict[int, str]]:
        """The first-round actions of the optimum (trigger 1).

        Returns
        -------
        dict of str to dict of int to str
            ``strategy()[state][k]``: the action, for every PwD state name and k < choice_after.
        """
        K = self.aug.choice_after
        return {st.name: {k: self.action_at(s, k) for k in range(K)}
                for s, st in enumerate(self.model.states)}

    def offers(self) -> dict[str, str] | None:
        """The optimal offers, where the robot chooses the trigger kind it offers with the choice.

        Returns
        -------
        dict of str to str, or None
            Per PwD state, the offer when the choice falls due there in the first round, trigger
            1; None where the robot does not choose.
        """
        if len(self.model.offers) == 1:
            return None
        K = self.aug.choice_after
        return {st.name: self.action_at(s, K) for s, st in enumerate(self.model.states)}

    def first_kind(self) -> str | None:
        """The kind the optimum opens with, where the robot chooses the first trigger's kind.

        Returns
        -------
        str or None
            The kind (its first prompt is the strategy's in that kind's initial state); None
            where the robot does not choose it.
        """
        opening = self.aug.opening
        if opening is None or opening.drawn or self.model.kinds is None:
            return None
        row = self.kernel_rows(0)[opening.state]
        i = self.aug.mdp.row_action[row] - opening.first_action
        return self.model.kinds.names[opening.kind_chosen()[i]]

    def first_round(self) -> dict[str, str]:
        """Per PwD state, the optimal first-round action at the k a session decides there with.

        Returns
        -------
        dict of str to str
            What stands for each state in a table of strategies (:meth:`decision_k`).
        """
        at_k, table = self.decision_k(), self.strategy()
        return {state: table[state][at_k[state]] for state in table}

    def margins(self, t: int = 0, m: int = 1) -> dict[str, dict[int, dict]]:
        """The decision margins of the optimum.

        A small margin means a small error in the model (or in a learner's Q) can flip the
        choice.

        Parameters
        ----------
        t : int
            The round (episodic form).
        m : int
            The trigger.

        Returns
        -------
        dict of str to dict of int to dict
            Per PwD state and k: ``{"best", "runner_up", "margin"}``, the best action, the
            runner-up and ``Q*(best) - Q*(runner-up)``.
        """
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
                per_k[k] = {"best": names[mdp.row_action[best]],
                                 "runner_up": names[mdp.row_action[second]],
                                 "margin": float(q[best] - q[second])}
            out[st.name] = per_k
        return out

    def reachable(self) -> dict[str, list[int]]:
        """Per PwD state, the runs of bad moments with which a session can be in it.

        Returns
        -------
        dict of str to list of int
            The k < choice_after, per state name.
        """
        aug, K = self.aug, self.aug.choice_after
        seen = aug.mdp.labels["reachable"]
        out = {}
        for s, st in enumerate(self.model.states):
            out[st.name] = [k for k in range(K)
                            if seen[(aug.pwd == s) & (aug.k == k)].any()]
        return out

    def decision_k(self) -> dict[str, int]:
        """Per PwD state, the first k with which a session decides there.

        Returns
        -------
        dict of str to int
            The k (0 where no session decides there): where its action in a table stands for
            the state.
        """
        return {st.name: int(k) for st, k in zip(self.model.states, self.aug.decision_k,
                                                  strict=True)}

    def changes(self) -> dict[str, dict[int, dict[str, Any]]]:
        """Where the episodic optimum changes its action during a session.

        Returns
        -------
        dict of str to dict of int to dict
            Per state and k (trigger 1): ``"rounds"``, the rounds at which the optimal action
            changes (``[{"round": t, "action": a}, ...]``), and ``"triggers"``, the triggers m
            where the first-round action differs from m = 1. Empty for the stationary form.
        """
        aug = self.aug
        if not isinstance(aug, EpisodicModel):
            return {}
        K = aug.choice_after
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
                per_k[k] = {"rounds": [{"round": int(t), "action": str(names[seq[t]])}
                                            for t in switch],
                                 "triggers": triggers}
            out[st.name] = per_k
        return out


def solve_exact(model: PwdModel, reward_set: str | None = None, form: str = "episodic",
                method: str | None = None, precision: float | None = None,
                progress=None) -> ExactResult:
    """Compile and solve exactly; evaluate the optimal strategy; bound P(stop).

    Parameters
    ----------
    model : PwdModel
    reward_set : str, optional
        Default: the model's.
    form : {"episodic", "stationary"}
    method : str, optional
        One of ``METHODS[form]`` (default its first). On the episodic form the strategy is
        always backward induction's; ``lp`` adds the LP on the unrolled MDP as a cross-check.
    precision : float, optional
        The proven bound on ``||v - V*||_inf`` that value iteration and the LP must reach
        (default :data:`PRECISION` of the method); the other methods take none.
    progress : callable, optional
        Called as the solver goes (for a progress bar); None for none.

    Returns
    -------
    ExactResult

    Raises
    ------
    ModelError
        For an unknown form, method or reward set, a precision that is not a positive finite
        number or is given to a method that takes none, or a method that needs gamma < 1 on
        an undiscounted model.
    """
    if form not in METHODS:
        raise OptionError("form", form, f"is not a form (use {' or '.join(METHODS)})")
    method = check_method(model, form, method)
    precision = check_precision(method, precision)
    return solve_compiled(compile_model(model, reward_set, form), method, precision, progress)


def check_precision(method: str, precision: float | None) -> float | None:
    """The precision ``method`` works to: ``precision`` checked, or the method's default;
    None for a method that takes none (an :class:`OptionError` if one was given)."""
    if method not in PRECISION:
        if precision is not None:
            raise OptionError("precision", precision, f"applies to {' and '.join(PRECISION)} "
                              f"only; {method} is exact up to rounding")
        return None
    if precision is None:
        return PRECISION[method]
    return check_float("precision", precision, 0.0, 0.5, low_open=True)


def check_method(model: PwdModel, form: str, method: str | None) -> str:
    """The method to use on ``form`` (the default if None), checked to apply to it and to the
    model's discount."""
    method = METHODS[form][0] if method is None else method
    if method not in METHODS[form]:
        raise OptionError("method", method, f"does not apply to the {form} form (use "
                          f"{', '.join(METHODS[form])})")
    if model.episode.gamma >= 1.0 and (form == "stationary" or method == "lp"):
        needs = "the stationary form" if form == "stationary" else "the LP"
        raise ModelError(model.source, "episode.gamma", f"{needs} needs gamma < 1")
    return method


def solve_compiled(aug: CompiledModel, method: str | None = None,
                   precision: float | None = None, progress=None) -> ExactResult:
    """:func:`solve_exact` on a model already compiled (its form is its type). ``progress``,
    if given, is called with 1 per backward-induction round (3 x horizon in all: the optimum
    and the two P(stop) bounds)."""
    method = check_method(aug.model, aug.form, method)
    precision = check_precision(method, precision)
    cross = None
    if isinstance(aug, EpisodicModel):
        solution = backward_induction(aug.mdp, aug.horizon, progress=progress)
        if method == "lp":
            assert precision is not None
            cross = _episodic_lp(aug, solution, precision)
    elif method == "policy-iteration":
        solution = policy_iteration(aug.mdp)
    else:
        assert precision is not None
        solver = value_iteration if method == "value-iteration" else linear_program
        solution = solver(aug.mdp, precision)
    return ExactResult(aug=aug, solution=solution, evaluation=evaluate(aug, solution.policy),
                       bounds=stop_bounds(aug, progress), cross_check=cross)


def _episodic_lp(aug: EpisodicModel, bi: Solution, precision: float) -> dict:
    """The LP on the unrolled episodic MDP (its greedy strategy evaluated exactly), compared
    state by state with backward induction."""
    unrolled = aug.unroll()
    lp = linear_program(unrolled, precision)
    t_of, x_of = np.nonzero(aug.live)
    diff = float(np.max(np.abs(lp.values[:t_of.size] - bi.values[t_of, x_of])))
    return {"method": "lp", "value": float(lp.values[unrolled.initial]),
            "unrolled_states": unrolled.n_states, "max_abs_diff_vs_backward_induction": diff,
            **lp.summary()}
