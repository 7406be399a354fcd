"""The PwD state space of Yuan et al. (2021): response relevance x emotion x confusion.

A PwD state is a triple in the paper's index form ``[rel, emo, conf]`` with rel 0=NR, 1=IR, 2=RR;
emo -1=Neg, 0=Neu, 1=Pos; conf 0=No, 1=Yes. Its name joins the three labels: ``NR-Neu-No``.
``CANONICAL`` lists the 18 states relevance-major, then emotion, then confusion.
"""

from __future__ import annotations

import re
from typing import NamedTuple

import numpy as np

RELEVANCE = ("NR", "IR", "RR")
EMOTION = ("Neg", "Neu", "Pos")      # emo index -1, 0, 1
CONFUSION = ("No", "Yes")

_NAME = re.compile(r"^(NR|IR|RR)-(Neg|Neu|Pos)-(No|Yes)$")
_INDEX = re.compile(r"^\[\s*([0-2])\s*,\s*(-1|0|1)\s*,\s*([01])\s*\]$")


class PwdState(NamedTuple):
    """One PwD state in the paper's index form."""

    rel: int   # 0 NR, 1 IR, 2 RR
    emo: int   # -1 Neg, 0 Neu, 1 Pos
    conf: int  # 0 No, 1 Yes

    @property
    def name(self) -> str:
        """The state's name, e.g. ``NR-Neu-No``."""
        return f"{RELEVANCE[self.rel]}-{EMOTION[self.emo + 1]}-{CONFUSION[self.conf]}"

    @property
    def index_form(self) -> str:
        """The paper's index form as text, e.g. ``[0, 0, 0]``."""
        return f"[{self.rel}, {self.emo}, {self.conf}]"

    @property
    def bad(self) -> bool:
        """A "bad moment" (Section 2): see :func:`is_bad`."""
        return bool(is_bad(self.emo, self.conf))

    @classmethod
    def parse(cls, value) -> PwdState:
        """Read a state from its name (``"NR-Neu-No"``), its index form as text
        (``"[0, 0, 0]"``) or as a list ``[0, 0, 0]``. Raises ``ValueError`` otherwise."""
        if isinstance(value, list | tuple) and len(value) == 3 \
                and all(isinstance(v, int) and not isinstance(v, bool) for v in value):
            rel, emo, conf = value
            if rel in (0, 1, 2) and emo in (-1, 0, 1) and conf in (0, 1):
                return cls(rel, emo, conf)
        elif isinstance(value, str):
            if m := _NAME.match(value):
                return cls(RELEVANCE.index(m[1]), EMOTION.index(m[2]) - 1, CONFUSION.index(m[3]))
            if m := _INDEX.match(value):
                return cls(int(m[1]), int(m[2]), int(m[3]))
        raise ValueError(f"{value!r} is not a PwD state (a name like 'NR-Neu-No' or an index "
                         "form [rel, emo, conf] with rel in 0..2, emo in -1..1, conf in 0..1)")


CANONICAL: tuple[PwdState, ...] = tuple(
    PwdState(rel, emo, conf) for rel in range(3) for emo in (-1, 0, 1) for conf in range(2))
RESET = PwdState(0, 0, 0)  # NR-Neu-No: the initial state and the state after a change of trigger


def is_bad(emo, conf):
    """The paper's "bad moment" (Section 2): negative emotion or confusion. ``emo`` and ``conf``
    are index-form values, scalars or arrays; the one place the rule is written."""
    return (np.asarray(emo) == -1) | (np.asarray(conf) == 1)


class Factors(NamedTuple):
    """The index-form parts of a list of states, as int arrays of the list's length."""

    rel: np.ndarray
    emo: np.ndarray
    conf: np.ndarray

    @property
    def bad(self) -> np.ndarray:
        """Which states are bad moments (:func:`is_bad`)."""
        return is_bad(self.emo, self.conf)


def factors(states) -> Factors:
    """The relevance, emotion and confusion arrays of ``states`` (a sequence of PwdState)."""
    table = np.array([(s.rel, s.emo, s.conf) for s in states], dtype=int).reshape(-1, 3)
    return Factors(table[:, 0], table[:, 1], table[:, 2])
