"""Section 2 of Yuan et al. (2021) as predicates over a model's transition tables.

Each check returns the list of places where a statement fails ("action / state: why"), empty
when it holds in every state. They apply to any model in the paper's space
(:func:`~rtplan.model.space.paper_factors`) that has the six actions of the paper.

1. ``difficulty``: "as the difficulty level of the prompt increases ... the probabilities of
   the PwD responding relevantly and showing positive emotion will decrease, and the
   probabilities of getting confused will increase" (easy -> moderate -> difficult).
2. ``bad_state``: "When the PwD is in negative emotion or confused, the probabilities of
   relevant response will be smaller" (than in the same state with that part neutral/clear,
   for every action).
3. ``clarify``: "If the PwD gets confused and the robot chooses to repeat or explain on the
   prompt, the probabilities of the PwD responding and showing non-negative emotion will
   increase, with the confusion condition possibly changed" (vs each new prompt; and the
   chance to clear confusion is higher than with a new prompt).
4. ``comfort``: "If the robot chooses to comfort when the PwD is in bad moment, the
   probabilities of relevant response will be increased, with the emotion levels possibly
   changed better" (vs each new prompt).
"""

from __future__ import annotations

from collections.abc import Callable, Iterator

import numpy as np

from .pwd_model import PwdModel
from .space import paper_factors

PROMPTS = ("easy", "moderate", "difficult")
Term = tuple[float, str]    # (margin, the place and what fails there when the margin is <= 0)


def _marginals(model: PwdModel):
    rel, emo, conf = paper_factors(model.space)
    P = model.transitions
    return {
        "rr": P[:, :, rel == 2].sum(-1), "responds": P[:, :, rel > 0].sum(-1),
        "pos": P[:, :, emo == 1].sum(-1), "not_neg": P[:, :, emo > -1].sum(-1),
        "confused": P[:, :, conf == 1].sum(-1), "clear": P[:, :, conf == 0].sum(-1),
        "better": (P * (emo[None, None, :] > emo[None, :, None])).sum(-1),
    }


def _act(model: PwdModel, name: str) -> int:
    return model.actions.index(name)


def _difficulty(model: PwdModel) -> Iterator[Term]:
    m = _marginals(model)
    e, mo, d = (_act(model, a) for a in PROMPTS)
    for s, st in enumerate(model.states):
        for key, sign in (("rr", -1), ("pos", -1), ("confused", +1)):
            seq = [m[key][e, s], m[key][mo, s], m[key][d, s]]
            shown = "/".join(f"{x:.4f}" for x in seq)
            for a, b in zip(seq, seq[1:], strict=False):
                yield sign * (b - a), f"{st.name}: P({key}) easy/moderate/difficult = {shown}"


def _bad_state(model: PwdModel) -> Iterator[Term]:
    m = _marginals(model)
    rel, emo, conf = paper_factors(model.space)
    index = {(int(r), int(e), int(c)): i
             for i, (r, e, c) in enumerate(zip(rel, emo, conf, strict=True))}
    for s, st in enumerate(model.states):
        others = []
        if emo[s] == -1:
            others += [index[rel[s], 0, conf[s]], index[rel[s], 1, conf[s]]]
        if conf[s] == 1:
            others.append(index[rel[s], emo[s], 0])
        for other in others:
            for a, action in enumerate(model.actions):
                here, there = m["rr"][a, s], m["rr"][a, other]
                yield there - here, (f"{action} / {st.name}: P(RR) {here:.4f} is not below "
                                     f"{there:.4f} in {model.states[other].name}")


def _clarify(model: PwdModel) -> Iterator[Term]:
    m = _marginals(model)
    conf = paper_factors(model.space).conf
    for s, st in enumerate(model.states):
        if conf[s] != 1:
            continue
        for c in ("repeat", "explain"):
            for p in PROMPTS:
                ci, pi = _act(model, c), _act(model, p)
                for key in ("responds", "not_neg", "clear"):
                    yield m[key][ci, s] - m[key][pi, s], (
                        f"{c} vs {p} / {st.name}: P({key}) {m[key][ci, s]:.4f} "
                        f"is not above {m[key][pi, s]:.4f}")


def _comfort(model: PwdModel) -> Iterator[Term]:
    m = _marginals(model)
    ci = _act(model, "comfort")
    paper = paper_factors(model.space)
    for s, st in enumerate(model.states):
        if not paper.bad[s]:
            continue
        for p in PROMPTS:
            pi = _act(model, p)
            keys = ["rr", "not_neg"] + (["better"] if paper.emo[s] < 1 else [])
            for key in keys:
                yield m[key][ci, s] - m[key][pi, s], (
                    f"comfort vs {p} / {st.name}: P({key}) {m[key][ci, s]:.4f} "
                    f"is not above {m[key][pi, s]:.4f}")


_TERMS = {"difficulty": _difficulty, "bad_state": _bad_state, "clarify": _clarify,
          "comfort": _comfort}


def _failures(name: str) -> Callable[[PwdModel], list[str]]:
    def check(model: PwdModel) -> list[str]:
        return list(dict.fromkeys(place for margin, place in _TERMS[name](model)
                                  if not margin > 0))
    check.__name__ = name
    check.__doc__ = f"Statement {name!r} (see the module docstring): the places where it fails."
    return check


SECTION2 = {name: _failures(name) for name in _TERMS}


def section2(model: PwdModel) -> dict[str, list[str]]:
    """Every Section-2 check: name -> failures."""
    return {name: check(model) for name, check in SECTION2.items()}


def section2_margins(model: PwdModel) -> np.ndarray:
    """Every inequality of every statement as a margin, positive where it holds (in a fixed
    order for a given state and action list): what a calibration keeps above zero."""
    return np.array([margin for terms in _TERMS.values() for margin, _ in terms(model)])
