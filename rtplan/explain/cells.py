"""What a readable rule can see: the decision cells of a session, their features, and the tests
a rule search considers.

A rule acts on what a facilitator knows in a round: the PwD's state (each factor of the model,
the trigger kind among them where the model has kinds), ``run`` (the bad moments in a row so
far, 0 .. K-1), ``changes`` (how often the trigger was changed, 0 .. M-1) and ``round`` (1 ..
T). A *cell* is one combination of these; every deciding state of the episodic form in round t
(PwD state, k < K, trigger m) is one cell, so a rule is an action per cell. The cells form a
space in the sense of the rule language (:mod:`rtplan.model.rules`): a rule's conditions are
written over its factors, with the order tests ``run >= 1``, ``round > 20``.

The tests a search considers are binary and axis-aligned, as in dtControl: ``factor = level``
for each level of each model factor (one for a factor of two levels), ``run >= j`` for j = 1 ..
K-1, ``changes >= j`` for j = 1, 2, 4, 8, ... below M, and ``round > j`` for j every
``round_step`` rounds below T. A test that does not split the cells a session can reach, or
splits them as one before did, is left out.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from ..mdp.errors import OptionError
from ..model.rules import condition_mask
from ..model.space import Factor
from ..pwd.forms import EpisodicModel

FEATURES = ("run", "changes", "round")
"""The features of a session beside the model's factors."""


@dataclass(frozen=True, eq=False)
class Cells:
    """The decision cells of an episodic model (see the module docstring).

    Attributes
    ----------
    aug : EpisodicModel
    factors : tuple of Factor
        The model's factors, then ``run``, ``changes`` and ``round``.
    cell_of : ndarray of int, shape (horizon, n_states)
        The cell of each deciding (t, x), -1 elsewhere.
    """

    aug: EpisodicModel
    factors: tuple[Factor, ...]
    cell_of: np.ndarray

    @classmethod
    def of(cls, aug: EpisodicModel) -> Cells:
        """The cells of ``aug``; a model factor named like a session feature is refused."""
        model = aug.model
        clash = [f.name for f in model.space.factors if f.name in FEATURES]
        if clash:
            raise OptionError("model", model.name, f"its factor {clash[0]!r} has the name of a "
                              "session feature a rule tests (run, changes, round)")
        K, M, T = aug.choice_after, model.episode.max_triggers, aug.horizon
        factors = (*model.space.factors, Factor("run", tuple(map(str, range(K)))),
                   Factor("changes", tuple(map(str, range(M)))),
                   Factor("round", tuple(map(str, range(1, T + 1)))))
        deciding = (aug.pwd >= 0) & (aug.k < K)
        per_state = np.where(deciding, ((aug.m - 1) * K + aug.k) * model.n_states + aug.pwd, -1)
        rounds = np.arange(T)[:, None] * (M * K * model.n_states)
        cell_of = np.where(deciding[None, :], rounds + per_state[None, :], -1)
        return cls(aug, factors, cell_of)

    @property
    def shape(self) -> tuple[int, int, int, int]:
        """(T, M, K, S): the cells, slowest first."""
        aug = self.aug
        return (aug.horizon, aug.model.episode.max_triggers, aug.choice_after,
                aug.model.n_states)

    @property
    def n_states(self) -> int:
        """The number of cells (the rule language's name for a space's size)."""
        return int(np.prod(self.shape))

    @cached_property
    def levels(self) -> np.ndarray:
        """Level index of every cell in every factor, shape (n_cells, n_factors)."""
        T, M, K, S = self.shape
        t, m, k, s = (a.ravel() for a in np.indices(self.shape))
        table = np.column_stack([self.aug.model.space.levels[s], k, m, t])
        table.setflags(write=False)
        return table

    @property
    def names(self) -> list[str]:
        return ["-".join(f.levels[i] for f, i in zip(self.factors, row, strict=True))
                for row in self.levels]

    def factor(self, name: str) -> int:
        for i, f in enumerate(self.factors):
            if f.name == name:
                return i
        raise KeyError(name)

    @cached_property
    def reached(self) -> np.ndarray:
        """The cells a session can be in (bool, shape (n_cells,))."""
        live = self.aug.live & (self.cell_of >= 0)
        out = np.zeros(self.n_states, dtype=bool)
        out[self.cell_of[live]] = True
        return out

    def cell_actions(self, per_cell: np.ndarray) -> np.ndarray:
        """Per deciding (t, x), the action ``per_cell`` gives its cell (-1 elsewhere, and
        where it gives -1); shape (horizon, n_states). ``per_cell`` may be (B, n_cells)."""
        per_cell = np.asarray(per_cell)
        picked = per_cell[..., np.maximum(self.cell_of, 0)]
        return np.where(self.cell_of >= 0, picked, -1)


@dataclass(frozen=True)
class Test:
    """One binary test of a rule: its text in the rule language and the cells where it holds."""

    text: str
    feature: str
    holds: np.ndarray

    @property
    def negation(self) -> str:
        """The text of the test's failing: ``f != l``, ``run < j``, ``round <= j``."""
        name, op, level = self.text.split()
        return f"{name} {_NEGATED[op]} {level}"


_NEGATED = {"=": "!=", ">=": "<", ">": "<="}


def candidate_tests(cells: Cells, features: tuple[str, ...] | None = None,
                    round_step: int = 10, every_threshold: bool = False) -> list[Test]:
    """The tests a search considers (see the module docstring), over ``features`` (names of
    the model's factors and of :data:`FEATURES`; default all). With ``every_threshold``, every
    axis-aligned test there is: also ``factor >= level``, ``changes >= j`` for every j and
    ``round > j`` for every round (what an exact representation of a strategy needs)."""
    model = cells.aug.model
    names = [f.name for f in model.space.factors] + list(FEATURES)
    features = tuple(names) if features is None else features
    unknown = [f for f in features if f not in names]
    if unknown:
        raise OptionError("features", ",".join(features), f"unknown feature {unknown[0]!r} "
                          f"(the model's factors and the session's: {', '.join(names)})")
    if round_step < 1:
        raise OptionError("round_step", str(round_step), "must be a whole number of rounds >= 1")
    T, M, K, _ = cells.shape
    texts: list[tuple[str, str]] = []
    for factor in model.space.factors:
        if factor.name in features and len(factor.levels) > 1:
            levels = factor.levels[1:] if len(factor.levels) == 2 else factor.levels
            texts += [(factor.name, f"{factor.name} = {level}") for level in levels]
            if every_threshold:
                texts += [(factor.name, f"{factor.name} >= {level}")
                          for level in factor.levels[1:]]
    if "run" in features:
        texts += [("run", f"run >= {j}") for j in range(1, K)]
    if "changes" in features:
        steps = range(1, M) if every_threshold else 2 ** np.arange(M.bit_length())
        texts += [("changes", f"changes >= {j}") for j in steps if j < M]
    if "round" in features:
        step = 1 if every_threshold else round_step
        texts += [("round", f"round > {j}") for j in range(step, T, step)]
    tests, seen = [], set()
    reached = cells.reached
    for feature, text in texts:
        holds = condition_mask(text, cells)
        on = holds[reached]
        key = on.tobytes()
        if on.all() or not on.any() or key in seen or (~on).tobytes() in seen:
            continue
        seen.add(key)
        tests.append(Test(text, feature, holds))
    return tests
