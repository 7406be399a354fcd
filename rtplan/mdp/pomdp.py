"""Finite-horizon POMDPs: a kernel whose states a strategy does not see, only an observation
of each, and proven bounds on the best strategy that acts on observations.

A :class:`FinitePOMDP` is a :class:`~rtplan.mdp.horizon.FiniteHorizon` and an observation
``obs[x]`` of every state. The states of one observation (its *class*) have the same number of
rows, and the i-th row of each is the same choice: a strategy picks a row *position* per
observation (and round, and whatever it remembers). The observation of a state is seen on
entering it, so the history of observations and positions is what a strategy can know.

Beliefs and values
------------------
After a history that ends in observation y at round t, the state is distributed over y's
class by a belief b. The best value from there is

    V_t(y, b) = max_j  sum_x b(x) r(x, j) + gamma * sum_y' V_{t+1}(y', tau_{y'})
    tau_{y'}(x') = sum_x b(x) P(x' | x, j)  for x' in the class of y'

with ``V_T = 0``; V_t(y, .) is convex and positively homogeneous, so it is written on the
unnormalised ``tau`` (its total is the probability of observing y').

Bounds on the best observation-based strategy are :mod:`.beliefs`' (the fully observed
optimum :meth:`FinitePOMDP.corner_values` and the fast informed bound
:meth:`FinitePOMDP.informed_values` above it; conditional plans and a :class:`Controller`
below); :func:`improved_positions` improves a strategy on observations by PSDP.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from .core import MDP
from .horizon import FiniteHorizon


@dataclass(frozen=True, eq=False)
class FinitePOMDP:
    """A finite-horizon POMDP (see the module docstring).

    Attributes
    ----------
    finite : FiniteHorizon
        The kernel, applied for ``horizon`` rounds (values 0 after the horizon).
    observation : ndarray of int, shape (n_states,)
        ``observation[x]`` in 0 .. n_observations-1.
    """

    finite: FiniteHorizon
    observation: np.ndarray

    def __post_init__(self):
        obs = np.asarray(self.observation)
        mdp = self.finite.kernel
        if obs.shape != (mdp.n_states,) or obs.min() < 0:
            raise ValueError("an observation is an index >= 0 per state")
        counts = np.diff(mdp.row_start)
        first = np.full(int(obs.max()) + 1, -1)
        first[obs[::-1]] = counts[::-1]
        if np.any(counts != first[obs]):
            x = int(np.flatnonzero(counts != first[obs])[0])
            raise ValueError(f"state {x} has {counts[x]} rows, others of its observation "
                             f"{obs[x]} have {first[obs[x]]}: a strategy picks a row "
                             "position per observation")

    @property
    def n_observations(self) -> int:
        return int(self.observation.max()) + 1

    @cached_property
    def classes(self) -> tuple[np.ndarray, np.ndarray]:
        """``members[y, c]``: the c-th state of observation y (-1 past its size; shape (Z,
        C), C the largest class), and ``slot[x]``: x's position in its class."""
        obs = self.observation
        order = np.argsort(obs, kind="stable")
        size = np.bincount(obs, minlength=self.n_observations)
        start = np.concatenate([[0], np.cumsum(size)])
        slot = np.empty(obs.size, dtype=np.int64)
        slot[order] = np.arange(obs.size) - start[obs[order]]
        members = np.full((self.n_observations, int(size.max())), -1, dtype=np.int64)
        members[obs, slot] = np.arange(obs.size)
        return members, slot

    @cached_property
    def groups(self) -> np.ndarray:
        """Per observation, its group: observations whose classes have the same rows, state
        by state (the same targets, probabilities and rewards), share one; their values are
        the same function of the belief, so the bounds' plans and points serve the whole
        group. (In a product with perception, the observations that differ only in the state
        perceived last.)"""
        mdp = self.finite.kernel
        members, _ = self.classes
        start, indptr = mdp.row_start, mdp.indptr
        seen: dict[bytes, int] = {}
        group = np.empty(self.n_observations, dtype=np.int64)
        for y in range(self.n_observations):
            parts = []
            for x in members[y][members[y] >= 0]:
                lo, hi = indptr[start[x]], indptr[start[x + 1]]
                parts += [(indptr[start[x]:start[x + 1] + 1] - lo).tobytes(),
                          mdp.indices[lo:hi].tobytes(), mdp.data[lo:hi].tobytes(),
                          mdp.entry_reward[lo:hi].tobytes(), b"|"]
            group[y] = seen.setdefault(b"".join(parts), len(seen))
        return group

    @cached_property
    def representative(self) -> np.ndarray:
        """Per state, the state at its slot in the first class of its group: the same rows,
        so the same value under any strategy that acts alike in the two (every fully observed
        optimum and every bound below)."""
        members, slot = self.classes
        first = np.full(int(self.groups.max()) + 1, -1)
        first[self.groups[::-1]] = np.arange(self.n_observations)[::-1]
        return members[first[self.groups[self.observation]], slot]

    @cached_property
    def lumped(self) -> tuple[MDP, np.ndarray, np.ndarray]:
        """The representatives' rows (:attr:`representative`) as an MDP of their own, each
        target replaced by its representative: exact for the values of every state, at a
        fraction of the entries where groups are large. Returns the MDP, the original state
        of each of its states, and each entry's original target (whose observation the
        robot sees)."""
        mdp = self.finite.kernel
        reps = np.unique(self.representative)
        index = np.full(mdp.n_states, -1)
        index[reps] = np.arange(reps.size)
        rows = mdp.rows_of(reps)
        sub = mdp.select_rows(rows)
        counts = np.diff(mdp.row_start)[reps]
        lumped = MDP(row_start=np.concatenate([[0], np.cumsum(counts)]),
                     row_action=mdp.row_action[rows], indptr=sub.indptr,
                     indices=index[self.representative[sub.indices]], data=sub.data,
                     entry_reward=sub.entry_reward, gamma=mdp.gamma,
                     initial=int(index[self.representative[mdp.initial]]), derived=True)
        return lumped, reps, sub.indices

    def corner_values(self) -> np.ndarray:
        """The fully observed optimum's values ``U_t(x)`` (shape (horizon + 1, n)), an upper
        bound at every belief's corners, solved on :attr:`lumped`."""
        lumped, reps, _ = self.lumped
        finite = self.finite
        final = None if finite.final is None else finite.final[reps]
        end = None
        if finite.end is not None:
            end = int(np.searchsorted(reps, self.representative[finite.end]))
        values = FiniteHorizon(lumped, finite.horizon, end=end, final=final).optimum().values
        index = np.searchsorted(reps, self.representative)
        return values[:, index]

    def informed_values(self) -> np.ndarray:
        """The fast informed bound (Hauskrecht 2000): per round, state and position,
        ``alpha_t(x, j) = r(x, j) + gamma sum_y' max_j' sum_{x' seen as y'} P(x' | x, j)
        alpha_{t+1}(x', j')`` (shape (horizon + 1, n, positions); -inf where a state lacks
        the position): the strategy learns the state one round late, so it is at least as
        good as any acting on observations, and ``max_j b . alpha_t(., j)`` bounds V at
        every belief b of a class. Solved on :attr:`lumped`."""
        from .pomdploops import informed_round
        lumped, reps, original = self.lumped
        T = self.finite.horizon
        counts = np.diff(lumped.row_start)
        width = int(counts.max())
        row_state = lumped.row_state
        row_position = np.arange(lumped.n_rows) - lumped.row_start[row_state]
        entry_row = lumped.entry_row
        # entries grouped by (row, observation of the original target): one max per group
        key = entry_row * self.n_observations + self.observation[original]
        order = np.argsort(key, kind="stable")
        starts = np.flatnonzero(np.r_[True, key[order][1:] != key[order][:-1]])
        segment_entries = np.append(starts, order.size)
        row_segments = np.searchsorted(starts, lumped.indptr)
        alpha = np.full((T + 1, reps.size, width), -np.inf)
        alpha[T] = np.where(np.arange(width)[None, :] < counts[:, None], 0.0, -np.inf)
        target = np.ascontiguousarray(lumped.indices[order])
        prob = np.ascontiguousarray(lumped.data[order])
        for t in range(T - 1, -1, -1):
            # a position the observed class lacks is -inf, and stays so in its sum (p > 0)
            alpha[t] = alpha[T]
            informed_round(row_segments, segment_entries, target, prob, lumped.reward,
                           lumped.gamma, row_state, row_position, alpha[t + 1], alpha[t])
        index = np.searchsorted(reps, self.representative)
        return alpha[:, index]

    def values(self, positions: np.ndarray) -> np.ndarray:
        """The values ``v[t, x]`` (shape (horizon + 1, n)) of the strategy that takes
        ``positions[t, y]`` (:meth:`strategy_rows`), compiled; 0 after the horizon."""
        from .pomdploops import strategy_values
        mdp = self.finite.kernel
        return strategy_values(mdp.csr_arrays, mdp.reward, mdp.gamma,
                               np.ascontiguousarray(self.strategy_rows(positions)),
                               self.finite.horizon)

    def strategy_rows(self, positions: np.ndarray) -> np.ndarray:
        """The rows (shape (horizon, n_states)) of the strategy that takes, in round t, the
        row ``positions[t, y]`` of every state of observation y (``positions`` (Z,): the
        same every round)."""
        positions = np.broadcast_to(positions, (self.finite.horizon, self.n_observations))
        return self.finite.kernel.row_start[:-1] + positions[:, self.observation]


