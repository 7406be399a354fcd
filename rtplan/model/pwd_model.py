"""The PwD model as plain, validated, immutable data (:class:`PwdModel`).

Instances come from :func:`rtplan.model.reader.load_model` (a model file) or from
``dataclasses.replace`` on one; every array is read-only.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field, fields
from enum import IntEnum
from functools import cached_property
from types import MappingProxyType

import numpy as np

from ..mdp.errors import OptionError
from .space import RESET, Factors, PwdState, factors

ROW_SUM_TOLERANCE = 1e-9   # how far a probability row may sum from 1 (nothing is renormalised)
RELEVANCE_LABELS = ("NR", "IR", "RR")
EMOTION_LABELS = ("Neg", "Neu", "Pos")
CONFUSION_LABELS = ("No", "Yes")


class ChoiceOutcome(IntEnum):
    """What the PwD answers when offered the choice; the columns of ``PwdModel.choice``."""

    STOP = 0
    CONTINUE = 1
    CHANGE = 2


CHOICE_OUTCOMES = tuple(o.name.lower() for o in ChoiceOutcome)   # "stop", "continue", "change"


@dataclass(frozen=True)
class EpisodeSettings:
    """How a session runs.

    Attributes
    ----------
    max_rounds : int
        Robot actions per session; afterwards the session is truncated.
    max_triggers : int
        Memory triggers per session; changing past the last ends it.
    choice_after : int
        Bad moments in a row after which the choice is forced.
    gamma : float
        Discount factor, in (0, 1].
    """

    max_rounds: int = 50
    max_triggers: int = 15
    choice_after: int = 2
    gamma: float = 0.95


@dataclass(frozen=True, eq=False)
class Posterior:
    """What a model fitted to session logs (``rtplan fit``) knows of its own uncertainty.

    Each row's Dirichlet posterior has concentration ``prior_strength * prior row + counts``;
    the model's tables hold its mean, so the concentration is also ``(prior_strength +
    counts.sum(-1)) * table row``, for every row with ``prior_strength + counts > 0``.

    Attributes
    ----------
    prior : str
        The prior model's name.
    prior_strength : float
        C: the prior counts as C observations of each row.
    counts : ndarray, shape (n_actions, S, S)
        Observed transitions ``counts[a, s, s']``.
    choice_counts : ndarray, shape (S, 3)
        Observed outcomes of the forced choice per state.
    """

    prior: str
    prior_strength: float
    counts: np.ndarray
    choice_counts: np.ndarray

    def row_concentration(self) -> np.ndarray:
        """Per (action, state) row, shape (n_actions, S): the total concentration
        ``prior_strength + counts`` of its Dirichlet posterior."""
        return self.prior_strength + self.counts.sum(-1)

    def concentration(self, transitions: np.ndarray) -> np.ndarray:
        """The Dirichlet concentration of every entry, given the model's tables."""
        return self.row_concentration()[..., None] * transitions


@dataclass(frozen=True)
class PwdModel:
    """A validated PwD model.

    Attributes
    ----------
    name, source, description : str
        The model's name, the file it was read from, and its description.
    states : tuple of PwdState
        The 18 PwD states in the model's order; every array below is indexed in this order.
    initial : int
        Index of the initial PwD state.
    actions : tuple of str
        The learnable robot actions, indices ``0 .. n_actions-1``; the forced action
        ``forced_action`` has index ``n_actions`` wherever actions are indexed.
    forced_action : str
        The choice offered after ``choice_after`` bad moments in a row.
    transitions : ndarray, shape (n_actions, 18, 18)
        ``transitions[a, s, s'] = P(s' | s, a)``.
    choice : ndarray, shape (18, 3)
        ``choice[s, o]``: probability of outcome ``o`` (:class:`ChoiceOutcome`) when the choice
        is offered in state ``s``.
    emotion_reward, confusion_reward : ndarray, shapes (3,) and (2,)
        Reward components of the next state's emotion (Neg, Neu, Pos) and confusion (No, Yes).
    relevance_reward : mapping str -> ndarray, shape (n_actions + 1, 3)
        Per reward set, the response-relevance component (NR, IR, RR) of each action,
        the forced action last.
    default_reward : str
        The reward set used when none is named.
    stop_reward : float
        Reward of the PwD stopping the session.
    episode : EpisodeSettings
    family : str or None
        The parametric family the tables come from, if any.
    knobs : mapping str -> float
        Its knob values.
    posterior : Posterior or None
        For a model fitted to logs: the counts behind its tables.
    """

    name: str
    source: str
    description: str
    states: tuple[PwdState, ...]
    initial: int
    actions: tuple[str, ...]
    forced_action: str
    transitions: np.ndarray
    choice: np.ndarray
    emotion_reward: np.ndarray
    confusion_reward: np.ndarray
    relevance_reward: Mapping[str, np.ndarray]
    default_reward: str
    stop_reward: float
    episode: EpisodeSettings
    family: str | None = None
    knobs: Mapping[str, float] = field(default_factory=dict)
    posterior: Posterior | None = None

    def __reduce__(self):
        # the read-only views (mappingproxy) do not pickle; a model sent to a worker process
        # is rebuilt from plain dicts, read-only again
        state = {f.name: getattr(self, f.name) for f in fields(self)}
        state["knobs"] = dict(self.knobs)
        state["relevance_reward"] = dict(self.relevance_reward)
        return _rebuild_model, (state,)

    @property
    def n_states(self) -> int:
        """Number of PwD states (18)."""
        return len(self.states)

    @property
    def n_actions(self) -> int:
        """Number of learnable actions."""
        return len(self.actions)

    @property
    def state_names(self) -> list[str]:
        """The states' names, in the model's order."""
        return [s.name for s in self.states]

    @property
    def reset(self) -> int:
        """Index of NR-Neu-No, where a change of memory trigger puts the PwD."""
        return self.states.index(RESET)

    @cached_property
    def factors(self) -> Factors:
        """Relevance, emotion and confusion of each state, as arrays in the model's order."""
        return factors(self.states)

    def masks(self) -> dict[str, np.ndarray]:
        """Boolean masks over the PwD states: ``bad``, ``negative``, ``confused``, ``relevant``."""
        f = self.factors
        return {"bad": f.bad, "negative": f.emo == -1, "confused": f.conf == 1,
                "relevant": f.rel == 2}

    def reward_set(self, name: str | None = None) -> str:
        """The reward set ``name`` (default: the model's), checked to exist.

        Raises
        ------
        OptionError
            If the model has no such set.
        """
        name = self.default_reward if name is None else name
        if name not in self.relevance_reward:
            raise OptionError("reward", name, "the model has no such reward set (it has "
                              f"{', '.join(self.relevance_reward)})")
        return name

    def reward_table(self, reward_set: str | None = None) -> np.ndarray:
        """``R[a, s'] = emotion(s') + confusion(s') + relevance(a, s')``, shape (n_actions+1, 18),
        the forced action last."""
        name = self.reward_set(reward_set)
        f = self.factors
        state_part = self.emotion_reward[f.emo + 1] + self.confusion_reward[f.conf]
        return state_part[None, :] + self.relevance_reward[name][:, f.rel]


def _rebuild_model(state: dict) -> PwdModel:
    """The model :meth:`PwdModel.__reduce__` took apart."""
    for table in (state["transitions"], state["choice"], state["emotion_reward"],
                  state["confusion_reward"], *state["relevance_reward"].values()):
        table.setflags(write=False)
    state["knobs"] = MappingProxyType(state["knobs"])
    state["relevance_reward"] = MappingProxyType(state["relevance_reward"])
    return PwdModel(**state)
