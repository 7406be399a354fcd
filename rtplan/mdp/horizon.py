"""The finite-horizon engine: a kernel applied for T rounds, and everything computed on it.

A :class:`FiniteHorizon` is an MDP whose rows are applied in every round t = 0 .. T-1 (a
per-round kernel, or any MDP run for T steps), optionally limited to the states each round
can be in (``active``, closed forward: the successors of a state active at t are active at
t + 1), and optionally *truncated*: at the horizon a state that is not absorbing passes into
the absorbing state ``end`` (a session that runs out of rounds ends there). This is the
unrolled time-indexed MDP without building it: its states are the (t, x) of the kernel.

Every finite-horizon computation of rtplan is one of these, on the same loop:

* :meth:`FiniteHorizon.optimum` (and :func:`backward_induction`): ``V_T = terminal``,
  ``V_t(x) = opt_{r in rows(x)} reward[r] + gamma * sum_j P(j|r) V_{t+1}(j)``;
* :meth:`FiniteHorizon.evaluate`: the same recursion under a given strategy;
* :meth:`FiniteHorizon.distributions`: the state distribution ``d_t`` under a strategy,
  forward from the start;
* :meth:`FiniteHorizon.values_of`: the discounted and undiscounted value of many stationary
  strategies at once (compiled, parallel over strategies: the engine's fast path, equal to
  :meth:`evaluate`);
* :meth:`FiniteHorizon.scalarised`: the backward induction of ``max V_R - lam V_C`` with the
  tie-break and the multiplier range the constrained search and the Pareto front use
  (compiled);
* the property semantics (:mod:`rtplan.mdp.props.finite`).

A *strategy* is a row per state (int, shape (n,)), a row per round and state (int, shape
(T, n)), or a weight per row (float, shape (n_rows,), summing to 1 over each state's rows:
a randomised stationary strategy).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from .core import MDP
from .results import EXACT
from .solve import Solution


@dataclass(frozen=True, eq=False)
class Scalarised:
    """A deterministic time-dependent strategy (``rows[t, state]``) found by
    :meth:`FiniteHorizon.scalarised`, its two values from the initial state and the
    multipliers lam for which it maximises ``V_R - lam V_C`` (NaN: not known)."""

    rows: np.ndarray
    reward: float          # V_R from the initial state (discounted)
    cost: float            # V_C from the initial state (undiscounted)
    multipliers: tuple[float, float] = (float("nan"), float("nan"))

    def optimal_at(self, lam: float) -> bool:
        """Whether it is known to maximise ``V_R - lam V_C``."""
        lo, hi = self.multipliers
        return bool(lo <= lam <= hi)


TIE = 1e-12        # relative: two strategies whose lines meet within this are the same line


@dataclass(frozen=True, eq=False)
class FiniteHorizon:
    """A kernel applied for ``horizon`` rounds (see the module docstring).

    Attributes
    ----------
    kernel : MDP
        Its rows are applied in every round.
    horizon : int
        T, the number of rounds.
    active : ndarray of bool, shape (horizon, n_states), optional
        Round t visits only the states it marks (closed forward); elsewhere values are 0 and
        the strategy is the state's first row: not an answer.
    end : int, optional
        The absorbing state every state but the final ones passes into at the horizon
        (None: the values at the horizon are the terminal ones, whatever the state).
    final : ndarray of bool, shape (n_states,), optional
        The states in which a run is over (absorbing, not truncated at the horizon; default:
        the kernel's absorbing states, every row a self-loop).
    """

    kernel: MDP
    horizon: int
    active: np.ndarray | None = None
    end: int | None = None
    final: np.ndarray | None = None

    @cached_property
    def absorbing(self) -> np.ndarray:
        """The states in which a run is over (``final``, or every row a self-loop)."""
        if self.final is not None:
            return self.final
        return self.kernel.absorbing_states

    def at_end(self, values: np.ndarray) -> np.ndarray:
        """The values at the horizon of what each state becomes there.

        Parameters
        ----------
        values : ndarray, shape (n_states,)

        Returns
        -------
        ndarray, shape (n_states,)
            A state's own value where a run is over there (or nothing truncates), else
            ``values[end]``.
        """
        if self.end is None:
            return values
        return np.where(self.absorbing, values, values[self.end])

    def step(self, q: np.ndarray, t: int, strategy: np.ndarray | None = None,
             minimise: bool = False) -> tuple[np.ndarray, np.ndarray | None]:
        """One round's choice from the rows' values.

        Parameters
        ----------
        q : ndarray, shape (n_rows,)
            The value of every row in round ``t``.
        t : int
            The round.
        strategy : ndarray, optional
            None: the best row; int rows, shape (n_states,) or (horizon, n_states): the
            strategy's row; float row weights, shape (n_rows,): their weighted mean.
        minimise : bool
            With ``strategy`` None, the least row instead.

        Returns
        -------
        values : ndarray, shape (n_states,)
        rows : ndarray of int, shape (n_states,), or None
            The row taken in each state (None for row weights).
        """
        mdp = self.kernel
        if strategy is None:
            return mdp.group_max(q, minimise)
        if strategy.dtype.kind == "f":
            return np.bincount(mdp.row_state, weights=strategy * q,
                               minlength=mdp.n_states), None
        rows = strategy[t] if strategy.ndim == 2 else strategy
        return q[rows], rows

    def optimum(self, reward: np.ndarray | None = None, gamma: float | None = None,
                minimise: bool = False, terminal: np.ndarray | None = None,
                progress: Callable[[float], None] | None = None) -> Solution:
        """Backward induction: ``V_T = terminal`` (0 by default) and ``V_t(x) = opt_r
        reward[r] + gamma * sum_j P(j|r) V_{t+1}(j)`` for t = T-1 .. 0 (max, or min with
        ``minimise``); exact up to rounding. The first row that attains the optimum is
        chosen on ties.

        Parameters
        ----------
        reward : ndarray, shape (n_rows,), optional
            Per-row reward instead of the kernel's (e.g. the probability of entering a
            target, for bounded reachability with ``gamma=1``).
        gamma : float, optional
            Discount instead of the kernel's.
        minimise : bool
        terminal : ndarray, shape (n_states,), optional
            ``V_T`` (e.g. what is earned after the horizon, in closed form).
        progress : callable, optional
            Called with 1 after each round.

        Returns
        -------
        Solution
            ``values`` of shape (horizon + 1, n_states), ``policy`` of shape (horizon,
            n_states).
        """
        mdp, horizon = self.kernel, self.horizon
        reward = mdp.reward if reward is None else reward
        gamma = mdp.gamma if gamma is None else gamma
        values = np.zeros((horizon + 1, mdp.n_states))
        if terminal is not None:
            values[horizon] = terminal
        policy = np.tile(mdp.row_start[:-1], (horizon, 1))
        active = self.active
        if active is None:                 # every state in every round: the compiled pass
            from .horizonloops import optimum_pass
            optimum_pass(mdp.csr_arrays, np.asarray(reward, dtype=float), float(gamma),
                         bool(minimise), values, policy)
            if progress is not None:
                progress(horizon)
        else:
            for t in range(horizon - 1, -1, -1):
                states = np.flatnonzero(active[t])
                rows = mdp.rows_of(states)
                q = reward[rows] + gamma * mdp.expect(values[t + 1], rows)
                values[t, states], policy[t, states] = mdp.group_max(q, minimise, states)
                if progress is not None:
                    progress(1)
        return Solution(values=values, policy=policy, method="backward-induction",
                        algorithm="backward-induction", gamma=gamma, precision=None,
                        iterations=horizon, stopping_rule=EXACT)

    def evaluate(self, strategy: np.ndarray, reward: np.ndarray | None = None,
                 gamma: float | None = None,
                 terminal: np.ndarray | None = None) -> np.ndarray:
        r"""The value of a strategy in every round and state.

        .. math::

            V_T = \text{terminal}, \qquad
            V_t(x) = \sum_r \pi_t(r \mid x) \Big(\text{reward}[r]
                     + \gamma \sum_j P(j \mid r)\, V_{t+1}(j)\Big);

        a deterministic strategy's rows alone are computed.

        Parameters
        ----------
        strategy : ndarray
            Rows (int, shape (n_states,) or (horizon, n_states)) or row weights (float, shape
            (n_rows,)).
        reward : ndarray, shape (n_rows,), optional
            Per-row reward instead of the kernel's.
        gamma : float, optional
            Discount instead of the kernel's.
        terminal : ndarray, shape (n_states,), optional
            ``V_T`` (default 0).

        Returns
        -------
        ndarray, shape (horizon + 1, n_states)
        """
        mdp = self.kernel
        strategy = np.asarray(strategy)
        reward = mdp.reward if reward is None else reward
        gamma = mdp.gamma if gamma is None else gamma
        v = np.zeros((self.horizon + 1, mdp.n_states))
        if terminal is not None:
            v[self.horizon] = terminal
        for t in range(self.horizon - 1, -1, -1):
            if strategy.dtype.kind == "f":
                v[t], _ = self.step(reward + gamma * mdp.expect(v[t + 1]), t, strategy)
            else:
                rows = strategy[t] if strategy.ndim == 2 else strategy
                v[t] = reward[rows] + gamma * mdp.expect(v[t + 1], rows)
        return v

    def distributions(self, strategy: np.ndarray) -> np.ndarray:
        """The distribution of the state round by round, from the initial state.

        Parameters
        ----------
        strategy : ndarray
            Rows (int, shape (n_states,) or (horizon, n_states)) or row weights (float, shape
            (n_rows,)).

        Returns
        -------
        ndarray, shape (horizon + 1, n_states)
            ``d[t]``: the distribution after t rounds.
        """
        mdp = self.kernel
        strategy = np.asarray(strategy)
        if strategy.dtype.kind == "f":           # through the strategy's Markov chain
            return FiniteHorizon(mdp.mixture(strategy), self.horizon).distributions(
                np.arange(mdp.n_states))
        from .horizonloops import distribution_pass
        rows = np.broadcast_to(strategy, (self.horizon, mdp.n_states)) \
            if strategy.ndim == 1 else strategy
        d = np.zeros((self.horizon + 1, mdp.n_states))
        distribution_pass(mdp.csr_arrays, np.ascontiguousarray(rows, dtype=np.int64),
                          mdp.initial, d)
        return d

    def values_of(self, rows: np.ndarray) -> np.ndarray:
        """The values from the initial state of many stationary strategies at once.

        The numbers are those of the forward pass of :meth:`distributions` (compiled, parallel
        over strategies: the learners' curves evaluate hundreds of strategies).

        Parameters
        ----------
        rows : ndarray of int, shape (B, n_states)
            ``rows[b, x]``: strategy b's row in state x.

        Returns
        -------
        ndarray, shape (B, 2)
            Each strategy's discounted and undiscounted value.
        """
        from .horizonloops import forward_values
        mdp = self.kernel
        return forward_values(mdp.csr_arrays, mdp.reward, np.ascontiguousarray(rows), mdp.initial,
                              self.horizon, mdp.gamma)

    def optimum_within(self, fixed: np.ndarray, cost: np.ndarray | None = None,
                       lam: float = 0.0) -> np.ndarray:
        """The optimum of each of many partly fixed strategies, from the initial state.

        Strategy b imposes the row ``fixed[b, t, x]`` where it is >= 0 and leaves every other
        (t, x) free; the backward induction of ``max V_R - lam V_C`` over what is free
        (``V_R`` the kernel's reward discounted, ``V_C`` the per-row ``cost`` undiscounted, 0
        without one) bounds from above every strategy that agrees with the fixed rows, and
        equals the value of a strategy fixed in every (t, x) where it has a choice. Round t
        visits the states :attr:`reached` marks (compiled, parallel over strategies).

        Parameters
        ----------
        fixed : ndarray of int, shape (B, horizon, n_states)
            A row of the state, or -1 (free).
        cost : ndarray, shape (n_rows,), optional
        lam : float
            The multiplier of ``V_C`` (>= 0 gives an upper bound of ``V_R`` over the strategies
            with ``V_C <= c`` once ``lam * c`` is added).

        Returns
        -------
        ndarray, shape (B, 2)
            ``V_R`` and ``V_C`` of each scalarised optimum (ties to the first row).
        """
        from .horizonloops import fixed_pass
        mdp = self.kernel
        fixed = np.asarray(fixed)
        if fixed.ndim != 3 or fixed.shape[1:] != (self.horizon, mdp.n_states):
            raise ValueError(f"fixed rows need shape (B, {self.horizon}, {mdp.n_states}), "
                             f"not {fixed.shape}")
        cost = np.zeros(mdp.n_rows) if cost is None else np.asarray(cost, dtype=float)
        return fixed_pass(mdp.csr_arrays, mdp.reward, cost, float(mdp.gamma), self.horizon,
                          self.reached, float(lam), np.ascontiguousarray(fixed, dtype=np.int64),
                          mdp.initial)

    @cached_property
    def reached(self) -> np.ndarray:
        """``reached[t]``: the states the initial state reaches in exactly t rounds,
        t < horizon (within ``active`` where it is given)."""
        if self.active is not None:
            return self.active
        from .graph import forward_layers
        start = np.zeros(self.kernel.n_states, dtype=bool)
        start[self.kernel.initial] = True
        return forward_layers(self.kernel, start, self.horizon)[:self.horizon]

    def first_reached_rows(self, rows: np.ndarray) -> np.ndarray:
        """What a time-dependent strategy does in each state: its row the first time a run from the
        start can be there.

        Its rows elsewhere are placeholders: the searches decide only in the states round t
        reaches.

        Parameters
        ----------
        rows : ndarray of int, shape (T, n_states)
            ``rows[t, x]``: the strategy's row in state x in round t.

        Returns
        -------
        ndarray of int, shape (n_states,)
            The row, -1 where no run can be.
        """
        reached = self.reached[:rows.shape[0]]
        first = np.argmax(reached, axis=0)
        return np.where(reached.any(axis=0), rows[first, np.arange(self.kernel.n_states)],
                        -1)

    def scalarised(self, reward: np.ndarray, cost: np.ndarray,
                   gamma: float | None = None) -> Callable[[float | None], Scalarised]:
        r"""The optimal strategies of :math:`\max V_R - \lambda V_C`, by the multiplier.

        ``reward`` is discounted by ``gamma`` per round, ``cost`` undiscounted. Both values come
        out of the same backward pass (the scalarised Q is :math:`Q_R - \lambda Q_C`), with the
        range of multipliers for which the strategy stays optimal
        (:func:`rtplan.mdp.horizonloops.scalarised_pass`). Round t visits the states
        :attr:`reached` marks.

        Parameters
        ----------
        reward : ndarray, shape (n_rows,)
        cost : ndarray, shape (n_rows,)
        gamma : float, optional
            Discount instead of the kernel's.

        Returns
        -------
        callable
            ``best(lam)``: the optimum of :math:`V_R - \lambda V_C`, ties to the lower cost;
            ``best(None)``: the cheapest strategy, ties to the higher reward (both lexicographic
            orders); each a :class:`Scalarised` (rows, reward, cost, multipliers).
        """
        from .horizonloops import scalarised_pass
        mdp = self.kernel
        gamma = mdp.gamma if gamma is None else gamma
        reward = np.asarray(reward, dtype=float)
        cost = np.asarray(cost, dtype=float)
        active = self.reached

        def best(lam: float | None) -> Scalarised:
            rows, v_r, v_c, lo, hi = scalarised_pass(
                mdp.csr_arrays, reward, cost, float(gamma), self.horizon, active,
                0.0 if lam is None else float(lam), lam is None, TIE, mdp.initial)
            return Scalarised(rows=rows, reward=float(v_r), cost=float(v_c),
                              multipliers=(float(lo), float(hi)))

        return best


def backward_induction(mdp: MDP, horizon: int, reward: np.ndarray | None = None,
                       gamma: float | None = None, minimise: bool = False,
                       active: np.ndarray | None = None,
                       progress: Callable[[float], None] | None = None,
                       terminal: np.ndarray | None = None) -> Solution:
    """:meth:`FiniteHorizon.optimum` of ``mdp`` applied for ``horizon`` rounds (within
    ``active``): the optimum of every round, and the first row attaining it."""
    return FiniteHorizon(mdp, horizon, active).optimum(reward, gamma, minimise, terminal,
                                                       progress)
