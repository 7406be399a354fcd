"""The Markov chain a finite-state controller induces on a finite-horizon POMDP: what a model
checker checks, and a sampler draws, to run a controller (Storm's ``apply_scheduler`` for a
scheduler with memory).

A state of the chain is a pair (kernel state x, controller node g) a session reaches, at the
node's round; it takes the row ``row_start[x] + position[g]``, and each of that row's entries
leads to (x', next_node(g, observation[x'])). A run is over in an absorbing state of the
kernel (:attr:`~.horizon.FiniteHorizon.absorbing`) and after the last round, where every
other successor becomes the horizon's ``end`` state (as in the unrolled model; without an
``end``, the successor itself). The chain keeps each such state once, without a node, as a
self-loop that earns nothing: the session is over. The other entries copy the kernel's one
for one (``entry``), so any per-entry or per-row measure of the kernel carries over.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .core import MDP, concatenated_ranges
from .pomdp import Controller, FinitePOMDP


class MissingChoice(ValueError):
    """Sessions reach a controller node that has no row (position -1): in round ``round``,
    on observing ``observation`` in node ``after`` (-1: at the start)."""

    def __init__(self, round_: int, observation: int, after: int):
        super().__init__(f"round {round_}, observation {observation}, after node {after}: "
                         "the controller names no choice there, and sessions reach it")
        self.round, self.observation, self.after = round_, observation, after


@dataclass(frozen=True, eq=False)
class ControlledChain:
    """The chain of a controller on a POMDP (see the module docstring).

    Attributes
    ----------
    mdp : MDP
        One row per state (a DTMC); labels copied from the kernel's states.
    state, node, round : ndarray of int, shape (n_states,)
        Each chain state's kernel state, node and round (node and round -1 where the session
        is over).
    row : ndarray of int, shape (n_states,)
        The kernel row each chain state takes (-1 where the session is over).
    entry : ndarray of int, shape (n_entries,)
        The kernel entry each chain entry copies (-1 for the self-loops of the over states).
    """

    mdp: MDP
    state: np.ndarray
    node: np.ndarray
    round: np.ndarray
    row: np.ndarray
    entry: np.ndarray

    @property
    def over(self) -> np.ndarray:
        """Where a run is over (the absorbing states)."""
        return self.node < 0


def controlled_chain(pomdp: FinitePOMDP, controller: Controller) -> ControlledChain:
    """The chain ``controller`` induces on ``pomdp`` from its initial state, built round by
    round over the pairs sessions reach.

    Raises
    ------
    MissingChoice
        Where a session reaches a node without a row.
    ValueError
        Where a node is entered on an observation of another group.
    """
    finite = pomdp.finite
    kernel, obs, T = finite.kernel, pomdp.observation, finite.horizon
    over = np.asarray(finite.absorbing, dtype=bool)
    n_nodes = controller.n_nodes
    x = np.array([kernel.initial])
    g = np.array([controller.start])
    layers: list[tuple[np.ndarray, np.ndarray]] = []
    edges: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []   # per layer: entry, x', g'
    if not over[x[0]] and controller.position[g[0]] < 0:
        raise MissingChoice(0, int(obs[x[0]]), -1)
    for t in range(T):
        if over[x].any():                       # only at t = 0: a session over at once
            break
        layers.append((x, g))
        position = controller.position[g]
        if np.any(controller.group[g] != pomdp.groups[obs[x]]):
            raise ValueError("the controller enters a node on an observation of another group")
        rows = kernel.row_start[x] + position
        lengths = np.diff(kernel.indptr)[rows]
        entry = np.repeat(kernel.indptr[rows], lengths) + concatenated_ranges(lengths)
        to_x = kernel.indices[entry]
        live = ~over[to_x]
        if t + 1 == T:
            if finite.end is not None:
                to_x = np.where(live, finite.end, to_x)
            live[:] = False
        to_g = np.full(to_x.size, -1, dtype=np.int64)
        from_g = np.repeat(g, lengths)
        to_g[live] = controller.next_node(from_g[live], obs[to_x[live]])
        missing = live & (controller.position[to_g] < 0)
        if missing.any():
            i = int(np.argmax(missing))
            raise MissingChoice(t + 1, int(obs[to_x[i]]), int(from_g[i]))
        edges.append((entry, to_x, to_g))
        key = np.unique(to_x[live] * n_nodes + to_g[live])
        x, g = key // n_nodes, key % n_nodes
        if x.size == 0:
            break
    # ids: the layers' pairs in order, then the states where sessions are over
    sizes = [lx.size for lx, _ in layers]
    offset = np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64)
    n_live = int(offset[-1])
    reached = [to_x[to_g < 0] for _, to_x, to_g in edges] if layers else [x]
    ends = np.unique(np.concatenate(reached)) if reached else np.zeros(0, dtype=np.int64)
    targets = []
    for t, (_, to_x, to_g) in enumerate(edges):
        target = n_live + np.searchsorted(ends, to_x)
        if t + 1 < len(layers):
            nx, ng = layers[t + 1]
            at = np.searchsorted(nx * n_nodes + ng, to_x * n_nodes + to_g)
            target = np.where(to_g >= 0, offset[t + 1] + np.minimum(at, max(nx.size - 1, 0)),
                              target)
        targets.append(target)
    state = np.concatenate([*(lx for lx, _ in layers), ends]).astype(np.int64)
    node = np.concatenate([*(lg for _, lg in layers), np.full(ends.size, -1)]).astype(np.int64)
    round_ = np.concatenate([np.repeat(np.arange(len(layers)), sizes),
                             np.full(ends.size, -1)]).astype(np.int64)
    row = np.concatenate([kernel.row_start[lx] + controller.position[lg] for lx, lg in layers]
                         + [np.full(ends.size, -1)]).astype(np.int64)
    entry = np.concatenate([e for e, _, _ in edges] + [np.full(ends.size, -1)]).astype(np.int64)
    indices = np.concatenate(targets + [n_live + np.arange(ends.size)]).astype(np.int64)
    data = np.concatenate([kernel.data[e] for e, _, _ in edges] + [np.ones(ends.size)])
    lengths = np.ones(state.size, dtype=np.int64)
    lengths[:n_live] = np.diff(kernel.indptr)[row[:n_live]]
    n = state.size
    mdp = MDP(row_start=np.arange(n + 1),
              row_action=np.where(row >= 0, kernel.row_action[row], -1),
              indptr=np.concatenate([[0], np.cumsum(lengths)]).astype(np.int64),
              indices=indices, data=data,
              entry_reward=np.where(entry >= 0, kernel.entry_reward[entry], 0.0),
              gamma=kernel.gamma, initial=0,
              labels={name: mask[state] for name, mask in kernel.labels.items()},
              action_names=kernel.action_names, derived=True)
    return ControlledChain(mdp=mdp, state=state, node=node, round=round_, row=row, entry=entry)
