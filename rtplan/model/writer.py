"""Writing a model as an explicit-form model file (:func:`to_explicit_toml`)."""

from __future__ import annotations

import numpy as np

from .pwd_model import CHOICE_OUTCOMES, PwdModel
from .space import PAPER_CHANGE_TO


def to_explicit_toml(model: PwdModel, written_by: str = "rtplan model explicit",
                     origin: str | None = None) -> str:
    """The model as an explicit-form model file: loads back to identical tables (floats are
    written with ``repr``, which round-trips exactly). A model in the paper's implicit space
    keeps that form; any other writes its factors, and its rules as listed states. The
    header names the command that wrote it (``written_by``) and what from (``origin``,
    default the model's source)."""
    q = _toml_string
    implicit = model.good_measure == "rr"      # read without factors and rules (paper's)
    kinds = model.kinds
    base = model.factor_space                                   # the space the file lists
    offset = kinds.first * base.n_states if kinds is not None else 0
    lines = [f"# Explicit form of model {q(model.name)}, written by `{written_by}`",
             f"# from {origin or model.source}"
             + (f" (family {model.family})" if model.family else "") + ".",
             "", "[model]", f"name = {q(model.name)}", f"description = {q(model.description)}",
             "", "[space]"]
    if not implicit:
        lines.append("factors = {" + ", ".join(
            f"{f.name} = [" + ", ".join(q(level) for level in f.levels) + "]"
            for f in base.factors) + "}")
    change_to = base.states[model.change_to - offset].name
    lines += ["states = [" + ", ".join(q(s.name) for s in base.states) + "]",
              f"initial = {q(base.states[model.initial - offset].name)}"]
    if not implicit or change_to != PAPER_CHANGE_TO:
        lines.append(f"change_to = {q(change_to)}")
    lines += ["actions = [" + ", ".join(q(a) for a in model.actions) + "]",
              f"forced_action = {q(model.forced_action)}", ""]
    if not implicit:
        lines += _rules_lines(model)
    if kinds is None:
        lines += _rows_by_action(model, "transitions.table", model.transitions,
                                 lambda p: repr(float(p)))
    else:
        lines += _kind_lines(model)
    outcomes = CHOICE_OUTCOMES
    lines.append("[choice.per_state]")
    for s, state in enumerate(model.states):
        lines.append(f"{q(state.name)} = {{" + ", ".join(
            f"{o} = {float(model.choice[s, i])!r}" for i, o in enumerate(outcomes)) + "}")
    lines += ["", *_reward_lines(model)]
    ep = model.episode
    lines += ["[episode]", f"max_rounds = {ep.max_rounds}", f"max_triggers = {ep.max_triggers}",
              f"choice_after = {ep.choice_after}", f"gamma = {ep.gamma!r}", ""]
    if model.posterior is not None:
        lines += _posterior_lines(model)
    if model.perception is not None:
        lines += _perception_lines(model.perception, base)
    return "\n".join(lines)


def _perception_lines(perception, base) -> list[str]:
    """``[perception]``: each factor's matrix, or the matrix over states."""
    def row(values) -> str:
        return "[" + ", ".join(repr(float(p)) for p in values) + "]"

    if perception.factors:
        return ["[perception]", *(f"{name} = [" + ", ".join(row(r) for r in matrix) + "]"
                                  for name, matrix in perception.factors.items()), ""]
    return ["[perception.states]", *(f"{_toml_string(state.name)} = {row(perception.matrix[s])}"
                                     for s, state in enumerate(base.states)), ""]


def _kind_lines(model: PwdModel) -> list[str]:
    """``[kinds]``, and each kind's own tables (its block of the model's) and the state a
    change to it leads to (its own reward terms are in the model's explicit tables)."""
    kinds = model.kinds
    assert kinds is not None
    q, S = _toml_string, kinds.base.n_states
    lines = ["[kinds]", "names = [" + ", ".join(q(k) for k in kinds.names) + "]",
             f"next = {q(kinds.next)}",
             f"first = {q(kinds.opening or kinds.names[kinds.first])}"]
    for key, per_kind in (("probabilities", kinds.probabilities),
                          ("first_probabilities", kinds.first_probabilities)):
        if per_kind is not None:
            lines.append(f"{key} = {{" + ", ".join(
                f"{k} = {float(p)!r}" for k, p in zip(kinds.names, per_kind, strict=True)) + "}")
    lines.append("")
    for j, name in enumerate(kinds.names):
        block = model.transitions[:, j * S:(j + 1) * S, j * S:(j + 1) * S]
        lines += [f"[kinds.{name}]",
                  f"change_to = {q(kinds.base.states[kinds.change_to[j] - j * S].name)}", ""]
        for a, action in enumerate(model.actions):
            lines.append(f"[kinds.{name}.transitions.table.{action}]")
            lines += [f"{q(state.name)} = [" + ", ".join(repr(float(p)) for p in block[a, s])
                      + "]" for s, state in enumerate(kinds.base.states)]
            lines.append("")
    return lines