@dataclass(frozen=True, eq=False)
class Controller:
    """A finite-state controller of a :class:`FinitePOMDP`: node g belongs to round
    ``round[g]`` and to the observations of group ``group[g]``
    (:attr:`FinitePOMDP.groups`), and takes the row position ``position[g]``; on observing
    y' next it moves to ``next_node(g, y')``: the node its plan names, else the seed
    strategy's node of (round + 1, y'). The session starts in node ``start``. The first
    ``plans`` nodes are plans; the rest, one per (round, observation), the seed strategy's.

    Attributes
    ----------
    round, group, position : ndarray of int, shape (n_nodes,)
    start : int
    edge_key, edge_node : ndarray of int
        The named successors: node ``edge_node[i]`` follows ``edge_key[i] // n_obs`` on
        observation ``edge_key[i] % n_obs`` (sorted by key).
    seed_node : ndarray of int, shape (horizon, n_obs)
        The seed plan's node of each (round, observation).
    n_obs : int
    value : float
        The controller's value from the initial state (the lower bound; nan where not
        known, as for a controller read from a file).
    plans : int
        How many nodes are plans (the rest are the seed strategy's).
    """

    round: np.ndarray
    group: np.ndarray
    position: np.ndarray
    start: int
    edge_key: np.ndarray
    edge_node: np.ndarray
    seed_node: np.ndarray
    n_obs: int
    value: float
    plans: int

    @property
    def n_nodes(self) -> int:
        return self.round.size

    def next_node(self, nodes: np.ndarray, observed: np.ndarray) -> np.ndarray:
        """The nodes after ``nodes`` (int array) on observing ``observed`` (same shape)."""
        nodes, observed = np.asarray(nodes), np.asarray(observed)
        key = nodes * self.n_obs + observed
        fallback = self.seed_node[np.minimum(self.round[nodes] + 1, self.seed_node.shape[0] - 1),
                                  observed]
        if self.edge_key.size == 0:
            return fallback
        at = np.minimum(np.searchsorted(self.edge_key, key), self.edge_key.size - 1)
        return np.where(self.edge_key[at] == key, self.edge_node[at], fallback)


