"""A PwD model's episodic form as a PRISM-language MDP program that PRISM and Storm build.

The program keeps the model's structure readable: variables ``t`` (rounds done), ``s`` (the
PwD state, by index; the header lists the names), ``k`` (bad moments in a row), ``m`` (the
memory trigger) and ``e`` (0 in session, 1 stopped, 2 ended); one command per learnable
action and PwD state, and per state for the forced choice. Its semantics is rtplan's
(:mod:`rtplan.pwd.forms`): the action of the last round ends the session (``e'=2``) unless the
PwD stops; a change of trigger at the last one ends it too. Every number is written so that
it reads back exactly. Reward structures: those of :mod:`rtplan.pwd.structures` (each reward set
and its components: the expected reward of each action in each state; ``rounds``; the
good-moment count; ``bad``); labels: ``stopped``, ``ended``, the model's rules, ``<factor>_<level>``
for every level, ``forced``. Where the first trigger's kind is drawn or chosen, a variable ``o``
is 1 in the opening (:class:`rtplan.pwd.forms.Opening`): ``s`` is then the first kind's initial
state, and the opening's commands (``first_...``) take the first round (label ``opening``).
Building it in Storm and checking a property gives rtplan's numbers (``tests/test_prism.py``).
"""

from __future__ import annotations

import numpy as np

from ..model import ChoiceOutcome, PwdModel
from ..pwd.forms import compile_episodic
from ..pwd.structures import structure, structure_names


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
             "  e : [0..2] init 0;   // 0 in session, 1 stopped, 2 ended"]
    opening = model.kinds is not None and model.kinds.opening is not None
    if opening:
        lines.append("  o : [0..1] init 1;   // 1 in the opening, before the first kind")
    lines.append("")
    after = " & o=0" if opening else ""
    for a, action in enumerate(model.actions):
        lines.append(f"  // {action}")
        for s in range(S):
            branches = []
            for j in np.flatnonzero(model.transitions[a, s] > 0):
                k_next = "k+1" if bad[j] else "0"
                branches.append(f"{_num(model.transitions[a, s, j])}:(s'={j})&(k'={k_next})"
                                f"&(t'=t+1)&{last}")
            lines.append(f"  [{action}] e=0 & t<ROUNDS & k<CHOICE_AFTER{after} & s={s} -> "
                         + " + ".join(branches) + f";   // {names[s]}")
    offers = model.offers
    lines.append(f"  // {model.forced_action}: stop, continue, or change the memory trigger"
                 + ("; the robot offers a trigger kind with it" if len(offers) > 1 else ""))
    for forced, offered in zip(offers, model.offered(), strict=True):
        lines += _forced_commands(model, forced, offered, last)
    if opening:
        lines += _opening_commands(model, last)
    lines += ["  [] e>0 -> true;", "endmodule", "",
              'label "stopped" = e=1;', 'label "ended" = e=2;']
    starts = model.kinds.starts(model.initial) if opening and model.kinds is not None else None
    for name, mask in model.masks().items():
        held = np.flatnonzero(mask)
        states = " | ".join(f"s={i}" for i in held) if held.size else "false"
        # the opening has a label where every kind's start has it (its s is the first's)
        apart = starts is not None and mask[model.initial] and not mask[starts].all()
        lines.append(f'label "{name}" = e=0 & ({states}){" & o=0" if apart else ""};')
    lines.append('label "forced" = e=0 & k=CHOICE_AFTER;')
    if opening:
        lines.append('label "opening" = o=1;')
    lines += [""]
    lines += _rewards(model)
    return "\n".join(lines) + "\n"


