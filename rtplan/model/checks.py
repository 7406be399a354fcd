"""Section 2 of Yuan et al. (2021) as predicates over a model's transition tables.

Each check returns the list of places where a statement fails ("action / state: why"), empty
when it holds in every state. They apply to any model that has the six actions of the paper.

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

from .data import PwdModel
from .space import PwdState

PROMPTS = ("easy", "moderate", "difficult")


def _marginals(model: PwdModel):
    rel, emo, conf = model.factors
    P = model.transitions
    return {
        "rr": P[:, :, rel == 2].sum(-1), "responds": P[:, :, rel > 0].sum(-1),
        "pos": P[:, :, emo == 1].sum(-1), "not_neg": P[:, :, emo > -1].sum(-1),
        "confused": P[:, :, conf == 1].sum(-1), "clear": P[:, :, conf == 0].sum(-1),
        "better": (P * (emo[None, None, :] > emo[None, :, None])).sum(-1),
    }


def _act(model: PwdModel, name: str) -> int:
    return model.actions.index(name)


def difficulty(model: PwdModel) -> list[str]:
    """Statement 1 (see the module docstring): the places where it fails."""
    m, out = _marginals(model), []
    e, mo, d = (_act(model, a) for a in PROMPTS)
    for s, st in enumerate(model.states):
        for key, sign in (("rr", -1), ("pos", -1), ("confused", +1)):
            seq = [m[key][e, s], m[key][mo, s], m[key][d, s]]
            if not all(sign * (b - a) > 0 for a, b in zip(seq, seq[1:], strict=False)):
                out.append(f"{st.name}: P({key}) easy/moderate/difficult = "
                           + "/".join(f"{x:.4f}" for x in seq))
    return out


def bad_state(model: PwdModel) -> list[str]:
    """Statement 2: the places where it fails."""
    m, out = _marginals(model), []
    index = {st: i for i, st in enumerate(model.states)}
    for s, st in enumerate(model.states):
        others = []
        if st.emo == -1:
            others += [PwdState(st.rel, 0, st.conf), PwdState(st.rel, 1, st.conf)]
        if st.conf == 1:
            others.append(PwdState(st.rel, st.emo, 0))
        for other in others:
            for a, action in enumerate(model.actions):
                if not m["rr"][a, s] < m["rr"][a, index[other]]:
                    out.append(f"{action} / {st.name}: P(RR) {m['rr'][a, s]:.4f} is not below "
                               f"{m['rr'][a, index[other]]:.4f} in {other.name}")
    return out


def clarify(model: PwdModel) -> list[str]:
    """Statement 3: the places where it fails."""
    m, out = _marginals(model), []
    for s, st in enumerate(model.states):
        if st.conf != 1:
            continue
        for c in ("repeat", "explain"):
            for p in PROMPTS:
                ci, pi = _act(model, c), _act(model, p)
                for key in ("responds", "not_neg", "clear"):
                    if not m[key][ci, s] > m[key][pi, s]:
                        out.append(f"{c} vs {p} / {st.name}: P({key}) {m[key][ci, s]:.4f} "
                                   f"is not above {m[key][pi, s]:.4f}")
    return out


def comfort(model: PwdModel) -> list[str]:
    """Statement 4: the places where it fails."""
    m, out = _marginals(model), []
    ci = _act(model, "comfort")
    for s, st in enumerate(model.states):
        if not st.bad:
            continue
        for p in PROMPTS:
            pi = _act(model, p)
            keys = ["rr", "not_neg"] + (["better"] if st.emo < 1 else [])
            for key in keys:
                if not m[key][ci, s] > m[key][pi, s]:
                    out.append(f"comfort vs {p} / {st.name}: P({key}) {m[key][ci, s]:.4f} "
                               f"is not above {m[key][pi, s]:.4f}")
    return out


SECTION2 = {"difficulty": difficulty, "bad_state": bad_state, "clarify": clarify,
            "comfort": comfort}


def section2(model: PwdModel) -> dict[str, list[str]]:
    """Every Section-2 check: name -> failures."""
    return {name: check(model) for name, check in SECTION2.items()}