def evaluate_controller(pomdp: FinitePOMDP, controller: Controller,
                        measures: dict[str, np.ndarray] | None = None) -> dict[str, float]:
    """The exact value of ``controller`` from the initial state, by the forward distribution
    of its product chain with the POMDP (state, node), independent of the alpha vectors that
    made it: ``value`` (discounted) and the undiscounted sum of each per-row ``measures``."""
    finite = pomdp.finite
    mdp, obs = finite.kernel, pomdp.observation
    measures = measures or {}
    x = np.array([mdp.initial])
    g = np.array([controller.start])
    w = np.ones(1)
    totals = {"value": 0.0, **{name: 0.0 for name in measures}}
    n_nodes = controller.n_nodes
    for t in range(finite.horizon):
        if np.any(controller.group[g] != pomdp.groups[obs[x]]):
            raise ValueError("the controller is in a node of another observation")
        rows = mdp.row_start[x] + controller.position[g]
        totals["value"] += mdp.gamma ** t * float(w @ mdp.reward[rows])
        for name, per_row in measures.items():
            totals[name] += float(w @ per_row[rows])
        if t + 1 == finite.horizon:
            break
        sub = mdp.select_rows(rows)
        lengths = np.diff(sub.indptr)
        to_x = sub.indices
        to_g = controller.next_node(np.repeat(g, lengths), obs[to_x])
        if np.any(to_g < 0):
            raise ValueError("the controller has no node for an observation it can make")
        key, inverse = np.unique(to_x * n_nodes + to_g, return_inverse=True)
        w = np.bincount(inverse, weights=np.repeat(w, lengths) * sub.data).astype(float)
        x, g = key // n_nodes, key % n_nodes
    return totals


