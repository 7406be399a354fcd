"""``solve --exact --constraint``: the best strategy of a PwD model (episodic form) whose
expected cost stays within a bound, exactly (:mod:`rtplan.mdp.constrained`).

A constraint is a property with a bound from above:

* ``P<=b [F φ]`` where φ holds only in absorbing states (``"stopped"``, ``"ended"``, or
  both): the probability that the session ends that way;
* ``R{"x"}<=b [C<=k]`` with k at least the session length: the expected total of a reward
  structure over the session (:mod:`rtplan.pwd.structures`: ``bad`` moments, ``rounds``, the
  good-moment count, a reward set or one of its components).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NoReturn

import numpy as np

from ..mdp.constrained import ConstrainedResult, lagrangian
from ..mdp.errors import OptionError, PropertyError
from ..mdp.props.ast import Const, Cumulative, Query, Until
from ..model import PwdModel
from ..pwd.forms import EpisodicModel, compile_episodic
from ..pwd.structures import structure, structure_names


@dataclass(frozen=True, eq=False)
class Constrained:
    """The constrained optimum of a model under one constraint."""

    aug: EpisodicModel
    constraint: Query
    result: ConstrainedResult


def constraint_cost(aug: EpisodicModel, query: Query, option: str = "constraint",
                    bounded: bool = True) -> np.ndarray:
    """The per-round cost (per kernel row) whose sum over the session is the quantity the
    query measures (with ``bounded``: a bound from above on it); raises an OptionError,
    naming ``option``, for a query of another form."""
    def refuse(fault: str) -> NoReturn:
        raise OptionError(option, query.text, f"column {query.column}: {fault}")

    if bounded and (query.comparison not in ("<", "<=") or query.threshold is None):
        refuse("a constraint is a bound from above (P<=b [...] or R{...}<=b [...])")
    mdp = aug.mdp
    if query.kind == "P":
        path = query.path
        if not isinstance(path, Until) or path.left != Const(True) or path.bound is not None:
            refuse("a probability constraint is P<=b [F φ]")
        from ..mdp.explicit import ExplicitModel
        from ..mdp.props.check import states
        target = states(ExplicitModel(mdp=mdp), path.right, query)
        if not np.all(aug.terminal[target]):
            refuse("φ must hold only in absorbing states (stopped, ended); to bound how "
                   "often something happens, use R{\"bad\"}<=b [C<=T]")
        return mdp.expect(target.astype(float)) * ~target[mdp.row_state]
    objective = query.path
    if not isinstance(objective, Cumulative) or objective.bound < aug.horizon:
        refuse(f"a reward constraint is R{{\"x\"}}<=b [C<=k] with k >= {aug.horizon} "
               "(the whole session)")
    name = query.reward or aug.reward_set
    try:
        return structure(aug, name)
    except KeyError:
        refuse(f"no reward structure {name!r} (the model has "
               f"{', '.join(structure_names(aug.model))})")


def constrained_optimum(model: PwdModel, reward_set: str | None, text: str) -> Constrained:
    r"""The best strategy under a bound: :math:`\max_\pi V_R(\pi)` s.t. :math:`V_C(\pi) \le c`.

    Solved exactly on the episodic form by a Lagrangian search over backward inductions: the
    optimum is a deterministic strategy, or where the bound falls between two, their mixture
    at the start of a session.

    Parameters
    ----------
    model : PwdModel
    reward_set : str or None
        The reward set :math:`V_R` is the discounted value of (default: the model's).
    text : str
        The bound, a PRISM-style property with a threshold: ``'P<=0.35 [F "stopped"]'``, or a
        session total such as ``'R{"bad"}<=5 [C<=50]'``.

    Returns
    -------
    Constrained
        The compiled model, the parsed bound and the solver's result (feasible or not, the
        value, the cost, the strategies and their weights).

    Raises
    ------
    OptionError
        For a bound that does not parse or cannot constrain a strategy.
    """
    from ..mdp.props.parse import parse_property
    try:
        query = parse_property(text)
    except PropertyError as exc:
        raise OptionError("constraint", text, f"column {exc.column}: {exc.reason}") from None
    aug = compile_episodic(model, reward_set)
    cost = constraint_cost(aug, query)
    assert query.threshold is not None
    from ..pwd.batch import scalarised_solver
    best = scalarised_solver(aug, aug.mdp.reward, cost, aug.mdp.gamma)
    result = lagrangian(aug.finite, aug.mdp.reward, cost, query.threshold, best=best)
    return Constrained(aug=aug, constraint=query, result=result)


def where_they_differ(aug: EpisodicModel, strategies: tuple, weights: tuple) -> list[dict]:
    """Where the two strategies of a mixed optimum choose different actions, in the states a
    session under either reaches: per (round, state) their actions and the chance that a
    session of the mixture is there, likeliest first."""
    mdp, K = aug.mdp, aug.choice_after
    first, second = (st.rows for st in strategies)
    d_first = aug.finite.distributions(first)[:aug.horizon]
    d_second = aug.finite.distributions(second)[:aug.horizon]
    deciding = (aug.pwd >= 0) & (aug.k < K)
    apart = ((mdp.row_action[first] != mdp.row_action[second]) & deciding
             & ((d_first > 0) | (d_second > 0)))
    t, x = np.nonzero(apart)
    p = weights[0] * d_first[t, x] + weights[1] * d_second[t, x]
    order = np.lexsort((x, t, -p))
    names, pwd_names = mdp.action_names, aug.model.state_names
    return [{"round": int(t[i]), "state": pwd_names[aug.pwd[x[i]]], "k": int(aug.k[x[i]]),
             "trigger": int(aug.m[x[i]]), "A": names[mdp.row_action[first[t[i], x[i]]]],
             "B": names[mdp.row_action[second[t[i], x[i]]]], "probability": float(p[i])}
            for i in order]