def _states_array(model: PwdModel, mask: np.ndarray) -> str:
    return "[" + ", ".join(_toml_string(model.state_names[s]) for s in np.flatnonzero(mask)) + "]"


def _rules_lines(model: PwdModel) -> list[str]:
    """``[rules]`` with every condition as its listed states (exact, whatever it was
    written as) and the clinician rule as one entry per action."""
    lines = ["[rules]"]
    lines += [f"{name} = {_states_array(model, mask)}" for name, mask in model.rules.items()]
    if model.clinician is not None:
        used = list(dict.fromkeys(int(a) for a in model.clinician))
        entries = [f"{{when = {_states_array(model, model.clinician == a)}, "
                   f"do = {_toml_string(model.actions[a])}}}" for a in used[:-1]]
        entries.append(f"{{do = {_toml_string(model.actions[used[-1]])}}}")
        lines.append("clinician = [" + ", ".join(entries) + "]")
    return lines + [""]


def _reward_lines(model: PwdModel) -> list[str]:
    """``[rewards]``: the per-level terms, then per reward set its per-action terms and its
    explicit table."""
    q = _toml_string
    terms, space = model.reward_terms, model.space
    everyone = (*model.actions, model.forced_action)
    with_sets = {f for by_factor in terms.per_action.values() for f in by_factor}
    lines = ["[rewards]"]
    for factor, values in terms.per_level.items():
        levels = space.factors[space.factor(factor)].levels
        if factor not in with_sets:
            lines.append(f"{factor} = {_inline(levels, values)}")
    lines += [f"stop_reward = {model.stop_reward!r}", f"default = {q(model.default_reward)}", ""]
    for factor, values in terms.per_level.items():
        if factor in with_sets:     # its levels in its own table, so that its sets can follow
            levels = space.factors[space.factor(factor)].levels
            lines += [f"[rewards.{factor}]", *(f"{k} = {float(v)!r}"
                                               for k, v in zip(levels, values, strict=True)), ""]
    for set_name, by_factor in terms.per_action.items():
        for factor, table in by_factor.items():
            levels = space.factors[space.factor(factor)].levels
            lines.append(f"[rewards.{factor}.{q(set_name)}]")
            lines += [f"{action} = {_inline(levels, row)}"
                      for action, row in zip(everyone, table, strict=True)]
            lines.append("")
    for set_name, table in terms.tables.items():
        lines.append(f"[rewards.table.{q(set_name)}]")
        lines += [f"{action} = [" + ", ".join(repr(float(v)) for v in row) + "]"
                  for action, row in zip(everyone, table, strict=True)]
        lines.append("")
    return lines


def _posterior_lines(model: PwdModel) -> list[str]:
    """``[posterior]``: what ``rtplan fit`` observed, so that the Dirichlet posterior of every
    row can be rebuilt (:class:`~rtplan.model.pwd_model.Posterior`)."""
    post = model.posterior
    assert post is not None
    q = _toml_string
    lines = ["# Dirichlet posterior of every row: concentration = prior_strength x the prior's",
             "# row + counts, i.e. (prior_strength + the row's count) x the table row above.",
             "[posterior]", f"prior = {q(post.prior)}", f"prior_strength = {post.prior_strength!r}",
             ""]
    lines += _rows_by_action(model, "posterior.counts", post.counts, lambda c: str(int(c)))
    lines.append("[posterior.choice_counts]")
    for s, state in enumerate(model.states):
        lines.append(f"{q(state.name)} = {{" + ", ".join(
            f"{o} = {int(post.choice_counts[s, i])}" for i, o in enumerate(CHOICE_OUTCOMES))
            + "}")
    lines.append("")
    return lines


def _rows_by_action(model: PwdModel, section: str, table: np.ndarray, number) -> list[str]:
    """``[<section>.<action>]`` tables of one row per state, ``table[a, s]`` written by
    ``number`` (the transition tables, the posterior's counts)."""
    lines = []
    for a, action in enumerate(model.actions):
        lines.append(f"[{section}.{action}]")
        for s, state in enumerate(model.states):
            lines.append(f"{_toml_string(state.name)} = ["
                         + ", ".join(number(v) for v in table[a, s]) + "]")
        lines.append("")
    return lines


def _toml_string(text: str) -> str:
    escaped = text.replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n")
    return f'"{escaped}"'


def _inline(labels, values) -> str:
    """``{label = value, ...}`` with each float written so that it reads back exactly."""
    return "{" + ", ".join(f"{k} = {float(v)!r}" for k, v in zip(labels, values, strict=True)) + "}"