def _forced_commands(model: PwdModel, forced: str, offered: int | None, last: str) -> list[str]:
    """The commands of the forced choice (of one offer, where the robot chooses the kind)."""
    lines = []
    to_pwd, to_prob = model.change_distribution(offered)
    for s in range(model.n_states):
        stop, cont, change = (model.choice[s, o] for o in (ChoiceOutcome.STOP,
                                                          ChoiceOutcome.CONTINUE,
                                                          ChoiceOutcome.CHANGE))
        for last_trigger in (False, True):
            branches = []
            if stop > 0:
                branches.append(f"{_num(stop)}:(e'=1)&(t'=t+1)")
            if cont > 0:
                branches.append(f"{_num(cont)}:(k'=1)&(t'=t+1)&{last}")
            if change > 0 and last_trigger:
                branches.append(f"{_num(change)}:(e'=2)&(t'=t+1)")
            elif change > 0:        # where a change leads (one state, or one per kind drawn)
                branches += [f"{_num(change * q)}:(s'={target})&(k'=0)&(m'=m+1)&(t'=t+1)"
                             f"&{last}" for target, q in zip(to_pwd[s], to_prob[s], strict=True)
                             if change * q > 0]
            guard = "m=TRIGGERS" if last_trigger else "m<TRIGGERS"
            lines.append(f"  [{forced}] e=0 & t<ROUNDS & k=CHOICE_AFTER & {guard} & s={s} -> "
                         + " + ".join(branches) + ";")
    return lines


def _opening_commands(model: PwdModel, last: str) -> list[str]:
    """The opening's commands: each of its rows (:class:`rtplan.pwd.forms.Opening`) as the
    compiled kernel has it, its targets written as the variables they set."""
    aug = compile_episodic(model)
    mdp, opening = aug.mdp, aug.opening
    assert opening is not None
    lines = ["  // the opening: the first round, with the first kind "
             + ("drawn" if opening.drawn else "chosen")]
    for r in range(mdp.row_start[opening.state], mdp.row_start[opening.state + 1]):
        lo, hi = mdp.indptr[r], mdp.indptr[r + 1]
        branches = [f"{_num(p)}:(s'={aug.pwd[y]})&(k'={aug.k[y]})&(t'=t+1)&(o'=0)&{last}"
                    for y, p in zip(mdp.indices[lo:hi], mdp.data[lo:hi], strict=True) if p > 0]
        lines.append(f"  [{mdp.action_names[mdp.row_action[r]]}] o=1 -> "
                     + " + ".join(branches) + ";")
    return lines


def _rewards(model: PwdModel) -> list[str]:
    """The reward structures: per action and PwD state, the expected one-step value (the
    compiled kernel's row of that action at k and trigger 1), as in
    :mod:`rtplan.pwd.exported`."""
    out = []
    K = model.episode.choice_after
    names = structure_names(model)
    base = compile_episodic(model, names[0])
    everyone = (*model.actions, *model.offers)         # the row actions, in order
    M = model.episode.max_triggers

    def value(per_row: np.ndarray, a: int, s: int, k: int, m: int) -> float:
        x = base.state(s, k, m)
        rows = np.arange(base.mdp.row_start[x], base.mdp.row_start[x + 1])
        return float(per_row[rows[base.mdp.row_action[rows] == a][0]])

    for name in names:
        per_row = structure(base, name)
        out.append(f'rewards "{name}"')
        if not per_row.any():       # PRISM's grammar needs one item; Storm's parser too
            out.append("  true : 0;")
        for a, action in enumerate(everyone):
            forced = a >= model.n_actions
            guard = "k=CHOICE_AFTER" if forced else "k<CHOICE_AFTER"
            for s in range(model.n_states):
                here = value(per_row, a, s, K if forced else 0, 1)
                last = value(per_row, a, s, K, M) if forced else here
                # the choice at the last trigger ends the session where a change would go on
                cases = [("", here)] if last == here else \
                    [(" & m<TRIGGERS", here), (" & m=TRIGGERS", last)]
                out += [f"  [{action}] e=0 & {guard} & s={s}{trigger} : {_num(v)};"
                        for trigger, v in cases if v != 0]
        if base.opening is not None:
            op = base.opening.state
            for r in range(base.mdp.row_start[op], base.mdp.row_start[op + 1]):
                if per_row[r] != 0:
                    out.append(f"  [{base.mdp.action_names[base.mdp.row_action[r]]}] o=1 : "
                               f"{_num(per_row[r])};")
        out += ["endrewards", ""]
    return out
