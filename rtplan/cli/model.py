"""``rtplan model show`` and ``rtplan model explicit``."""

from __future__ import annotations

import argparse

from .common import add_model_option, add_output_file, add_output_options, load, read_line


def add_parser(sub) -> None:
    """Add the subcommand to the subparsers ``sub``."""
    p = sub.add_parser("model", help="inspect a model, or freeze it to the explicit form",
                       description="Inspect or convert a PwD model file.")
    msub = p.add_subparsers(dest="model_command", metavar="SUBCOMMAND",
                            parser_class=type(p))
    msub.required = True
    show = msub.add_parser("show", help="a summary, or the compiled tables with --json",
                           description=(
                               "A summary of the model (space, choice, rewards, episode, "
                               "compiled sizes, Section-2 checks); with --json the full "
                               "tables: states, actions, transitions {action: rows in states "
                               "order}, choice, rewards, episode."))
    add_model_option(show)
    add_output_options(show)
    show.set_defaults(run=run_show)
    exp = msub.add_parser("explicit", help="write the model as an explicit-form model file",
                          description=(
                              "Write the model with explicit transition tables (a parametric "
                              "model frozen for editing by hand); the file loads back to "
                              "identical tables."))
    add_model_option(exp)
    add_output_file(exp, "the model file to write (TOML)")
    add_output_options(exp)
    exp.set_defaults(run=run_explicit)


def model_tables(model) -> dict:
    """Every table of the model, as ``model show --json`` prints it."""
    import numpy as np

    from ..model import paper_factors
    names = model.state_names
    everyone = (*model.actions, model.forced_action)
    space, terms = model.space, model.reward_terms

    def levels(factor: str) -> tuple[str, ...]:
        return space.factors[space.factor(factor)].levels

    rewards: dict = {factor: dict(zip(levels(factor), values, strict=True))
                     for factor, values in terms.per_level.items()}
    rewards.update({"stop_reward": model.stop_reward, "default": model.default_reward})
    for rs, by_factor in terms.per_action.items():
        for factor, table in by_factor.items():
            rewards.setdefault(factor, {})[rs] = {
                a: dict(zip(levels(factor), row, strict=True))
                for a, row in zip(everyone, table, strict=True)}
    if terms.tables:
        rewards["explicit"] = {rs: dict(zip(everyone, table, strict=True))
                               for rs, table in terms.tables.items()}
    rewards["table"] = {rs: dict(zip(everyone, model.reward_table(rs), strict=True))
                        for rs in model.reward_sets}
    out = {
        "read": [model.source], "wrote": [],
        "name": model.name, "source": model.source, "description": model.description,
        "factors": {f.name: list(f.levels) for f in space.factors},
        "states": names}
    if space.is_paper:
        out["state_index_form"] = [[int(r), int(e), int(c)]
                                   for r, e, c in zip(*paper_factors(space), strict=True)]
    out.update({
        "initial": names[model.initial], "change_to": names[model.change_to],
        "actions": list(model.actions), "forced_action": model.forced_action,
        "rules": {name: [names[s] for s in np.flatnonzero(mask)]
                  for name, mask in model.rules.items()},
        "good_rule": model.good_rule,
        "clinician": None if model.clinician is None else
        {n: model.actions[a] for n, a in zip(names, model.clinician, strict=True)},
        "transitions": {a: model.transitions[i] for i, a in enumerate(model.actions)},
        "choice": {n: {"stop": row[0], "continue": row[1], "change": row[2]}
                   for n, row in zip(names, model.choice, strict=True)},
        "rewards": rewards,
        "episode": vars(model.episode).copy(),
        "family": model.family, "knobs": dict(model.knobs),
    })
    if model.kinds is not None:
        kinds = model.kinds
        out["kinds"] = {
            "names": list(kinds.names), "next": kinds.next,
            "first": kinds.opening or kinds.names[kinds.first],
            "probabilities": None if kinds.probabilities is None else
            dict(zip(kinds.names, kinds.probabilities, strict=True)),
            "first_probabilities": None if kinds.first_probabilities is None else
            dict(zip(kinds.names, kinds.first_probabilities, strict=True)),
            "change_to": {k: names[c] for k, c in zip(kinds.names, kinds.change_to,
                                                       strict=True)},
            "families": {k: {"family": fam, "knobs": dict(knobs)}
                         for k, (fam, knobs) in zip(kinds.names, kinds.families, strict=True)}}
    return out


def _initial_name(model) -> str:
    """The initial state's name; where the first kind is drawn or chosen, its factors' part
    (the session opens under each kind)."""
    kinds = model.kinds
    if kinds is None or kinds.opening is None:
        return model.states[model.initial].name
    return f"{kinds.base.states[model.initial].name} under the first kind"


def _transitions_line(model) -> str:
    """Where the tables come from: a family and its knobs, or explicit tables (per kind)."""
    def one(family, knobs) -> str:
        return f"parametric family {family}, {len(knobs)} knobs" if family else "explicit tables"
    if model.kinds is None:
        return one(model.family, model.knobs)
    return "; ".join(f"{name}: {one(family, knobs)}" for name, (family, knobs)
                     in zip(model.kinds.names, model.kinds.families, strict=True))


