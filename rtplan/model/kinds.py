"""Memory triggers of different kinds (photographs, music, video), each with its own dynamics
(the ``[kinds]`` section of a model file, read by :mod:`rtplan.model.kind_reader`).

::

    [kinds]
    names = ["photo", "music", "video"]
    next = "robot"            # which kind a change of trigger brings: "robot" (the robot
                              # chooses which to offer with the choice), "cycle" (the next
                              # name, after the last the first) or "drawn" (with the
                              # probabilities)
    first = "photo"           # the kind of the first trigger: a name (default: the first),
                              # "robot" (the robot chooses it with its first prompt) or
                              # "drawn" (with first_probabilities, default probabilities)
    probabilities = {photo = 0.5, music = 0.3, video = 0.2}     # for "drawn"
    first_probabilities = {photo = 0.2, music = 0.8, video = 0.0}   # for first = "drawn"

    [kinds.photo.transitions]         # every kind: its tables, in any of the three forms
    family = "yuan2021"               # of [transitions] (here a family with its own knobs)
    [kinds.photo.transitions.knobs]
    ...
    [kinds.music]
    change_to = "NR-Pos-No"           # optional: the state a change to this kind leads to
    [kinds.music.transitions]
    csv = "music.csv"
    [kinds.music.rewards]             # optional: reward terms added while this kind is on
    emotion = {Neg = -4.0, Neu = 1.0, Pos = 3.0}

The kind is part of the PwD state: the model's space is the factors' space times a factor
``trigger`` whose levels are the kinds (state ``NR-Neu-No-music``, label ``trigger_music``),
listed kind by kind. The PwD keeps the kind while the trigger lasts; under kind j the
transitions are kind j's tables (a block-diagonal table over the whole space), and a change
of trigger to kind j' leads to ``(change_to of j', j')``. The rules and rewards of the model are
over the whole space, so they may name ``trigger`` too.

Where the first kind is drawn or chosen, the session opens in a state of its own, the
*opening* (:class:`rtplan.pwd.forms.Opening`): its first round is that of the initial state
under the kind drawn (the robot knows the kind before it prompts) or chosen together with the
first prompt. No round passes before it, so values, rounds and step bounds count as with a
given first kind. A kind may be offered again; "no kind twice" (the kinds used as part of the
state) is not supported.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .space import Factor, Space, State

TRIGGER = "trigger"            # the factor the kinds make
NEXT = ("cycle", "drawn", "robot")      # how the next kind is found
OPENINGS = ("drawn", "robot")           # how the first kind is found, other than given
OPENING_PREFIX = "first_"               # the opening's choice labels begin so


@dataclass(frozen=True, eq=False)
class Kinds:
    """The trigger kinds of a model (see the module docstring).

    Attributes
    ----------
    names : tuple of str
    next : str
        ``robot``, ``cycle`` or ``drawn``.
    first : int
        The kind of the first trigger where it is given; where it is drawn or chosen, 0 (the
        kind of the model's ``initial`` state index).
    probabilities : ndarray, shape (J,), or None
        For ``drawn``: the probability of each kind at a change.
    opening : str or None
        How the first kind is found where it is not given: ``drawn`` or ``robot``.
    first_probabilities : ndarray, shape (J,), or None
        For an opening ``drawn``: the probability of each kind being the first.
    change_to : ndarray of int, shape (J,)
        Per kind, the model's state (an index into the whole space) a change to it leads to.
    base : Space
        The factors' space without the kind.
    families : tuple of (str or None, tuple of (str, float))
        Per kind, the family its tables come from and its knobs (name, value).
    """

    names: tuple[str, ...]
    next: str
    first: int
    probabilities: np.ndarray | None
    change_to: np.ndarray
    base: Space
    families: tuple[tuple[str | None, tuple[tuple[str, float], ...]], ...]
    opening: str | None = None
    first_probabilities: np.ndarray | None = None

    @property
    def n_kinds(self) -> int:
        return len(self.names)

    def of_states(self, n_base: int) -> np.ndarray:
        """The kind of every state of the whole space (kind-major order)."""
        return np.repeat(np.arange(self.n_kinds), n_base)

    def starts(self, initial: int) -> np.ndarray:
        """Per kind, the initial state under it (``initial``: the model's, of kind
        :attr:`first`)."""
        n = self.base.n_states
        return initial - self.first * n + n * np.arange(self.n_kinds)

    def opening_choices(self, n_actions: int) -> tuple[np.ndarray, np.ndarray]:
        """The rows of the session's opening (:attr:`opening`): per row, the learnable action
        under each kind (shape (O, J), -1 under a kind the row does not take) and each kind's
        probability (shape (O, J)). Chosen by the robot: a row per (kind, action), kind-major,
        the kind's probability 1. Drawn: a row per plan, an action for every kind (the robot
        knows the kind before it prompts; A**J rows, the first kind's action varying
        slowest), the kinds' first probabilities."""
        J, A = self.n_kinds, n_actions
        if self.opening == "robot":
            actions = np.full((J * A, J), -1)
            actions[np.arange(J * A), np.repeat(np.arange(J), A)] = np.tile(np.arange(A), J)
            return actions, (actions >= 0).astype(float)
        assert self.first_probabilities is not None
        plans = np.indices((A,) * J).reshape(J, -1).T
        return plans, np.tile(self.first_probabilities, (plans.shape[0], 1))

    def opening_names(self, actions: tuple[str, ...]) -> tuple[str, ...]:
        """The choice labels of the opening's rows (:meth:`opening_choices`):
        ``first_<kind>_<action>`` where the robot chooses, ``first_<action>_<action>...``
        (one per kind, in order) where the kind is drawn."""
        plans, _ = self.opening_choices(len(actions))
        if self.opening == "robot":
            kind = (plans >= 0).argmax(axis=1)
            return tuple(f"{OPENING_PREFIX}{self.names[j]}_{actions[plans[i, j]]}"
                         for i, j in enumerate(kind))
        return tuple(OPENING_PREFIX + "_".join(actions[a] for a in plan) for plan in plans)

    def opening_rows(self, n_actions: int) -> int:
        """How many rows the opening has (0 for a given first kind)."""
        if self.opening is None:
            return 0
        return self.n_kinds * n_actions if self.opening == "robot" else \
            n_actions ** self.n_kinds

    @property
    def robot_chooses(self) -> bool:
        """Whether the robot chooses the kind it offers with the choice."""
        return self.next == "robot"

    def change_distribution(self, offered: int | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Per state of the whole space, where a change of trigger leads: targets and
        probabilities, each shape (S, W) (W = 1 for ``cycle`` and for the kind ``offered``
        when the robot chooses, the number of kinds for ``drawn``)."""
        J, n = self.n_kinds, self.base.n_states
        current = self.of_states(n)
        if self.next == "robot":
            if offered is None and J == 1:      # a choice of one: that kind
                offered = 0
            if offered is None:
                raise ValueError("the robot chooses the kind: say which is offered")
            return np.full((J * n, 1), self.change_to[offered]), np.ones((J * n, 1))
        if self.next == "cycle":
            return self.change_to[(current + 1) % J][:, None], np.ones((J * n, 1))
        assert self.probabilities is not None
        return (np.tile(self.change_to, (J * n, 1)),
                np.tile(self.probabilities, (J * n, 1)))


def whole_space(base: Space, names: tuple[str, ...]) -> Space:
    """The factors' space times the kinds, listed kind by kind."""
    factors = (*base.factors, Factor(TRIGGER, names))
    states = tuple(State(f"{s.name}-{k}", (*s.levels, j))
                   for j, k in enumerate(names) for s in base.states)
    return Space(factors, states)
