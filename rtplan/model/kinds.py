"""Memory triggers of different kinds (photographs, music, video), each with its own dynamics
(the ``[kinds]`` section of a model file, read by :mod:`rtplan.model.kind_reader`).

::

    [kinds]
    names = ["photo", "music", "video"]
    next = "robot"            # which kind a change of trigger brings: "robot" (the robot
                              # chooses which to offer with the choice), "cycle" (the next
                              # name, after the last the first) or "drawn" (with the
                              # probabilities)
    first = "photo"           # the kind of the first trigger (default: the first name)
    probabilities = {photo = 0.5, music = 0.3, video = 0.2}     # for "drawn"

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
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .space import Factor, Space, State

TRIGGER = "trigger"            # the factor the kinds make
NEXT = ("cycle", "drawn", "robot")      # how the next kind is found


@dataclass(frozen=True, eq=False)
class Kinds:
    """The trigger kinds of a model (see the module docstring).

    Attributes
    ----------
    names : tuple of str
    next : str
        ``robot``, ``cycle`` or ``drawn``.
    first : int
        The kind of the first trigger.
    probabilities : ndarray, shape (J,), or None
        For ``drawn``: the probability of each kind at a change.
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

    @property
    def n_kinds(self) -> int:
        return len(self.names)

    def of_states(self, n_base: int) -> np.ndarray:
        """The kind of every state of the whole space (kind-major order)."""
        return np.repeat(np.arange(self.n_kinds), n_base)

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
