"""A PwD model's episodic form as a PRISM-language MDP program that PRISM and Storm build.

The program keeps the model's structure readable: variables ``t`` (rounds done), ``s`` (the
PwD state, by index; the header lists the names), ``k`` (bad moments in a row), ``m`` (the
memory trigger) and ``e`` (0 in session, 1 stopped, 2 ended); one command per learnable
action and PwD state, and per state for the forced choice. Its semantics is rtplan's
(:mod:`rtplan.pwd.forms`): the action of the last round ends the session (``e'=2``) unless the
PwD stops; a change of trigger at the last one ends it too. Every number is written so that
it reads back exactly. Reward structures: each reward set (the expected reward of each action
in each state), ``rounds``, ``rr`` and ``bad`` (:mod:`rtplan.pwd.exported`); labels:
``stopped``, ``ended``, ``bad``, ``confused``, ``negative``, ``relevant``, ``forced``.
Building it in Storm and checking a property gives rtplan's numbers (``tests/test_prism.py``).
"""

from __future__ import annotations

import numpy as np

from ..model import ChoiceOutcome, PwdModel
from ..pwd.forms import compile_episodic


def _num(x: float) -> str:
    value = float(x) + 0.0
    return repr(value) if value != int(value) else str(int(value))


def to_prism(model: PwdModel) -> str:
    """The episodic form of ``model`` as a PRISM MDP program."""
    ep = model.episode
    S, K, M, T = model.n_states, ep.choice_after, ep.max_triggers, ep.max_rounds
    bad = model.masks()["bad"]
    names = model.state_names
    last = "(e'=(t=ROUNDS-1 ? 2 : 0))"               # the action of the last round ends the session
    lines = [f"// rtplan: model {model.name} ({model.source}), the episodic form",
             "// s: the PwD state, " + ", ".join(f"{i} {n}" for i, n in enumerate(names)),
             "mdp", "", f"const int ROUNDS = {T};   // in a session",
             f"const int CHOICE_AFTER = {K};   // bad moments in a row, then the choice",
             f"const int TRIGGERS = {M};   // memory triggers", "", "module session",
             "  t : [0..ROUNDS] init 0;", f"  s : [0..{S - 1}] init {model.initial};",
             "  k : [0..CHOICE_AFTER] init 0;", "  m : [1..TRIGGERS] init 1;",
             "  e : [0..2] init 0;   // 0 in session, 1 stopped, 2 ended", ""]
    for a, action in enumerate(model.actions):
        lines.append(f"  // {action}")
        for s in range(S):
            branches = []
            for j in np.flatnonzero(model.transitions[a, s] > 0):
                k_next = "k+1" if bad[j] else "0"
                branches.append(f"{_num(model.transitions[a, s, j])}:(s'={j})&(k'={k_next})"
                                f"&(t'=t+1)&{last}")
            lines.append(f"  [{action}] e=0 & t<ROUNDS & k<CHOICE_AFTER & s={s} -> "
                         + " + ".join(branches) + f";   // {names[s]}")
    forced = model.forced_action
    lines.append(f"  // {forced}: stop, continue, or change the memory trigger")
    for s in range(S):
        stop, cont, change = (model.choice[s, o] for o in (ChoiceOutcome.STOP,
                                                          ChoiceOutcome.CONTINUE,
                                                          ChoiceOutcome.CHANGE))
        for last_trigger in (False, True):
            branches = []
            if stop > 0:
                branches.append(f"{_num(stop)}:(e'=1)&(t'=t+1)")
            if cont > 0:
                branches.append(f"{_num(cont)}:(k'=1)&(t'=t+1)&{last}")
            if change > 0:
                branches.append(f"{_num(change)}:(e'=2)&(t'=t+1)" if last_trigger else
                                f"{_num(change)}:(s'={model.reset})&(k'=0)&(m'=m+1)&(t'=t+1)"
                                f"&{last}")
            guard = "m=TRIGGERS" if last_trigger else "m<TRIGGERS"
            lines.append(f"  [{forced}] e=0 & t<ROUNDS & k=CHOICE_AFTER & {guard} & s={s} -> "
                         + " + ".join(branches) + ";")
    lines += ["  [] e>0 -> true;", "endmodule", "",
              'label "stopped" = e=1;', 'label "ended" = e=2;']
    masks = model.masks()
    for name in ("bad", "confused", "negative", "relevant"):
        held = np.flatnonzero(masks[name])
        states = " | ".join(f"s={i}" for i in held) if held.size else "false"
        lines.append(f'label "{name}" = e=0 & ({states});')
    lines += ['label "forced" = e=0 & k=CHOICE_AFTER;', ""]
    lines += _rewards(model)
    return "\n".join(lines) + "\n"


def _rewards(model: PwdModel) -> list[str]:
    """The reward structures: per action and PwD state, the expected one-step reward (the
    compiled kernel's row of that action at k and trigger 1), as in
    :mod:`rtplan.pwd.exported`."""
    out = []
    K = model.episode.choice_after
    sets = list(model.relevance_reward)
    measures = {}
    for name in sets:
        aug = compile_episodic(model, name)
        measures[name] = aug.mdp.reward
    base = compile_episodic(model, sets[0])
    measures["rr"] = base.row_measures["rr"]
    measures["bad"] = base.row_measures["bad"]
    everyone = (*model.actions, model.forced_action)
    for name in (*sets, "rounds", "rr", "bad"):
        out.append(f'rewards "{name}"')
        for a, action in enumerate(everyone):
            k = K if a == model.n_actions else 0
            for s in range(model.n_states):
                if name == "rounds":
                    value = 1.0
                else:
                    x = base.state(s, k, 1)
                    rows = np.arange(base.mdp.row_start[x], base.mdp.row_start[x + 1])
                    row = rows[base.mdp.row_action[rows] == a][0]
                    value = measures[name][row]
                if value != 0:
                    guard = "k=CHOICE_AFTER" if a == model.n_actions else "k<CHOICE_AFTER"
                    out.append(f"  [{action}] e=0 & {guard} & s={s} : {_num(value)};")
        out += ["endrewards", ""]
    return out
