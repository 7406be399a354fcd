"""How the robot perceives the PwD: P(perceived state | true state), the ``[perception]``
section of a model file.

::

    [perception]
    emotion = 0.8                                  # an accuracy: P(the true level); the rest
                                                   # spread evenly over the other levels
    confusion = [[0.9, 0.1], [0.25, 0.75]]         # a matrix: per true level (in level order)
                                                   # P(perceived level), in level order
    relevance = {NR = [0.9, 0.1, 0.0], IR = [0.1, 0.8, 0.1], RR = [0.0, 0.1, 0.9]}
                                                   # the same, the rows named by level

A factor not named is perceived exactly. The factors are perceived independently:
``P(o | s) = prod_f C_f[s_f, o_f]``. Instead of the factors, ``[perception.states]`` may give
one row per state over all states (``"NR-Neu-No" = [ ... ]``, in state order), for errors that
are not independent. The trigger kind is known to the robot (it chose or was told the
trigger) and is never perceived with error; with trigger kinds the matrix is over the
factors' states, the same under every kind.

No section, or identity matrices, is a robot that sees the PwD's state exactly. What a
perceived state changes in a session is said in :mod:`rtplan.perception`.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType

import numpy as np

from .fields import ROW_SUM_TOLERANCE, Fields, kind
from .kinds import TRIGGER
from .space import Space

STATES = "states"       # the key of the full matrix over states


@dataclass(frozen=True, eq=False)
class Perception:
    """P(perceived | true) over the factors' states (see the module docstring); read-only.

    Attributes
    ----------
    matrix : ndarray, shape (S, S)
        ``matrix[s, o]``: the probability that the robot perceives state o when the PwD is in
        state s (S: the factors' states, without the trigger kind).
    factors : mapping str -> ndarray, shape (L, L)
        Each factor's confusion matrix where the perception is given per factor (every
        factor, identity where not named); empty for a matrix over states.
    """

    matrix: np.ndarray
    factors: Mapping[str, np.ndarray]

    @property
    def exact(self) -> bool:
        """Whether the robot perceives every state exactly (the identity)."""
        return bool(np.array_equal(self.matrix, np.eye(self.matrix.shape[0])))

    def accuracy(self) -> dict[str, float]:
        """Per factor, the share of true levels perceived right, averaged over the levels
        (empty for a matrix over states)."""
        return {name: float(np.mean(np.diag(c))) for name, c in self.factors.items()}

    def with_factors(self, space: Space, matrices: Mapping[str, np.ndarray]) -> Perception:
        """This perception with some factors' matrices replaced (``matrices``: factor name ->
        (L, L) matrix; see :func:`accuracy_matrix`). Raises ``ValueError`` for a matrix over
        states, or an unknown factor."""
        if not self.factors:
            raise ValueError("the perception is a matrix over states, not per factor")
        for name in matrices:
            if name not in self.factors:
                raise ValueError(f"{name!r} is not a perceived factor (factors: "
                                 f"{', '.join(self.factors)})")
        return per_factor(space, {**self.factors, **matrices})


def with_accuracies(space: Space, given: Perception | None, text: str,
                    option: str = "accuracy") -> Perception:
    """``given`` (default: exact) with each factor of ``text`` (``FACTOR=A,...``) perceived
    with accuracy A (:func:`accuracy_matrix`). Raises OptionError naming the fault."""
    from ..mdp.errors import OptionError
    names = {f.name: len(f.levels) for f in space.factors}
    given = given or exact_perception(space)
    matrices = {}
    for part in text.split(","):
        name, eq, value = part.partition("=")
        name = name.strip()
        if not eq or name not in names:
            raise OptionError(option, text, f"{part.strip()!r}: give FACTOR=A with a factor "
                              f"of the model ({', '.join(names)})")
        try:
            matrices[name] = accuracy_matrix(names[name], float(value))
        except ValueError as exc:
            raise OptionError(option, text, f"{name}: {exc}") from None
    if not given.factors:
        raise OptionError(option, text, "the model's perception is a matrix over states "
                          "([perception.states]), not per factor")
    try:
        return per_factor(space, {**given.factors, **matrices})
    except ValueError as exc:
        raise OptionError(option, text, str(exc)) from None


def accuracy_matrix(n_levels: int, accuracy: float) -> np.ndarray:
    """The confusion matrix of one accuracy: ``accuracy`` on the diagonal, the rest spread
    evenly over the other levels. Raises ``ValueError`` outside [0, 1] (or below 1 for a
    factor of one level)."""
    if not 0.0 <= accuracy <= 1.0:
        raise ValueError(f"an accuracy lies in [0, 1], not {accuracy!r}")
    if n_levels == 1:
        if accuracy != 1.0:
            raise ValueError("a factor of one level is always perceived right (accuracy 1)")
        return np.ones((1, 1))
    off = (1.0 - accuracy) / (n_levels - 1)
    return np.where(np.eye(n_levels, dtype=bool), accuracy, off)


def exact_perception(space: Space) -> Perception:
    """The robot that sees every factor exactly."""
    return per_factor(space, {})


def per_factor(space: Space, matrices: Mapping[str, np.ndarray]) -> Perception:
    """The perception of independent factors (``matrices``: factor -> (L, L); identity for
    any factor not given) over ``space`` (the factors' states). Raises ``ValueError`` where
    the space lists a subset of the combinations and the errors lead out of it."""
    levels = space.levels
    full = {f.name: np.asarray(matrices.get(f.name, np.eye(len(f.levels))), dtype=float)
            for f in space.factors}
    matrix = np.ones((space.n_states, space.n_states))
    for i, f in enumerate(space.factors):
        matrix *= full[f.name][levels[:, i][:, None], levels[:, i][None, :]]
    lost = 1.0 - matrix.sum(axis=1)
    if (np.abs(lost) > ROW_SUM_TOLERANCE).any():
        s = int(np.argmax(np.abs(lost)))
        raise ValueError(f"the model lists a subset of its factors' combinations, and in "
                         f"state {space.names[s]!r} the factors' errors perceive one it does "
                         f"not list with probability {float(lost[s]):.3g}; give "
                         "[perception.states] instead")
    for a in (matrix, *full.values()):
        a.setflags(write=False)
    return Perception(matrix=matrix, factors=MappingProxyType(full))


def read_perception(f: Fields, section: dict, space: Space) -> Perception:
    """``[perception]`` over ``space`` (the factors' states, without the trigger kind)."""
    names = [factor.name for factor in space.factors]
    f.only(section, {*names, TRIGGER, STATES}, "perception")
    if TRIGGER in section:
        f.fail(f"perception.{TRIGGER}", "the trigger kind is known to the robot (it chose or "
               "was told it); perception errors are for the factors")
    if STATES in section:
        given = sorted(set(section) & set(names))
        if given:
            f.fail(f"perception.{given[0]}", "give the factors' matrices or "
                   "[perception.states], not both")
        return _read_states(f, f.table(section, STATES, f"perception.{STATES}"), space)
    matrices = {}
    for factor in space.factors:
        if factor.name in section:
            matrices[factor.name] = _read_factor(f, section[factor.name],
                                                 f"perception.{factor.name}", factor.levels)
    try:
        return per_factor(space, matrices)
    except ValueError as exc:
        f.fail("perception", str(exc))


def _read_factor(f: Fields, value, entry: str, levels: tuple[str, ...]) -> np.ndarray:
    """One factor's matrix: an accuracy, a list of rows, or rows named by level."""
    L = len(levels)
    if isinstance(value, int | float) and not isinstance(value, bool):
        try:
            return accuracy_matrix(L, f.number(value, entry))
        except ValueError as exc:
            f.fail(entry, str(exc))
    if isinstance(value, dict):
        f.only(value, set(levels), entry)
        missing = [level for level in levels if level not in value]
        if missing:
            f.fail(f"{entry}.{missing[0]}", "missing row (every true level has one)")
        return np.array([f.probability_row(value[level], L, f"{entry}.{level}")
                         for level in levels])
    if isinstance(value, list):
        if len(value) != L:
            f.fail(entry, f"has {len(value)} rows, expected {L} (one per true level: "
                   f"{', '.join(levels)})")
        return np.array([f.probability_row(row, L, f"{entry}[{i}]")
                         for i, row in enumerate(value)])
    f.fail(entry, f"must be an accuracy, a matrix (an array of rows) or rows named by level, "
           f"not {kind(value)}")


def _read_states(f: Fields, table: dict, space: Space) -> Perception:
    names = space.names
    f.only(table, set(names), f"perception.{STATES}")
    rows = []
    for name in names:
        entry = f"perception.{STATES}.{name}"
        if name not in table:
            f.fail(entry, "missing row (every state has one)")
        rows.append(f.probability_row(table[name], len(names), entry))
    matrix = np.array(rows)
    matrix.setflags(write=False)
    return Perception(matrix=matrix, factors=MappingProxyType({}))
