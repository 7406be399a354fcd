"""Controllers as JSON files: what ``perception --policy-out`` writes, and ``check
--policy FILE`` and ``simulate --policy FILE`` run::

    {"format": "rtplan-controller", "version": 1, "model": "yuan2021", "rounds": 50,
     "perception": [[0.8, 0.1, ...], ...],
     "start": 0,
     "nodes": [{"round": 0, "action": "easy",
                "next": {"NR-Neu-No k=1 m=1": 1, "RR-Pos-No k=0 m=1": 2, ...}}, ...]}

A node acts in one round. In node g the robot takes ``action``, a choice of the state it
perceives (a learnable action; at the forced choice, the offer); on perceiving next the
augmented state y (named as the compiled episodic form names it: the PwD state, the run k,
the trigger m), it moves to node ``next[y]``, a node of the next round. A session starts in
node ``start``, of round 0. ``perception`` is P(perceived | true) over the model's states
(without the trigger kind), the perception the controller was made for: it is run under it.

The file lists the nodes and successors that sessions reach; a session that reaches an
observation its node's ``next`` does not name, an action that is not a choice where a node
is entered, or any other fault, is a one-line :class:`~rtplan.mdp.errors.ModelError` naming
the file and the entry.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from types import MappingProxyType
from typing import NoReturn, TypeGuard

import numpy as np

from ..mdp.controlled import MissingChoice
from ..mdp.errors import ModelError
from ..mdp.pomdp import Controller
from ..model import PwdModel
from ..model.fields import ROW_SUM_TOLERANCE
from ..model.perception import Perception
from .controlled import ControlledSession
from .product import perceived_session
from .report import observed_pomdp

FORMAT, VERSION = "rtplan-controller", 1


def is_controller_file(path: str | Path) -> bool:
    """Whether ``path`` names a controller file (else it is read as a strategy file)."""
    from ..mdp.io.text import format_of
    return format_of(path) == FORMAT


def controller_data(controlled: ControlledSession) -> dict:
    """The controller of ``controlled`` as JSON data: the nodes its sessions reach, numbered
    in the order of their rounds."""
    chain, session = controlled.chain, controlled.session
    controller, seen, obs = controlled.controller, session.seen, session.observation
    names, actions = seen.mdp.state_names, seen.mdp.action_names
    live = np.flatnonzero(chain.node >= 0)
    node, y = chain.node[live], obs[chain.state[live]]
    row = seen.mdp.row_start[y] + controller.position[node]
    action = seen.mdp.row_action[row]
    pairs = np.unique(np.stack([controller.round[node], node, action]), axis=1)
    reached, index = np.unique(pairs[1], return_index=True)
    if reached.size != pairs.shape[1] or np.any(action < 0):
        raise ValueError("a node takes different actions in the observations it is entered on")
    order = np.lexsort((reached, pairs[0, index]))              # by round, then node
    reached = reached[order]
    number = np.full(controller.n_nodes, -1)
    number[reached] = np.arange(reached.size)
    # every entry from a live state to a live one: (node, observation seen, next node)
    lengths = np.diff(chain.mdp.indptr)
    source = np.repeat(np.arange(chain.mdp.n_states), lengths)
    target = chain.mdp.indices
    step = (chain.node[source] >= 0) & (chain.node[target] >= 0)
    edges = np.unique(np.stack([number[chain.node[source[step]]], obs[chain.state[target[step]]],
                                number[chain.node[target[step]]]]), axis=1)
    nexts: list[dict[str, int]] = [{} for _ in range(reached.size)]
    for g, seen_y, g2 in edges.T:
        nexts[g][names[seen_y]] = int(g2)
    taken = pairs[2, index][order]
    base = session.perception.matrix
    return {"format": FORMAT, "version": VERSION, "model": seen.model.name,
            "rounds": seen.horizon, "perception": base.tolist(),
            "start": int(number[chain.node[0]]),
            "nodes": [{"round": int(controller.round[g]), "action": actions[a], "next": nxt}
                      for g, a, nxt in zip(reached, taken, nexts, strict=True)]}


def read_controller(path: str | Path, model: PwdModel,
                    reward_set: str | None = None) -> ControlledSession:
    """The controller in the file, on ``model``'s session under the file's perception, its
    chain built (so that a node a session reaches without a choice is found here)."""
    from ..mdp.io.text import read_format
    source = str(path)

    def fail(entry: str, fault: str) -> NoReturn:
        raise ModelError(source, entry, fault)

    data = read_format(path, FORMAT, VERSION)
    perception = _perception(data.get("perception"), model, fail)
    session = perceived_session(model, perception, reward_set)
    seen, T = session.seen, session.seen.horizon
    if data.get("rounds") != T:
        fail("rounds", f"must be {T}, the rounds of model {model.name!r}'s session")
    nodes = data.get("nodes")
    if not isinstance(nodes, list) or not nodes:
        fail("nodes", "must be a non-empty list of nodes")
    names = {name: y for y, name in enumerate(seen.mdp.state_names)}
    rounds, taken, successors = _nodes(nodes, names, T, fail)
    start = data.get("start")
    if not _is_int(start) or not 0 <= start < len(nodes) or rounds[start] != 0:
        fail("start", "must be the number of a node of round 0")
    y0 = int(session.observation[session.product.mdp.initial])
    pomdp = observed_pomdp(session)
    # a node entered on different observations is one node per observation: its row there
    entered = {(start, y0)} | {(g2, y2) for nxt in successors for y2, g2 in nxt.items()}
    pairs = sorted(entered)
    index = {pair: i for i, pair in enumerate(pairs)}
    came_from = {(g2, y2): g for g, nxt in enumerate(successors) for y2, g2 in nxt.items()}
    position = np.empty(len(pairs) + 1, dtype=np.int64)
    position[-1] = -1                              # where the file names no successor
    mdp = seen.mdp
    for i, (g, y) in enumerate(pairs):
        rows = range(mdp.row_start[y], mdp.row_start[y + 1])
        choices = [mdp.action_names[mdp.row_action[r]] for r in rows if mdp.row_action[r] >= 0]
        if taken[g] not in choices:
            how = ("the start" if (g, y) == (start, y0) else
                   f"where nodes[{came_from[(g, y)]}] leads on it")
            fail(f"nodes[{g}].action", f"{taken[g]!r} is not a choice at "
                 f"{mdp.state_names[y]!r} ({how}): {', '.join(choices) or 'none'}")
        position[i] = choices.index(taken[g])
    n_obs = pomdp.n_observations
    edges = sorted((index[(g, y)] * n_obs + y2, index[(g2, y2)])
                   for g, y in pairs for y2, g2 in successors[g].items())
    edge = np.array(edges, dtype=np.int64).reshape(-1, 2)
    node_of = np.array([g for g, _ in pairs] + [-1])
    y_of = np.array([y for _, y in pairs] + [0])
    controller = Controller(
        round=np.append(np.array(rounds)[node_of[:-1]], T - 1).astype(np.int64),
        group=np.append(pomdp.groups[y_of[:-1]], -1).astype(np.int64), position=position,
        start=index[(start, y0)], edge_key=edge[:, 0], edge_node=edge[:, 1],
        seed_node=np.full((T, n_obs), len(pairs), dtype=np.int64), n_obs=n_obs,
        value=float("nan"), plans=len(pairs))
    controlled = ControlledSession(session=session, controller=controller)
    try:
        _ = controlled.chain
    except MissingChoice as missing:
        after = int(node_of[missing.after]) if missing.after >= 0 else start
        fail(f"nodes[{after}].next", f"names no node for {mdp.state_names[missing.observation]!r}, "
             f"which sessions perceive after it (in round {missing.round})")
    return controlled


def _is_int(v: object) -> TypeGuard[int]:
    return isinstance(v, int) and not isinstance(v, bool)


def _nodes(nodes: list, names: dict[str, int], T: int, fail: Callable[[str, str], NoReturn]):
    """Each node's round, action and successors ({observation: node}), checked."""
    rounds, taken, successors = [], [], []
    for i, node in enumerate(nodes):
        entry = f"nodes[{i}]"
        if not isinstance(node, dict):
            fail(entry, "must be an object {\"round\", \"action\", \"next\"}")
        t, action, nxt = node.get("round"), node.get("action"), node.get("next", {})
        if not _is_int(t) or not 0 <= t < T:
            fail(f"{entry}.round", f"must be a round 0..{T - 1}")
        if not isinstance(action, str):
            fail(f"{entry}.action", "must be an action's name")
        if not isinstance(nxt, dict):
            fail(f"{entry}.next", "must be an object {observation: node}")
        rounds.append(t)
        taken.append(action)
        successors.append(nxt)
    checked = []
    for i, nxt in enumerate(successors):
        out = {}
        for name, g2 in nxt.items():
            if name not in names:
                fail(f"nodes[{i}].next", f"{name!r} is not a state of the episodic form "
                     f"(named like {next(iter(names))!r})")
            if not _is_int(g2) or not 0 <= g2 < len(nodes) or rounds[g2] != rounds[i] + 1:
                fail(f"nodes[{i}].next.{name}", f"must be the number of a node of round "
                     f"{rounds[i] + 1}")
            out[names[name]] = g2
        checked.append(out)
    return rounds, taken, checked


def _perception(given, model: PwdModel, fail: Callable[[str, str], NoReturn]) -> Perception:
    """The file's perception matrix, checked against the model's states."""
    base = model.factor_space
    n = base.n_states
    try:
        matrix = np.array(given, dtype=float)
    except (TypeError, ValueError):
        fail("perception", "must be a matrix (a list of rows of numbers)")
    if matrix.shape != (n, n):
        fail("perception", f"must be {n} x {n} (model {model.name!r}'s states without the "
                           f"trigger kind), not {'x'.join(map(str, matrix.shape)) or 'a number'}")
    if not np.all(np.isfinite(matrix)) or np.any(matrix < 0):
        fail("perception", "holds a number that is not a probability")
    sums = matrix.sum(axis=1)
    if np.any(np.abs(sums - 1.0) > ROW_SUM_TOLERANCE):
        s = int(np.argmax(np.abs(sums - 1.0)))
        fail(f"perception[{s}]", f"sums to {sums[s]:.12g}, not 1 (the row of "
                                 f"{base.names[s]!r})")
    matrix.setflags(write=False)
    return Perception(matrix=matrix, factors=MappingProxyType({}))