def improved_positions(pomdp: FinitePOMDP, positions: np.ndarray, sweeps: int = 3,
                       deadline: float = float("inf")) -> tuple[np.ndarray, float]:
    """A better strategy on observations, by policy search by dynamic programming (PSDP,
    Bagnell et al. 2003): given the state distributions ``d_t`` of a strategy, choose round by
    round, from the last, the position of each observation best on average over its class,
    ``argmax_j sum_{x in y} d_t(x) (r(x, j) + gamma * P_j V_{t+1}(x))``, with ``V_{t+1}`` the
    exact values of the rounds already chosen. Each sweep's values are exact; the best of
    ``positions`` and the sweeps is returned with its value from the initial state.

    Parameters
    ----------
    positions : ndarray of int, shape (horizon, n_obs)
    sweeps : int
        Forward-backward passes (each: one forward distribution, one backward pass).
    deadline : float
        No sweep starts after this ``time.perf_counter()``.
    """
    from .pomdploops import row_values
    finite = pomdp.finite
    mdp, obs, T = finite.kernel, pomdp.observation, finite.horizon
    positions = np.array(np.broadcast_to(positions, (T, pomdp.n_observations)))
    best = float(pomdp.values(positions)[0, mdp.initial])
    row_state = mdp.row_state
    row_obs = obs[row_state]
    row_position = np.arange(mdp.n_rows) - mdp.row_start[row_state]
    width = int(row_position.max()) + 1
    key = row_obs * width + row_position
    for _ in range(sweeps):
        if time.perf_counter() > deadline:
            break
        d = finite.distributions(pomdp.strategy_rows(positions))
        new = positions.copy()
        v = np.zeros(mdp.n_states)
        for t in range(T - 1, -1, -1):
            q = row_values(mdp.csr_arrays, mdp.reward, mdp.gamma, v)
            score = np.bincount(key, weights=d[t, row_state] * q,
                                minlength=pomdp.n_observations * width)
            # a position a class lacks scores -inf; a class never reached keeps its position
            score = score.reshape(-1, width)
            has = np.bincount(key, minlength=score.size).reshape(-1, width) > 0
            score = np.where(has, score, -np.inf)
            mass = np.bincount(obs, weights=d[t], minlength=pomdp.n_observations)
            new[t] = np.where(mass > 0, score.argmax(axis=1), positions[t])
            v = q[mdp.row_start[:-1] + new[t][obs]]
        value = float(v[mdp.initial])
        if value <= best:
            break
        positions, best = new, value
    return positions, best
