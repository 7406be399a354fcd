"""An explicit model as model checkers see it: an MDP (or a DTMC, one choice per state) with its
labels, its choice labels and named reward structures, as Storm's sparse models hold them.

A reward structure has a reward per state (earned in every step the model is in the state)
and a reward per choice (earned when the choice is taken), either of which may be absent; one
step's expected reward under choice r in state s is ``state[s] + choice[r]``
(:meth:`RewardStructure.per_row`). Labels and choice labels live on the :class:`MDP`
(``labels``, ``action_names[row_action]``; a row with action -1 has no label).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType

import numpy as np

from .core import MDP

NO_LABEL = "__NOLABEL__"     # Storm's name for a choice without a label


@dataclass(frozen=True, eq=False)
class RewardStructure:
    """Rewards per state and per choice (row); None where the structure has none."""

    state: np.ndarray | None = None
    choice: np.ndarray | None = None

    def per_row(self, mdp: MDP) -> np.ndarray:
        """One step's reward under each row: its state's reward plus its own."""
        out = np.zeros(mdp.n_rows)
        if self.state is not None:
            out += self.state[mdp.row_state]
        if self.choice is not None:
            out += self.choice
        return out


@dataclass(frozen=True, eq=False)
class ExplicitModel:
    """An MDP with named reward structures.

    Attributes
    ----------
    mdp : MDP
        Transitions, labels (``init`` marks the initial state when written out) and choice
        labels.
    rewards : mapping str -> RewardStructure
        In the order a file lists them; the name may be ``""`` (an unnamed structure).
    kind : {"mdp", "dtmc"}
        A DTMC has one choice in every state.
    source : str
        Where the model came from (a file, or how it was made).
    default : str or None
        The structure a nameless ``R=? [...]`` uses; None: the only one, or the unnamed one.
    """

    mdp: MDP
    rewards: Mapping[str, RewardStructure] = field(default_factory=dict)
    kind: str = "mdp"
    source: str = ""
    default: str | None = None

    def __post_init__(self):
        if self.kind not in ("mdp", "dtmc"):
            raise ValueError(f"kind must be 'mdp' or 'dtmc', not {self.kind!r}")
        if self.kind == "dtmc" and np.any(np.diff(self.mdp.row_start) != 1):
            raise ValueError("a DTMC has exactly one choice in every state")
        for name, structure in self.rewards.items():
            for part, size in ((structure.state, self.mdp.n_states),
                               (structure.choice, self.mdp.n_rows)):
                if part is not None and part.shape != (size,):
                    raise ValueError(f"reward structure {name!r} has the wrong length")
        object.__setattr__(self, "rewards", MappingProxyType(dict(self.rewards)))

    def default_reward(self) -> str | None:
        """The structure ``R=? [...]`` uses without a name: ``default`` if set, else the only
        one, else the unnamed one (Storm itself refuses a nameless query where there are
        several); None if none of these exists."""
        if self.default is not None:
            return self.default
        if len(self.rewards) == 1:
            return next(iter(self.rewards))
        return "" if "" in self.rewards else None

    def induced(self, strategy: np.ndarray, source: str = "") -> ExplicitModel:
        """The DTMC a stationary strategy induces: ``strategy`` a row per state (int), or a
        weight per row summing to 1 over each state's rows (a randomised strategy). Labels
        and state rewards are kept; each state's one choice earns the choice rewards of the
        rows it takes, in expectation, and keeps the action label of a deterministic one."""
        strategy = np.asarray(strategy)
        if strategy.dtype.kind == "f":
            mdp = self.mdp.mixture(strategy)

            def taken(choice: np.ndarray) -> np.ndarray:
                return np.add.reduceat(choice * strategy, self.mdp.row_start[:-1])
        else:
            mdp = self.mdp.chain(strategy)

            def taken(choice: np.ndarray) -> np.ndarray:
                return choice[strategy]
        rewards = {name: RewardStructure(
            state=structure.state,
            choice=None if structure.choice is None else taken(structure.choice))
            for name, structure in self.rewards.items()}
        return ExplicitModel(mdp=mdp, rewards=rewards, kind="dtmc",
                             source=source or self.source, default=self.default)

    def choice_label(self, row: int) -> str:
        """The label of a row (:data:`NO_LABEL` where it has none)."""
        action = int(self.mdp.row_action[row])
        names = self.mdp.action_names
        return names[action] if 0 <= action < len(names) else NO_LABEL
