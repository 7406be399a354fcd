"""``rtplan fit``: a model fitted to session logs, with its posterior counts."""

from __future__ import annotations

import argparse

from .common import (
    add_model_option,
    add_output_file,
    add_output_options,
    add_reward_option,
    read_line,
    wrote_lines,
)


def add_parser(sub) -> None:
    """Add the subcommand to the subparsers ``sub``."""
    p = sub.add_parser(
        "fit", help="fit a PwD model to session logs",
        description=(
            "Estimate the transition tables and the choice probabilities of a PwD model from "
            "a session log: per (action, state) row the Dirichlet posterior with the prior "
            "model's row x C as prior (C = 0: maximum likelihood; a row without data keeps "
            "the prior's row and is flagged). Writes an explicit model file that records the "
            "counts, and prints the fitted optimum beside the prior's."))
    p.add_argument("log", metavar="LOG", help="a session log (CSV)")
    add_model_option(p, "the prior model, whose states, actions, rewards and rows the fit "
                        "starts from")
    p.add_argument("--prior-strength", type=float, default=0.0, metavar="C",
                   help="the prior counts as C observations of each row (default 0)")
    add_reward_option(p, "reward set for the strategies compared (default: the model's)")
    p.add_argument("--skip-bad", action="store_true",
                   help="leave out faulty rows (counted by kind) instead of stopping")
    add_output_file(p, "the fitted model file (TOML)")
    add_output_options(p)
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """Read and check the log, fit, write the model, report."""
    from ..data.fit import fit
    from ..data.log import read_log
    from ..model import to_explicit_toml
    from ..output.files import OutputFile
    from ..output.jsonout import dumps
    from ..pwd.exact import solve_exact
    from .common import load
    out = OutputFile(args.output)
    prior = load(args)
    log = read_log(args.log, prior, skip_bad=args.skip_bad)
    found = fit(log, prior, args.prior_strength)
    text = to_explicit_toml(found.model, "rtplan fit",
                            f"{args.log}, with the prior {prior.source}")
    before, after = solve_exact(prior, args.reward), solve_exact(found.model, args.reward)
    first = {"prior": before.first_round(), "fitted": after.first_round()}
    model = found.model
    assert model.posterior is not None
    counts = model.posterior.counts
    rows = [{"action": a, "state": st, "observations": int(counts[i, j].sum()),
             "unobserved": bool(found.unobserved[i, j])}
            for i, a in enumerate(model.actions) for j, st in enumerate(model.state_names)]
    data = {"read": [args.log, prior.source], "wrote": [str(out.path)], "log": args.log,
            "prior": prior.name, "prior_strength": args.prior_strength,
            "transitions": found.transitions, "choices": found.choices,
            "skipped": log.skipped, "rows_without_data": int(found.unobserved.sum()),
            "choice_states_without_data": int((found.choice_unobserved
                                               & model.masks()["bad"]).sum()),
            "rows": rows, "bad_states": int(model.masks()["bad"].sum()),
            "value": {"prior": before.value, "fitted": after.value},
            "first_round": first,
            "changed": sorted(s for s in first["prior"]
                              if first["prior"][s] != first["fitted"][s])}
    out.write(text)
    print(dumps(data) if args.json else render(data, model))
    return 0


def render(d: dict, model) -> str:
    """The fit as text: counts, the rows without data, the strategies side by side."""
    from ..output.tables import number, table
    skipped = ", ".join(f"{n} {kind}" for kind, n in d["skipped"].items()) or "none"
    lines = [f"rtplan fit: {read_line(*d['read'])}; prior {d['prior']}, strength "
             f"{d['prior_strength']:g}; "
             f"{d['transitions']} transitions and {d['choices']} outcome"
             f"{'' if d['choices'] == 1 else 's'} of {model.forced_action} counted; rows "
             f"skipped: {skipped}",
             f"rows without data (kept from the prior): {d['rows_without_data']} of "
             f"{len(d['rows'])}; bad states (where {model.forced_action} can be due) without "
             f"a logged outcome: {d['choice_states_without_data']} of {d['bad_states']}",
             ""]
    per_state: dict[str, list[int]] = {}
    for r in d["rows"]:
        per_state.setdefault(r["state"], []).append(r["observations"])
    heads = ["state", *model.actions, "prior's optimum", "fitted optimum"]
    body = [[s, *map(str, counts), d["first_round"]["prior"][s],
             d["first_round"]["fitted"][s] + (" *" if s in d["changed"] else "")]
            for s, counts in per_state.items()]
    lines += ["observations per (state, action) row, and the first-round optimal action "
              "(* changed):", table(heads, body), "",
              f"optimal value: prior {number(d['value']['prior'], '.6g')}, fitted "
              f"{number(d['value']['fitted'], '.6g')} (each on its own model)",
              *wrote_lines(d["wrote"])]
    return "\n".join(lines)
