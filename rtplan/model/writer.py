"""Writing a model as an explicit-form model file (:func:`to_explicit_toml`)."""

from __future__ import annotations

import numpy as np

from .pwd_model import CHOICE_OUTCOMES, CONFUSION_LABELS, EMOTION_LABELS, RELEVANCE_LABELS, PwdModel


def to_explicit_toml(model: PwdModel) -> str:
    """The model as an explicit-form model file: loads back to identical tables (floats are
    written with ``repr``, which round-trips exactly)."""
    q = _toml_string
    lines = ["# Explicit form of model " + q(model.name) + ", written by `rtplan model explicit`",
             f"# from {model.source}" + (f" (family {model.family})" if model.family else "") + ".",
             "", "[model]", f"name = {q(model.name)}", f"description = {q(model.description)}",
             "", "[space]",
             "states = [" + ", ".join(q(s.name) for s in model.states) + "]",
             f"initial = {q(model.states[model.initial].name)}",
             "actions = [" + ", ".join(q(a) for a in model.actions) + "]",
             f"forced_action = {q(model.forced_action)}", ""]
    lines += _rows_by_action(model, "transitions.table", model.transitions,
                             lambda p: repr(float(p)))
    outcomes = CHOICE_OUTCOMES
    lines.append("[choice.per_state]")
    for s, state in enumerate(model.states):
        lines.append(f"{q(state.name)} = {{" + ", ".join(
            f"{o} = {float(model.choice[s, i])!r}" for i, o in enumerate(outcomes)) + "}")
    lines += ["", "[rewards]",
              f"emotion = {_inline(EMOTION_LABELS, model.emotion_reward)}",
              f"confusion = {_inline(CONFUSION_LABELS, model.confusion_reward)}",
              f"stop_reward = {model.stop_reward!r}", f"default = {q(model.default_reward)}", ""]
    for set_name, table in model.relevance_reward.items():
        lines.append(f"[rewards.relevance.{q(set_name)}]")
        for action, row in zip((*model.actions, model.forced_action), table, strict=True):
            lines.append(f"{action} = {{" + ", ".join(
                f"{k} = {float(v)!r}" for k, v in zip(RELEVANCE_LABELS, row, strict=True)) + "}")
        lines.append("")
    ep = model.episode
    lines += ["[episode]", f"max_rounds = {ep.max_rounds}", f"max_triggers = {ep.max_triggers}",
              f"choice_after = {ep.choice_after}", f"gamma = {ep.gamma!r}", ""]
    if model.posterior is not None:
        lines += _posterior_lines(model)
    return "\n".join(lines)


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
