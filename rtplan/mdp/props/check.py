"""Checking a parsed property (:mod:`.parse`) on an explicit model, exactly.

The methods, and why each answer is exact:

* **bounded** ``F<=k``, ``U<=k``, ``G<=k``, ``X``, ``C<=k``: backward induction over k steps,
  ``x_k = [target]``, ``x_t = [target] + [maybe] opt_r P_r x_{t+1}``; exact up to rounding. Its
  time-dependent strategy (``policy[t, state]``, the row to take with t steps done) comes with
  it.
* **unbounded, on a model whose only cycles are absorbing states** (the unrolled episodic
  form, any layered model): backward induction in one pass over the states, each after its
  successors (Kahn's order from the absorbing states), which decides every unbounded path
  formula, ``R [F φ]`` and ``Cdiscount`` (an infinite reward spreads along positive entries).
* **unbounded reachability on any other MDP**: graph pre-computation (prob0/prob1), value
  iteration for a candidate strategy, then that strategy evaluated exactly (a sparse LU solve
  on its Markov chain) and improved by Howard's rule until no state can do better. The final
  value is attained by the strategy, and it is a fixpoint of the Bellman operator on the
  states left undecided by the graph; there the fixpoint is unique (Baier & Katoen,
  Thm. 10.100 and Sec. 10.6.1), so it is the optimum. ``residual`` is the
  fixpoint's ``||T v - v||_inf``.
* **discounted** ``Cdiscount=g``: policy iteration with exact solves.
* **reward until a target** ``R [F φ]``: infinite where φ may be missed with positive
  probability (for ``max``: under some strategy, which the strategy returned follows there,
  :func:`rtplan.mdp.graph.missing`; ``min``: under every one; from the graph), as Storm
  reports it; elsewhere backward induction on acyclic models, a linear solve on a
  DTMC or under a strategy, and policy iteration with exact solves on other MDPs (``Rmin``
  there with the end components of reward 0 collapsed: :mod:`.endcomp`).
* **instantaneous** ``R [I=k]``: backward induction from the state rewards, k steps.
* **total** ``R [C]`` and **long-run** ``S``/``LRA``/``R [S]``: end components
  (:mod:`.endcomp`).
* **nested** bounds are checked first, in every state (:func:`nested_states`), and read as
  the states where they hold; ``filter`` is :mod:`.filters`.

A model with several choices in a state needs ``Pmax``/``Pmin`` (or a strategy) for ``P=?``,
as in Storm; on a DTMC ``P=?`` is the probability.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import TYPE_CHECKING, NoReturn

import numpy as np

from ..core import MDP
from ..errors import PropertyError
from ..explicit import ExplicitModel
from ..graph import attractor, depth, missing, prob1e, stays, successors_first
from ..horizon import FiniteHorizon
from ..reach import (
    PRECISION,
    Reachability,
    absorbing_at,
    exact_here,
    reach_probability,
    verified_auto,
)
from ..results import Answer
from ..solve import policy_iteration
from . import finite
from .ast import (
    And,
    Bounded,
    Const,
    Cumulative,
    Discounted,
    Globally,
    Instantaneous,
    Label,
    LongRun,
    Next,
    Not,
    Or,
    Query,
    ReachReward,
    State,
    Total,
    Until,
)

if TYPE_CHECKING:
    from .endcomp import Solved


@dataclass(frozen=True, eq=False)
class CheckResult(Answer):
    """One property's answer, and how exact it is (the fields of :class:`~..results.Answer`:
    ``bound`` the proven bound on the error of ``value``, 0 for backward induction and
    linear solves, which are exact up to rounding; an iteration's proven half-width at the
    initial state).

    Attributes
    ----------
    query : Query
    value : float
        At the initial state (a probability or an expected reward; may be inf).
    holds : bool or None
        For a bound (``P<=0.3 [...]``): whether the initial state satisfies it.
    values : ndarray
        In every state.
    lower, upper : float
        ``value -+ bound``: the interval the answer is proven to lie in.
    policy : ndarray or None
        The strategy that attains the value: rows per state, or per (step, state) for
        bounded properties (``policy[t]``: with t steps done; int32 where the rows fit, as
        that table is steps x states). None for a DTMC or under a given strategy.
    half : ndarray or float
        The proven half-width of ``values`` in every state (one number: the same in all).
    """

    query: Query
    value: float
    holds: bool | None
    values: np.ndarray
    policy: np.ndarray | None
    lower: float
    upper: float
    half: np.ndarray | float = 0.0


@dataclass(frozen=True, eq=False)
class _Found(Answer):
    """An answer in every state, before it is read at the initial state: the values, the
    strategy that attains them and the proven half-width in each state (``half``)."""

    values: np.ndarray
    policy: np.ndarray | None
    half: np.ndarray | float = 0.0


@dataclass(frozen=True)
class Numerics:
    """How unbounded properties on a cyclic MDP are computed (:func:`reach_probability`,
    :func:`verified_auto`): ``method`` ``auto``, ``exact``, ``optimistic`` or
    ``interval`` (for rewards, the same as ``optimistic``), the iterations' ``precision``
    (the bound they stop at), and the ``memory`` a step-by-step strategy may take (bytes;
    None: no limit)."""

    method: str = "auto"
    precision: float = PRECISION
    memory: int | None = None


def _fail(query: Query, column: int, fault: str) -> NoReturn:
    raise PropertyError(query.text, column, fault)


Nested = dict[Bounded, np.ndarray]     # a nested query's states, found before the query's


def states(model: ExplicitModel, formula: State, query: Query,
           nested: Nested | None = None) -> np.ndarray:
    """The states that satisfy a state formula (a nested query's from ``nested``, as
    :func:`nested_states` finds them)."""
    n = model.mdp.n_states
    if isinstance(formula, Bounded):
        if nested is None or formula not in nested:
            raise ValueError(f"the nested query {formula.query.text!r} was not checked first")
        return nested[formula]
    if isinstance(formula, Const):
        return np.full(n, formula.value)
    if isinstance(formula, Label):
        if formula.name == "init":
            out = np.zeros(n, dtype=bool)
            out[model.mdp.initial] = True
            return out
        if formula.name not in model.mdp.labels:
            names = sorted({*model.mdp.labels, "init"})
            _fail(query, formula.column, f"no label {formula.name!r} (the model has "
                  f"{', '.join(names)})")
        return np.asarray(model.mdp.labels[formula.name])
    if isinstance(formula, Not):
        return ~states(model, formula.operand, query, nested)
    if isinstance(formula, And):
        return states(model, formula.left, query, nested) & \
            states(model, formula.right, query, nested)
    if isinstance(formula, Or):
        return states(model, formula.left, query, nested) | \
            states(model, formula.right, query, nested)
    raise TypeError(formula)                    # pragma: no cover


def bounded_in(formula) -> list[Bounded]:
    """The nested queries of a formula (not those inside them), in the order written."""
    if isinstance(formula, Bounded):
        return [formula]
    return [b for child in ("operand", "left", "right", "target")
            if hasattr(formula, child) for b in bounded_in(getattr(formula, child))]


def nested_states(model: ExplicitModel, formula, strategy: np.ndarray | None = None,
                  numerics: Numerics | None = None) -> Nested:
    """Each nested query of ``formula`` checked in every state (under ``strategy`` where
    one is given), and the states where its bound holds."""
    out: Nested = {}
    for b in bounded_in(formula):
        if b not in out:
            found = check(model, b.query, strategy, numerics or Numerics())
            out[b] = holds_everywhere(b.query, found.values)
    return out


def holds_everywhere(query: Query, values: np.ndarray) -> np.ndarray:
    """Where ``values`` meet the bound of ``query``."""
    t, comparison = query.threshold, query.comparison
    assert t is not None and comparison is not None
    return {"<": values < t, "<=": values <= t, ">": values > t,
            ">=": values >= t}[comparison]


def direction(query: Query) -> str | None:
    """``max``/``min`` as written, or as a bound implies it (as in PRISM and Storm: a bound
    from above must hold under every strategy, so it is checked on the maximum, and a bound
    from below on the minimum)."""
    if query.direction is not None or query.comparison is None:
        return query.direction
    return "max" if query.comparison in ("<", "<=") else "min"


def holds(query: Query, value: float) -> bool | None:
    """For a bound (``P<=0.3 [...]``), whether ``value`` meets it; None for ``=?``."""
    if query.comparison is None or query.threshold is None:
        return None
    return {"<": value < query.threshold, "<=": value <= query.threshold,
            ">": value > query.threshold, ">=": value >= query.threshold}[query.comparison]


def validate(model: ExplicitModel, query: Query, strategy: np.ndarray | None = None) -> None:
    """Every fault :func:`check` would find in ``query`` on ``model``, found now, without
    computing: unknown labels and reward structures, a missing min/max."""
    def walk(formula):
        if isinstance(formula, Label):
            states(model, formula, query)
        if isinstance(formula, Bounded):
            validate(model, formula.query, strategy)
        for child in ("operand", "left", "right", "target"):
            if hasattr(formula, child):
                walk(getattr(formula, child))
    walk(query.path)
    if query.kind == "R":
        name = _structure(model, query)
        if isinstance(query.path, Instantaneous) and model.rewards[name].state is None:
            _fail(query, query.column, f"reward structure {name!r} has no state rewards: an "
                  "instantaneous reward (I=k) is the reward of the state after k steps, as "
                  "in Storm")
    mdp = model.mdp
    if strategy is None and direction(query) is None and np.any(np.diff(mdp.row_start) > 1):
        how = "LRAmax=?/LRAmin=? (Smax/Smin)" if query.kind == "S" else \
            "Pmax=?/Pmin=? (Rmax/Rmin)"
        _fail(query, query.column, f"the model has choices: write {how}, or check it under "
              "a strategy")


def check(model: ExplicitModel, query: Query, strategy: np.ndarray | None = None,
          numerics: Numerics = Numerics()) -> CheckResult:
    """The answer to ``query`` on ``model``, optimising over all strategies (``Pmax``,
    ``Rmin``, ...) or under ``strategy``: a row per state (int, shape (n_states,)), or a
    weight per row (float, shape (n_rows,), summing to 1 in each state: a randomised one).
    ``numerics`` chooses the method of unbounded reachability on cyclic models."""
    validate(model, query, strategy)
    nested = nested_states(model, query.path, strategy, numerics)
    mdp, mix = _under(model.mdp, strategy)
    choices = bool(np.any(np.diff(mdp.row_start) > 1))
    maximise = direction(query) != "min"
    if query.kind == "P":
        found = _probability(model, mdp, query, maximise, numerics, nested)
    elif query.kind == "S":
        formula = query.path
        assert isinstance(formula, (Label, Const, Not, And, Or, Bounded))
        inside = states(model, formula, query, nested).astype(float)
        found = _long_run(mdp, inside[mdp.row_state], maximise, numerics)
    else:
        found = _reward(model, mdp, mix, query, maximise, numerics, nested)
    value = float(found.values[mdp.initial])
    at_initial = float(np.broadcast_to(found.half, found.values.shape)[mdp.initial])
    return CheckResult(query=query, value=value, holds=holds(query, value),
                       values=found.values, policy=found.policy if choices else None,
                       lower=value - at_initial, upper=value + at_initial,
                       method=found.method, algorithm=found.algorithm,
                       iterations=found.iterations, converged=found.converged,
                       stopping_rule=found.stopping_rule, residual=found.residual,
                       bound=at_initial, tried=found.tried, half=found.half)


# -- probabilities -----------------------------------------------------------------------------

def _probability(model, mdp: MDP, query: Query, maximise: bool, numerics: Numerics,
                 nested: Nested):
    path = query.path
    if isinstance(path, Globally):
        # G φ = not F not φ: its optimum is one minus the opposite optimum of F not φ
        reach = Until(Const(True), Not(path.operand), path.bound)
        found = _until(model, mdp, reach, query, not maximise, numerics, nested)
        return dataclasses.replace(found, values=1.0 - found.values)
    if isinstance(path, Next):
        values, policy = finite.next_step(FiniteHorizon(mdp, 1),
                                          states(model, path.operand, query, nested), maximise)
        return _Found(values=values, policy=policy[0], method="one step (exact)",
                      algorithm="one-step", iterations=1)
    if not isinstance(path, Until):                 # pragma: no cover - the grammar's
        raise TypeError(path)
    return _until(model, mdp, path, query, maximise, numerics, nested)


def _until(model, mdp: MDP, path: Until, query: Query, maximise: bool, numerics: Numerics,
           nested: Nested):
    target = states(model, path.right, query, nested)
    avoid = ~states(model, path.left, query, nested) & ~target
    bound = path.bound
    reduced = None
    if bound is None or bound >= mdp.n_states:
        # with target and avoid made absorbing, a model whose only cycles are then absorbing
        # states is decided within its depth (always < n_states): a longer bound says no more.
        # No search or iteration reads a target's rows (its value is 1), so only avoid
        # states need a copy of the model
        stop = target | avoid
        reduced, old_row = absorbing_at(mdp, stop) if avoid.any() else (mdp, None)
        order = successors_first(reduced, stop)
        if order is not None:
            values, rows = _one_pass(mdp, order, mdp.absorbing_states | stop, target.astype(float),
                                     np.zeros(mdp.n_rows), 1.0, maximise)
            return _Found(values=values, policy=rows, algorithm="backward-induction",
                          iterations=1, method=_ONE_PASS + (
                              "; the bound exceeds its depth" if bound is not None else "")
                          + ")")
    if bound is not None:
        _steps_fit(mdp, bound, query, numerics.memory)
        values, policy = finite.until(FiniteHorizon(mdp, bound), target, avoid, maximise)
        return _Found(values=values, policy=policy, method="backward induction",
                      algorithm="backward-induction", iterations=bound)
    assert reduced is not None
    return _unbounded_reach(mdp, reduced, old_row, target, maximise, numerics)


def _steps(k: int) -> str:
    return f"{k} step" if k == 1 else f"{k} steps"


def _steps_fit(mdp: MDP, steps: int, query: Query, memory: int | None) -> None:
    """Refuse a step bound whose step-by-step values and strategy would not fit in ``memory``
    bytes (a float and a row, :func:`finite.row_dtype`, per step and state)."""
    need = (8 + np.dtype(finite.row_dtype(mdp)).itemsize) * (steps + 1) * mdp.n_states
    have = memory
    if have is not None and need > have:
        _fail(query, query.column, f"a bound of {steps} steps needs about "
              f"{need / 2**30:.1f} GiB for a strategy that depends on the step, on "
              f"{mdp.n_states} states; this machine has {have / 2**30:.1f} GiB available")


def _unbounded_reach(mdp: MDP, reduced: MDP, old_row: np.ndarray | None, target,
                     maximise: bool, numerics: Numerics):
    """Unbounded reachability of ``target`` on ``reduced``: ``mdp`` itself, or (``old_row``
    its rows in ``mdp``) the model with the avoid states made absorbing
    (:func:`rtplan.mdp.reach.absorbing_at`)."""
    found = reach_probability(reduced, target, maximise, numerics.method, numerics.precision)
    if old_row is None:
        return _from_reach(found, found.rows)
    # a made-up self-loop stands for the state's first row
    rows = np.where(old_row[found.rows] >= 0, old_row[found.rows], mdp.row_start[:-1])
    return _from_reach(found, rows)


def _from_reach(found: Reachability, rows: np.ndarray, note: str = "") -> _Found:
    """A :class:`Reachability` (or :func:`verified_auto`'s answer) as an answer of the
    checker, with the strategy ``rows``."""
    return _Found(values=found.values, policy=rows, half=0.5 * (found.upper - found.lower),
                  method=found.method + note, algorithm=found.algorithm,
                  iterations=found.iterations, converged=found.converged,
                  stopping_rule=found.stopping_rule, residual=found.residual,
                  bound=found.bound, tried=found.tried)


# -- rewards -----------------------------------------------------------------------------------

def _under(mdp: MDP, strategy):
    """The MDP a strategy leaves (its Markov chain; the MDP itself without one), and how a
    per-row measure of the original becomes one of it."""
    if strategy is None:
        return mdp, lambda per_row: per_row
    strategy = np.asarray(strategy)
    if strategy.dtype.kind == "f":
        return mdp.mixture(strategy), lambda per_row: np.bincount(
            mdp.row_state, weights=strategy * per_row, minlength=mdp.n_states)
    return mdp.chain(strategy), lambda per_row: per_row[strategy]


def _structure(model: ExplicitModel, query: Query) -> str:
    """The reward structure a query names, or the default one."""
    name = query.reward if query.reward is not None else model.default_reward()
    if name is None:
        _fail(query, query.column, "name the reward structure (R{\"name\"}): the model has "
              f"{', '.join(repr(n) for n in model.rewards) or 'none'}")
    if name not in model.rewards:
        _fail(query, query.column, f"no reward structure {name!r} (the model has "
              f"{', '.join(repr(n) for n in model.rewards) or 'none'})")
    return name


def _reward(model: ExplicitModel, mdp: MDP, mix, query: Query, maximise: bool,
            numerics: Numerics, nested: Nested):
    structure = model.rewards[_structure(model, query)]
    reward = mix(structure.per_row(model.mdp))
    objective = query.path
    if isinstance(objective, Cumulative):
        return _cumulative(mdp, reward, objective.bound, query, maximise, numerics.memory)
    if isinstance(objective, Discounted):
        return _discounted(mdp, reward, objective.gamma, maximise, numerics)
    if isinstance(objective, Instantaneous):
        assert structure.state is not None        # validate saw to it
        return _instantaneous(mdp, structure.state, objective.step, query, maximise,
                              numerics.memory)
    if isinstance(objective, Total):
        return _total(mdp, reward, query, maximise, numerics)
    if isinstance(objective, LongRun):
        return _long_run(mdp, reward, maximise, numerics)
    if not isinstance(objective, ReachReward):       # pragma: no cover - the grammar's
        raise TypeError(objective)
    return _reach_reward(model, mdp, reward, objective, query, maximise, numerics, nested)


def _instantaneous(mdp: MDP, state_reward: np.ndarray, step: int, query: Query,
                   maximise: bool, memory: int | None):
    """``R [I=k]``: the expected state reward after k steps, by backward induction from
    ``V_k = r`` (exact up to rounding)."""
    _steps_fit(mdp, step, query, memory)
    values, policy = finite.total(FiniteHorizon(mdp, step), np.zeros(mdp.n_rows), 1.0,
                                  maximise, terminal=np.asarray(state_reward, dtype=float))
    return _Found(values=values, policy=policy, method="backward induction",
                  algorithm="backward-induction", iterations=step)


def _total(mdp: MDP, reward: np.ndarray, query: Query, maximise: bool, numerics: Numerics):
    """``R [C]``: the total reward, infinite where it diverges (rewards of one sign: the
    sum of rewards of both signs may have no value)."""
    from .endcomp import total_reward
    sign = 1.0
    if np.any(reward < 0):
        if np.any(reward > 0):
            _fail(query, query.column, "a total reward R [C] needs rewards of one sign (with "
                  "both, the sum over an infinite run may have no value)")
        sign, maximise = -1.0, not maximise
    found = total_reward(mdp, sign * reward, maximise, numerics.method, numerics.precision)
    how = ("infinite where a bottom component of positive reward is reachable; elsewhere "
           f"the reward until one of the {found.collapsed} of reward 0" if mdp.is_chain else
           f"infinite where an end component of positive reward is reached; the "
           f"{found.collapsed} of reward 0 collapsed, with a choice to stay" if maximise else
           "the least reward to reach an end component of reward 0")
    return _from_solved(found, f"total reward: {how}, then {found.method}", sign)


def _long_run(mdp: MDP, reward: np.ndarray, maximise: bool, numerics: Numerics):
    """The long-run average of the per-row ``reward``: ``S``/``LRA`` (:mod:`.endcomp`)."""
    from .endcomp import long_run
    found = long_run(mdp, reward, maximise, numerics.method, numerics.precision)
    if mdp.is_chain:
        return _from_solved(found, (f"the gain of each of the {found.collapsed} bottom "
                                    "components (its stationary distribution), then the "
                                    f"expected gain reached: {found.method}"))
    return _from_solved(found, (f"the gain of each of the {found.collapsed} maximal end "
                                "components (a stationary distribution, or a linear program "
                                f"proven by its span bound), then {found.method} to the best"))


def _from_solved(found: Solved, method: str, sign: float = 1.0) -> _Found:
    """An :class:`.endcomp.Solved` as an answer of the checker (values times ``sign``)."""
    half = found.half if found.half else found.residual
    return _Found(values=sign * found.values, policy=found.rows, method=method,
                  algorithm=found.algorithm, iterations=found.iterations,
                  converged=found.converged, stopping_rule=found.stopping_rule,
                  residual=found.residual, half=half, bound=half)


_ONE_PASS = ("backward induction in one pass, successors first (the model's only cycles "
             "are absorbing states")


def _one_pass(mdp: MDP, order: np.ndarray, fixed: np.ndarray, fixed_value: np.ndarray,
              reward: np.ndarray, gamma: float, maximise: bool) -> tuple[np.ndarray, np.ndarray]:
    """The values and a stationary strategy of a model whose only cycles are absorbing
    states (``order``: successors first; ``fixed``: the states whose value is given)."""
    from ..horizonloops import acyclic_pass
    return acyclic_pass(mdp.csr_arrays, np.asarray(order, dtype=np.int64),
                        np.asarray(fixed, dtype=bool), np.asarray(fixed_value, dtype=float),
                        np.asarray(reward, dtype=float), float(gamma), bool(maximise))


def _cumulative(mdp: MDP, reward: np.ndarray, bound: int, query: Query, maximise: bool,
                memory: int | None):
    """``R [C<=k]`` by backward induction. When k reaches past the depth d (which is below
    n_states), every path is absorbed by step d and then earns its absorbing state's best
    self-loop reward g per step, so d steps from the terminal value (k - d) g are exact."""
    steps = depth(mdp) if bound >= mdp.n_states else None
    terminal = np.zeros(mdp.n_states)
    method = "backward induction"
    if steps is not None:
        sink = mdp.absorbing_states
        g, _ = mdp.group_max(reward, minimise=not maximise)
        terminal = np.where(sink, (bound - steps) * g, 0.0)
        method += (f" over the model's depth ({_steps(steps)}, which the bound exceeds; then "
                   "each absorbing state's own reward per step)")
    else:
        steps = bound
    _steps_fit(mdp, steps, query, memory)
    values, policy = finite.total(FiniteHorizon(mdp, steps), reward, 1.0, maximise,
                                  terminal=terminal)
    return _Found(values=values, policy=policy, method=method,
                  algorithm="backward-induction", iterations=steps)


def _discounted(mdp: MDP, reward: np.ndarray, gamma: float, maximise: bool,
                numerics: Numerics):
    """``R [Cdiscount=g]``: on a model whose only cycles are absorbing states, backward
    induction over its depth d from the absorbing states' own values (g_s / (1 - gamma),
    g_s their best self-loop reward), which is exact; else policy iteration with exact
    solves, or value iteration proven from both sides (``numerics``)."""
    order = successors_first(mdp)
    if order is not None:
        g, _ = mdp.group_max(reward, minimise=not maximise)
        sink = mdp.absorbing_states
        values, rows = _one_pass(mdp, order, sink, np.where(sink, g / (1.0 - gamma), 0.0),
                                 reward, gamma, maximise)
        return _Found(values=values, policy=rows, algorithm="backward-induction",
                      iterations=1, method=_ONE_PASS + ")")
    if not exact_here(numerics.method, mdp.n_states):
        found = _verified(mdp, reward, gamma, np.arange(mdp.n_states),
                          np.ones(mdp.n_rows, dtype=bool), maximise, numerics)
        if found is not None:
            return found
    sign = 1.0 if maximise else -1.0
    scaled = MDP(row_start=mdp.row_start, row_action=mdp.row_action, indptr=mdp.indptr,
                 indices=mdp.indices, data=mdp.data, entry_reward=sign * reward[mdp.entry_row],
                 gamma=gamma, initial=mdp.initial, row_tolerance=mdp.row_tolerance)
    sol = policy_iteration(scaled)
    return _Found(values=sign * sol.values, policy=sol.policy,
                  method="policy iteration (exact solves)", algorithm="policy-iteration",
                  iterations=sol.iterations, converged=sol.converged,
                  stopping_rule=sol.stopping_rule, residual=sol.residual, half=sol.residual,
                  bound=sol.residual)


def _verified(mdp: MDP, reward, gamma: float, states_, allowed, maximise: bool,
              numerics: Numerics):
    """Value iteration proven from both sides; None where ``auto`` should solve exactly
    instead (:func:`rtplan.mdp.reach.verified_auto`)."""
    found = verified_auto(mdp, reward, gamma, states_, allowed, maximise, numerics.method,
                          numerics.precision)
    if found is None:
        return None
    return _from_reach(found, found.rows)


def _reach_reward(model, mdp: MDP, reward, objective: ReachReward, query: Query,
                  maximise: bool, numerics: Numerics, nested: Nested):
    target = states(model, objective.target, query, nested)
    reward = np.where(target[mdp.row_state], 0.0, reward)
    # the target as absorbing: no search below reads its rows
    order = successors_first(mdp, target)
    if order is not None:
        # infinite where a run may end outside the target: it spreads along the entries
        values, rows = _one_pass(mdp, order, mdp.absorbing_states | target,
                                 np.where(target, 0.0, np.inf), reward, 1.0, maximise)
        return _Found(values=values, policy=rows, algorithm="backward-induction",
                      iterations=1, method=_ONE_PASS + ")")
    # infinite where the target may be missed: under some strategy (max, which then
    # misses it) or all (min)
    if maximise:
        missed, miss_rows = missing(mdp, target)
        sure = ~missed | target
    else:
        sure = prob1e(mdp, target) | target
    if np.any(np.diff(mdp.row_start) > 1):
        found = _reach_reward_cyclic(mdp, reward, target, sure, query, maximise, numerics)
        if maximise:
            found = dataclasses.replace(found, policy=np.where(sure, found.policy, miss_rows))
        return found
    # a DTMC (one row per state)
    from scipy.sparse import identity
    from scipy.sparse.linalg import spsolve
    values = np.zeros(mdp.n_states)
    rest = np.flatnonzero(sure & ~target)
    found = None if exact_here(numerics.method, rest.size) else _verified(
        mdp, reward, 1.0, rest, np.ones(mdp.n_rows, dtype=bool), True, numerics)
    if found is not None:
        return dataclasses.replace(found, values=np.where(sure, found.values, np.inf))
    if rest.size:
        p = mdp.csr()[rest][:, rest].tocsc()
        values[rest] = np.atleast_1d(spsolve(identity(rest.size, format="csc") - p,
                                             reward[rest]))
    return _Found(values=np.where(sure, values, np.inf), policy=mdp.row_start[:-1].copy(),
                  method="linear solve", algorithm="linear-solve", iterations=1)


def _reach_reward_cyclic(mdp: MDP, reward, target, sure, query: Query, maximise: bool,
                         numerics: Numerics):
    """``R [F φ]`` on a cyclic MDP: policy iteration with exact solves over the rows that keep
    φ sure (:func:`.endcomp.ssp_iteration`). For max, every strategy there reaches φ almost
    surely (prob1A), so the fixpoint is unique. For min, the iteration starts from a strategy
    that reaches φ almost surely (an attractor of φ inside prob1E), with the end components
    of reward 0 outside φ collapsed first (:func:`.endcomp.min_reach_reward`): a strategy
    that stays out of φ then costs infinitely much, so Howard's rule keeps it reaching φ.
    A negative reward there could make a cycle worth less than reaching φ, and is refused."""
    from .endcomp import min_reach_reward, ssp_iteration, zero_components
    rest = np.flatnonzero(sure & ~target)
    allowed = sure[mdp.row_state] & stays(mdp, sure) & ~target[mdp.row_state]
    zero = None
    if not maximise:
        if np.any(reward[allowed] < 0):
            _fail(query, query.column, "Rmin until a target on a cyclic MDP needs rewards of 0 "
                  "or more outside the target (a cycle of negative reward could beat reaching "
                  "it)")
        zero = zero_components(mdp, reward, sure & ~target, allowed)
    # value iteration from both sides, where no end component of reward 0 can stall it
    iterate = (maximise or zero is None or zero[0].max(initial=-1) < 0) and \
        not exact_here(numerics.method, rest.size)
    found = _verified(mdp, reward, 1.0, rest, allowed, maximise, numerics) if iterate else None
    if found is not None:
        return dataclasses.replace(found, values=np.where(sure, found.values, np.inf),
                                   method=found.method + " over the rows that keep φ sure")
    if maximise:
        solved = ssp_iteration(mdp, reward, rest, allowed, attractor(mdp, target, allowed),
                               True)
        method = solved.method
    else:
        # where the iteration above proved nothing, not once more: the exact solves
        solved = min_reach_reward(mdp, reward, target, sure, allowed, zero,
                                  "exact" if iterate else numerics.method, numerics.precision)
        method = solved.method if not solved.collapsed else (
            f"the {solved.collapsed} end components of reward 0 outside φ collapsed, "
            f"then {solved.method}")
    found = _from_solved(solved, method + " over the rows that keep φ sure")
    return dataclasses.replace(found, values=np.where(sure, solved.values, np.inf))
