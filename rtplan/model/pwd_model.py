"""The PwD model as plain, validated, immutable data (:class:`PwdModel`).

Instances come from :func:`rtplan.model.reader.load_model` (a model file) or from
``dataclasses.replace`` on one; every array is read-only.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field, fields
from enum import IntEnum
from types import MappingProxyType

import numpy as np

from ..mdp.errors import OptionError
from .fields import ROW_SUM_TOLERANCE
from .kinds import Kinds
from .perception import Perception
from .rewards import RewardTerms
from .space import Space, State

__all__ = ["CHOICE_OUTCOMES", "ROW_SUM_TOLERANCE", "ChoiceOutcome", "EpisodeSettings",
           "Posterior", "PwdModel"]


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
    space : Space
        The factors and the PwD states in the model's order; every array below is indexed in
        this order.
    initial : int
        Index of the initial PwD state.
    actions : tuple of str
        The learnable robot actions, indices ``0 .. n_actions-1``; the forced action
        ``forced_action`` has index ``n_actions`` wherever actions are indexed.
    forced_action : str
        The choice offered after ``choice_after`` bad moments in a row.
    transitions : ndarray, shape (n_actions, S, S)
        ``transitions[a, s, s'] = P(s' | s, a)``.
    choice : ndarray, shape (S, 3)
        ``choice[s, o]``: probability of outcome ``o`` (:class:`ChoiceOutcome`) when the choice
        is offered in state ``s``.
    reward_terms : RewardTerms
        The reward's terms per reward set (:mod:`rtplan.model.rewards`).
    default_reward : str
        The reward set used when none is named.
    stop_reward : float
        Reward of the PwD stopping the session.
    episode : EpisodeSettings
    rules : mapping str -> ndarray of bool, shape (S,)
        The model's named conditions (:mod:`rtplan.model.rules`), ``bad`` (a bad moment)
        among them.
    good_rule : str
        The rule counted as a good moment after each learnable action (the paper's: a
        relevant response).
    good_measure : str
        The name of that count (``rr`` in the paper's model, ``good`` otherwise).
    change_to : int
        Index of the state a change of memory trigger puts the PwD in.
    clinician : ndarray of int, shape (S,), or None
        The model's clinician rule: an action index per state.
    kinds : Kinds or None
        The memory-trigger kinds (:mod:`rtplan.model.kinds`), if the model has several: the
        space then holds the kind as its last factor ``trigger``.
    family : str or None
        The parametric family the tables come from, if any.
    knobs : mapping str -> float
        Its knob values.
    posterior : Posterior or None
        For a model fitted to logs: the counts behind its tables.
    perception : Perception or None
        How the robot perceives the PwD (:mod:`rtplan.model.perception`), if the model file
        says; None is a robot that sees the state exactly.
    """

    name: str
    source: str
    description: str
    space: Space
    initial: int
    actions: tuple[str, ...]
    forced_action: str
    transitions: np.ndarray
    choice: np.ndarray
    reward_terms: RewardTerms
    default_reward: str
    stop_reward: float
    episode: EpisodeSettings
    rules: Mapping[str, np.ndarray]
    good_rule: str
    good_measure: str
    change_to: int
    clinician: np.ndarray | None = None
    kinds: Kinds | None = None
    family: str | None = None
    knobs: Mapping[str, float] = field(default_factory=dict)
    posterior: Posterior | None = None
    perception: Perception | None = None

    def __reduce__(self):
        # the read-only views (mappingproxy) do not pickle; a model sent to a worker process
        # is rebuilt from plain dicts, read-only again
        state = {f.name: getattr(self, f.name) for f in fields(self)}
        state["knobs"] = dict(self.knobs)
        state["rules"] = dict(self.rules)
        terms = self.reward_terms
        state["reward_terms"] = (dict(terms.per_level),
                                 {k: dict(v) for k, v in terms.per_action.items()},
                                 dict(terms.tables), terms.sets)
        if self.perception is not None:
            state["perception"] = (self.perception.matrix, dict(self.perception.factors))
        return _rebuild_model, (state,)

    @property
    def states(self) -> tuple[State, ...]:
        """The PwD states, in the model's order."""
        return self.space.states

    @property
    def n_states(self) -> int:
        """Number of PwD states."""
        return self.space.n_states

    @property
    def n_actions(self) -> int:
        """Number of learnable actions."""
        return len(self.actions)

    @property
    def factor_space(self) -> Space:
        """The states of the PwD's factors alone: the space without the trigger kind (the
        space itself where the model has no kinds), as the perception and the file list it."""
        return self.kinds.base if self.kinds is not None else self.space

    @property
    def state_names(self) -> list[str]:
        """The states' names, in the model's order."""
        return self.space.names

    @property
    def reward_sets(self) -> tuple[str, ...]:
        """The reward sets, in the file's order."""
        return self.reward_terms.sets

    def change_distribution(self, offered: int | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Where a change of memory trigger leads, per PwD state.

        Parameters
        ----------
        offered : int or None
            The kind the robot offers with the choice, where it chooses
            (:meth:`offered`); None otherwise.

        Returns
        -------
        targets, probabilities : ndarray, each shape (S, W)
            The states a change leads to from each state, and their probabilities:
            ``change_to`` (W = 1), or with trigger kinds the next kind's
            (:meth:`~rtplan.model.kinds.Kinds.change_distribution`).
        """
        if self.kinds is None:
            return np.full((self.n_states, 1), self.change_to), np.ones((self.n_states, 1))
        return self.kinds.change_distribution(offered)

    def can_move(self) -> np.ndarray:
        """Which transitions a row may put mass on.

        Returns
        -------
        ndarray of bool, shape (S, S)
            ``can_move[s, s']``: everywhere True, or with trigger kinds True within the kind
            (the kind lasts as long as its trigger).
        """
        if self.kinds is None:
            return np.ones((self.n_states, self.n_states), dtype=bool)
        kind = self.kinds.of_states(self.kinds.base.n_states)
        return kind[:, None] == kind[None, :]

    def offered(self) -> tuple[int | None, ...]:
        """The ``offered`` argument of :meth:`change_distribution` for each forced row of a state.

        Returns
        -------
        tuple of int or None
            ``(None,)``, or each kind's index where the robot chooses the kind it offers.
        """
        return tuple(range(len(self.offers))) if len(self.offers) > 1 else (None,)

    @property
    def offers(self) -> tuple[str, ...]:
        """The robot's choices at the forced choice: ``(forced_action,)``, or, where it
        chooses the trigger kind it offers, ``<forced_action>_<kind>`` per kind (the choice
        labels of the forced rows, actions ``n_actions`` onwards)."""
        if self.kinds is None or not self.kinds.robot_chooses:
            return (self.forced_action,)
        return tuple(f"{self.forced_action}_{k}" for k in self.kinds.names)

    def masks(self) -> dict[str, np.ndarray]:
        """Boolean masks over the PwD states, by label.

        Returns
        -------
        dict of str to ndarray of bool, shape (S,)
            The model's rules (``bad`` among them), then ``<factor>_<level>`` for every level.
        """
        return {**self.rules, **self.space.level_labels()}

    def state_index(self, value) -> int:
        """The index of a state.

        Parameters
        ----------
        value : str or sequence of int
            The state's name (``"RR-Neu-No"``), or in the paper's space its index form
            (``[2, 0, 0]``).

        Returns
        -------
        int
            Its index in the model's order.

        Raises
        ------
        ValueError
            If the model has no such state.
        """
        return self.space.index(value)

    def reward_set(self, name: str | None = None) -> str:
        """A reward set of the model, checked to exist.

        Parameters
        ----------
        name : str or None
            The set's name; None is the model's default.

        Returns
        -------
        str
            The name.

        Raises
        ------
        OptionError
            If the model has no such set.
        """
        name = self.default_reward if name is None else name
        if name not in self.reward_sets:
            raise OptionError("reward", name, "the model has no such reward set (it has "
                              f"{', '.join(self.reward_sets)})")
        return name

    def reward_table(self, reward_set: str | None = None) -> np.ndarray:
        """The reward of each action and next state.

        Parameters
        ----------
        reward_set : str or None
            The reward set (default: the model's).

        Returns
        -------
        ndarray, shape (n_actions + 1, S)
            ``R[a, s']``, the sum of the set's terms when action ``a`` leads to ``s'``, the
            forced action last.
        """
        return self.reward_terms.table(self.space, self.reward_set(reward_set),
                                       self.n_actions + 1)

    def reward_components(self, reward_set: str | None = None) -> dict[str, np.ndarray]:
        """The terms of :meth:`reward_table`, by component name.

        Parameters
        ----------
        reward_set : str or None
            The reward set (default: the model's).

        Returns
        -------
        dict of str to ndarray, shape (n_actions + 1, S)
            Each term of the set; they sum to :meth:`reward_table`.
        """
        return self.reward_terms.components(self.space, self.reward_set(reward_set),
                                            self.n_actions + 1)


def _rebuild_model(state: dict) -> PwdModel:
    """The model :meth:`PwdModel.__reduce__` took apart."""
    per_level, per_action, tables, sets = state["reward_terms"]
    state["reward_terms"] = RewardTerms(
        per_level=MappingProxyType(per_level),
        per_action=MappingProxyType({k: MappingProxyType(v) for k, v in per_action.items()}),
        tables=MappingProxyType(tables), sets=sets)
    for table in (state["transitions"], state["choice"], *per_level.values(), *tables.values(),
                  *(a for t in per_action.values() for a in t.values()), *state["rules"].values(),
                  *([state["clinician"]] if state["clinician"] is not None else [])):
        table.setflags(write=False)
    state["knobs"] = MappingProxyType(state["knobs"])
    if state.get("perception") is not None:
        matrix, factors = state["perception"]
        state["perception"] = Perception(matrix=matrix, factors=MappingProxyType(factors))
    state["rules"] = MappingProxyType(state["rules"])
    return PwdModel(**state)