def _kind_lines(model) -> list[str]:
    """The trigger kinds in words (none for a model of one kind)."""
    kinds = model.kinds
    if kinds is None:
        return []
    def drawn(p) -> str:
        return "drawn: " + ", ".join(f"{k} {x:g}" for k, x in zip(kinds.names, p, strict=True))
    how = {"cycle": "the next name in turn", "robot": "the robot chooses which to offer"}.get(
        kinds.next) or drawn(kinds.probabilities)
    first = {None: kinds.names[kinds.first], "robot": "chosen by the robot with its first "
             "prompt"}.get(kinds.opening) or drawn(kinds.first_probabilities)
    leads = ", ".join(f"{k} to {model.states[c].name}"
                      for k, c in zip(kinds.names, kinds.change_to, strict=True))
    return [f"trigger kinds: {', '.join(kinds.names)}; the first {first}; "
            f"at a change, {how}; a change leads {leads}"]


def model_summary(model) -> dict:
    """What ``model show`` prints beside the tables: the compiled sizes of each form and the
    paper's Section-2 statements checked (for a model with the paper's actions)."""
    from ..pwd.forms import compile_episodic, compile_stationary
    episodic, stationary = compile_episodic(model), compile_stationary(model)
    summary: dict = {"sizes": {
        "episodic": {"states": episodic.n_states, "rows": episodic.mdp.n_rows,
                     "reachable": int(episodic.mdp.labels["reachable"].sum()),
                     "unrolled": int(episodic.live.sum()) + 2},
        "stationary": {"states": stationary.n_states, "rows": stationary.mdp.n_rows,
                       "reachable": int(stationary.mdp.labels["reachable"].sum())}}}
    from ..model.family import Yuan2021
    if model.space.is_paper and set(Yuan2021.ACTIONS) <= set(model.actions):
        from ..model.checks import section2
        summary["section2"] = {name: fails for name, fails in section2(model).items()}
    return summary


def run_show(args: argparse.Namespace) -> int:
    """Print the summary, or the tables and the summary as JSON."""
    from ..output.jsonout import dumps
    from ..output.tables import table
    model = load(args)
    summary = model_summary(model)
    if args.json:
        print(dumps({**model_tables(model), **summary}))
        return 0
    ep = model.episode
    lines = [f"rtplan model show: {read_line(model.source)} (model {model.name})",
             model.description,
             "transitions: " + _transitions_line(model),
             f"initial state {_initial_name(model)}; actions "
             f"{', '.join(model.actions)}; forced {model.forced_action} after "
             f"{ep.choice_after} bad moments in a row",
             f"episode: {ep.max_rounds} rounds, {ep.max_triggers} triggers, gamma {ep.gamma}",
             "factors: " + "; ".join(f"{f.name} {', '.join(f.levels)}" for f in model.space.factors)
             + f" ({model.n_states} states)",
             "rules: " + "; ".join(f"{name} ({int(mask.sum())} states)"
                                   for name, mask in model.rules.items())
             + ("" if model.kinds else
                f"; a change of trigger leads to {model.states[model.change_to].name}"),
             *_kind_lines(model),
             f"reward sets: {', '.join(model.reward_sets)} (default {model.default_reward}); "
             f"stop reward {model.stop_reward}", ""]
    names = model.state_names
    if (model.choice == model.choice[0]).all():
        stop, cont, change = model.choice[0]
        lines.append(f"{model.forced_action} (every state): P(stop) {stop:g}, "
                     f"P(continue) {cont:g}, P(change) {change:g}")
    else:
        lines.append(table(["state", "P(stop)", "P(continue)", "P(change)"],
                           [[n, *row] for n, row in zip(names, model.choice, strict=True)], "lrrr"))
    sizes = summary["sizes"]
    rows = [["episodic (per-round kernel)", *sizes["episodic"].values()],
            ["stationary", *sizes["stationary"].values(), ""]]
    lines += ["", table(["form", "states", "rows", "reachable", "unrolled states"], rows,
                        "lrrrr"),
              "(states: every (s, k[, m]) and the absorbing ones; reachable: those a session "
              "can reach; unrolled: the reachable (round, state) pairs before the round limit, "
              "plus stopped and ended: the explicit MDP that `solve --method lp` and exports "
              "solve)"]
    if "section2" in summary:
        lines += ["", "Section-2 statements of the paper, checked in every state:"]
        for name, fails in summary["section2"].items():
            lines.append(f"  {name}: " + ("holds" if not fails else
                                          f"FAILS in {len(fails)} places, e.g. {fails[0]}"))
    print("\n".join(lines))
    return 0


def run_explicit(args: argparse.Namespace) -> int:
    """Write the explicit form (the target checked before the model is read)."""
    from ..model import to_explicit_toml
    from ..output.files import OutputFile
    out = OutputFile(args.output)
    model = load(args)
    out.write(to_explicit_toml(model))
    data = {"read": [model.source], "wrote": [str(out.path)], "model": model.name,
            "what": "the explicit form (every transition table written out)"}
    if args.json:
        from ..output.jsonout import dumps
        print(dumps(data))
    else:
        print(f"rtplan model explicit: {read_line(model.source)} (model {model.name}); "
              f"{data['what']}\nwrote {out.path}")
    return 0
