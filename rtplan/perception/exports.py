"""The POMDP of a session under noisy perception as other tools read it: Storm's DRN
(``@type: POMDP``) and Cassandra's ``.pomdp``.

Storm's belief exploration answers undiscounted reachability rewards from one initial
state; the finite-horizon session therefore goes out unrolled, the round in the state
(:meth:`~rtplan.pwd.forms.EpisodicModel.unroll` of the product chain), with the reward of
each row as a choice reward and the labels ``stopped``, ended`` and ``done`` (either) to reach.
An observation is what the robot sees, made canonic as Storm requires: the perceived state,
the perceived run, the trigger and the round; ``stopped`` and ``ended`` are one each.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..mdp import MDP
from ..mdp.errors import OptionError
from ..mdp.explicit import ExplicitModel, RewardStructure
from .product import PerceivedSession

LARGEST = 2 * 2**30      # bytes of text an export may take (about 40 bytes a transition)
BYTES_PER_ENTRY = 40


@dataclass(frozen=True, eq=False)
class UnrolledPOMDP:
    """The unrolled product chain (``model``: one reward structure ``reward``, labels
    ``done``, ``stopped``, ``ended``) and an observation per state."""

    model: ExplicitModel
    observations: np.ndarray

    @property
    def mdp(self) -> MDP:
        return self.model.mdp


def unrolled_pomdp(session: PerceivedSession) -> UnrolledPOMDP:
    """The session's POMDP with the round in the state (see the module docstring).

    Raises
    ------
    OptionError
        Where its text would exceed :data:`LARGEST` (the estimate is in the message).
    """
    product = session.product
    live = product.live
    entries = np.diff(product.mdp.indptr)
    per_state = np.add.reduceat(entries, product.mdp.row_start[:-1])
    size = int((live * per_state[None, :]).sum()) * BYTES_PER_ENTRY
    if size > LARGEST:
        raise OptionError("out", "", f"the unrolled POMDP would take about "
                          f"{size / 2**30:.1f} GiB as text ({int(live.sum())} states); "
                          "export a model with fewer rounds, triggers or states")
    mdp, kernel_row = product.unroll_with_rows()
    t_of, x_of = np.nonzero(live)
    n_seen = session.seen.n_states
    seen_as = np.concatenate([t_of * n_seen + session.observation[x_of], [-2, -1]])
    _, observations = np.unique(seen_as, return_inverse=True)
    labels = {name: mdp.labels[name] for name in ("stopped", "ended")}
    labels["done"] = labels["stopped"] | labels["ended"]
    unrolled = MDP(row_start=mdp.row_start, row_action=mdp.row_action, indptr=mdp.indptr,
                   indices=mdp.indices, data=mdp.data, entry_reward=mdp.entry_reward,
                   gamma=mdp.gamma, initial=mdp.initial, labels=labels,
                   state_names=mdp.state_names, action_names=mdp.action_names, derived=True)
    reward = RewardStructure(choice=product.mdp.reward[kernel_row])
    model = ExplicitModel(mdp=unrolled, rewards={"reward": reward}, kind="mdp",
                          source=f"{product.model.source} (perceived, unrolled)",
                          default="reward")
    return UnrolledPOMDP(model=model, observations=observations.astype(np.int64))


def drn_text(pomdp: UnrolledPOMDP, header: str = "") -> str:
    """The POMDP as Storm's DRN."""
    from ..mdp.io.drn import write_drn
    return write_drn(pomdp.model, header, observations=pomdp.observations)


def cassandra_text(pomdp: UnrolledPOMDP, comment: str = "") -> str:
    """The POMDP as a Cassandra ``.pomdp`` file (discounted per step: the round is in the
    state)."""
    from ..mdp.io.cassandra import write_cassandra
    reward = pomdp.model.rewards["reward"].choice
    assert reward is not None
    return write_cassandra(pomdp.mdp, pomdp.observations, reward, pomdp.mdp.gamma, comment)
