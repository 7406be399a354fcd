"""A controller run on the session under noisy perception: its chain (:mod:`rtplan.mdp.controlled`)
as an explicit model that ``check`` checks, and its sessions as the log ``simulate`` writes.

The chain's labels and reward structures are the product's (:mod:`.product`): the labels of
the true state (``<factor>_<level>``, ``stopped``, ``ended``, ``forced``, the rules but
``bad``), of the perceived state (``perceived_<factor>_<level>``, and ``bad``, the rule the
run counts), and each structure's reward of the row taken. A step is a round, as in the
unrolled episodic form.
"""

from __future__ import annotations

from collections.abc import Collection
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from ..mdp.controlled import ControlledChain, controlled_chain
from ..mdp.explicit import ExplicitModel, RewardStructure
from ..mdp.pomdp import Controller
from ..pwd.simulate import Rounds
from ..pwd.structures import structure, structure_names
from .product import PerceivedSession
from .report import observed_pomdp


@dataclass(frozen=True, eq=False)
class ControlledSession:
    """A controller acting on what the robot perceives, in ``session``."""

    session: PerceivedSession
    controller: Controller

    @cached_property
    def chain(self) -> ControlledChain:
        return controlled_chain(observed_pomdp(self.session), self.controller)

    def explicit(self, reward_set: str | None = None,
                 used: Collection[str] | None = None) -> ExplicitModel:
        """The chain with every reward structure of the model (``reward_set`` the default);
        with ``used``, only those structures hold their rewards (each costs a compile of the
        product), the others are named but empty."""
        product, chain = self.session.product, self.chain
        live = chain.row >= 0
        rewards = {}
        for name in structure_names(product.model):
            if used is not None and name not in used:
                rewards[name] = RewardStructure()
                continue
            per_row = np.zeros(chain.mdp.n_states)
            per_row[live] = structure(product, name)[chain.row[live]]
            rewards[name] = RewardStructure(choice=per_row)
        return ExplicitModel(mdp=chain.mdp, rewards=rewards, kind="dtmc",
                             source=f"{product.model.source} (episodic form, perceived through "
                                    "noise, under a controller)",
                             default=product.model.reward_set(reward_set))

    def sessions(self, n: int, seed: int) -> tuple[Rounds, np.ndarray]:
        """``n`` sessions drawn from the chain with ``seed``, as the rounds of the model
        itself that the robot perceives (``session.seen``'s states and rows), and the reward
        each round earned (the true state's)."""
        from ..mdp.sampling import Sampler
        chain, seen = self.chain, self.session.seen
        mdp = chain.mdp
        runs = Sampler.of(mdp).runs(np.arange(mdp.n_states), n, seed, mdp.initial, chain.over,
                                    seen.horizon, mdp.gamma, record=True)
        assert runs.row is not None and runs.entry is not None and runs.session is not None \
            and runs.step is not None
        obs = self.session.observation
        product = self.session.product.mdp
        state = chain.state[runs.row]
        position = chain.row[runs.row] - product.row_start[state]
        seen_state = obs[state]
        rounds = Rounds(session=runs.session, step=runs.step, state=seen_state,
                        row=seen.mdp.row_start[seen_state] + position, entry=runs.entry,
                        next_state=obs[chain.state[mdp.indices[runs.entry]]])
        return rounds, mdp.entry_reward[runs.entry]
