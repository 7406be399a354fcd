"""``rtplan explain``: the smallest readable rule within a stated loss of the optimum, proven
where the search ends; a rule of one's own scored; why the optimum acts as it does in a
state."""

from __future__ import annotations

import argparse
import math

from .common import (
    add_model_option,
    add_output_folder,
    add_output_options,
    add_reward_option,
    load,
    progress_enabled,
    read_line,
    wrote_lines,
)


def add_parser(sub) -> None:
    """Add the subcommand to the subparsers ``sub``."""
    p = sub.add_parser(
        "explain", help="the smallest readable rule within a loss of the optimum, proven",
        description=(
            "Rules a facilitator can follow: for depth 0, 1, 2, ... the best decision tree of "
            "that depth over the PwD's factors, the bad-moment run (run), the trigger changes "
            "so far (changes) and the round, found by branch and bound with exact evaluation "
            "(proven the best of its depth over the tests considered when the search ends, "
            "else its remaining gap), up to the first within --loss of the optimum. Each rule "
            "is scored exactly (value, P(stop), expected rounds, loss). Episodic form."),
        epilog=("The loss share is (optimum - rule) / (optimum - worst strategy). Tests: "
                "factor = level, run >= j, changes >= 1, 2, 4, ..., round > j every "
                "--round-step rounds. --rule FILE scores a rule of one's own (TOML: rule = "
                "[{when = \"emotion = Neg\", do = \"comfort\"}, {do = \"easy\"}]); --state "
                "shows each action's Q-value in one PwD state."))
    add_model_option(p)
    add_reward_option(p)
    p.add_argument("--loss", type=float, default=0.01, metavar="SHARE",
                   help="the loss allowed, as a share of the worst-to-best range (default 0.01)")
    p.add_argument("--max-depth", type=int, default=4, metavar="D",
                   help="the deepest rule searched (default 4)")
    p.add_argument("--all-depths", action="store_true",
                   help="search every depth up to --max-depth, not only up to the first within "
                        "the loss")
    p.add_argument("--constraint", metavar="PROPERTY", default=None,
                   help="the rule must also meet this bound, e.g. 'P<=0.35 [F \"stopped\"]'; the "
                        "loss is then against the constrained optimum")
    p.add_argument("--features", metavar="LIST", default=None,
                   help="the features a rule may test, comma-separated (default: every factor, "
                        "run, changes, round)")
    p.add_argument("--round-step", type=int, default=10, metavar="N",
                   help="round thresholds every N rounds (default 10)")
    p.add_argument("--time-limit", type=float, default=10.0, metavar="SECONDS",
                   help="per depth; a search stopped by it reports its gap (default 10)")
    p.add_argument("--rule", metavar="FILE", default=None,
                   help="score this rule (TOML) instead of searching")
    p.add_argument("--state", metavar="STATE", default=None,
                   help="instead: each action's Q-value in this PwD state, e.g. NR-Neg-Yes")
    p.add_argument("--policy-out", metavar="FILE", default=None,
                   help="write the answer's rule as a strategy file (check/simulate/export "
                        "--policy FILE)")
    add_output_folder(p, "write the answer's rule into this folder: rule.toml (--rule reads "
                         "it), strategy.json (--policy takes it), rule.png (the tree)")
    add_output_options(p)
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """Check the outputs, search (or score, or show a state), write, print."""
    from ..mdp.errors import OptionError
    from ..output.files import OutputFile, OutputFolder
    model = load(args)
    if args.state is not None:
        if any(getattr(args, o) for o in ("rule", "policy_out", "out")):
            raise OptionError("state", args.state, "shows one state; it takes no rule or "
                              "output files")
        return _show_state(args, model)
    policy_out = OutputFile(args.policy_out, "policy_out") if args.policy_out else None
    if args.rule is not None:
        if args.out is not None:
            raise OptionError("out", args.out, "with --rule only --policy-out writes a file "
                              "(the rule is the file's own)")
        return _score(args, model, policy_out)
    folder = OutputFolder(args.out, FILES) if args.out is not None else None
    from ..explain.report import explain, size_data
    from ..output.progress import Progress
    features = None if args.features is None else tuple(
        f.strip() for f in args.features.split(",") if f.strip())
    with Progress(args.max_depth + 1, "explain: depths searched",
                  enabled=progress_enabled(args)) as bar:
        found = explain(model, args.reward, args.loss, args.max_depth, args.constraint,
                        features, args.round_step, args.time_limit, args.all_depths,
                        progress=lambda _: bar())
    answer = found.smallest or found.sizes[-1]
    actions = model.actions
    from ..explain.report import exact_tree
    from ..explain.rule import leaves
    whole = leaves(exact_tree(found.cells).tree)
    wrote = _write(policy_out, folder, found.cells, answer.found.rule, model,
                   f"depth {answer.found.depth}, value {answer.found.value:.6g}")
    d = {"read": [model.source], "wrote": wrote, "model": model.name,
         "reward": found.aug.reward_set, "constraint": found.constraint,
         "optimum": found.optimum, "worst": found.worst, "loss_allowed": found.loss,
         "tests": [t.text for t in found.tests],
         "sizes": [size_data(s, actions) for s in found.sizes],
         "answer": None if found.smallest is None else found.smallest.found.depth,
         "optimum_tree": {"leaves": whole, "nodes": 2 * whole - 1,
                          "method": "greedy (Gini or entropy, the smaller) over every "
                                    "axis-aligned test, to the optimum's action in every "
                                    "reachable cell"}}
    if args.json:
        from ..output.jsonout import dumps
        print(dumps(d))
        return 0
    print("\n".join(_table(d, found, answer, actions)))
    return 0


def _table(d: dict, found, answer, actions) -> list[str]:
    from ..output.tables import number, table
    rows = [[s["depth"], s["leaves"], number(s["value"]), number(s["p_stop"], ".4f"),
             number(s["expected_rounds"], ".4g"), number(s["loss"], ".4g"),
             f"{100 * s['loss_share']:.2f} %", "yes" if s["proven"] else f"gap {s['gap']:.3g}"]
            if s["meets_constraint"] else
            # no rule of this depth found that meets the bound: its numbers would be another
            # rule's
            [s["depth"], "-", "-", "-", "-", "-", "-",
             "none meets" if s["proven"] else "none found"]
            for s in d["sizes"]]
    rows = [[*row, number(s["greedy_value"]) if math.isfinite(s["greedy_value"]) else "-"]
            for row, s in zip(rows, d["sizes"], strict=True)]
    against = "the constrained optimum " + d["constraint"] if d["constraint"] else "the optimum"
    head = [f"rtplan explain: {read_line(d['read'][0])} (model {d['model']}, reward "
            f"{d['reward']}); loss against {against} {d['optimum']:.6g} (worst strategy "
            f"{d['worst']:.6g})",
            f"tests considered ({len(d['tests'])}): {', '.join(d['tests'])}", "",
            table(["depth", "leaves", "value", "P(stop)", "E[rounds]", "loss", "share",
                   "proven best", "greedy fit"], rows, "rrrrrrrlr"), ""]
    if found.smallest is None:
        head.append(f"No rule up to depth {answer.found.depth} is within "
                    f"{100 * d['loss_allowed']:g} % of the optimum; the deepest searched:")
    else:
        head.append(f"The smallest rule within {100 * d['loss_allowed']:g} % of the optimum "
                    f"(depth {answer.found.depth}, {answer.share * 100:.2f} % lost):")
    head += ["  " + line for line in answer.found.rule.text(actions)]
    head.append("(proven: no rule of that depth does better, over the tests considered; a "
                "gap: what the best rule of that depth may still gain)")
    head.append(f"The optimum itself, as a tree over every axis-aligned test: "
                f"{d['optimum_tree']['nodes']} nodes ({d['optimum_tree']['leaves']} leaves).")
    return head + ["", *wrote_lines(d["wrote"])] if d["wrote"] else head


FILES = ("rule.toml", "strategy.json", "rule.png")


def _write(policy_out, folder, cells, rule, model, what: str) -> list[str]:
    """Write the rule as the files asked for; returns their paths."""
    import json

    from ..explain.figure import tree_png
    from ..explain.rulefile import rule_text
    from ..strategies.files import strategy_data
    rows = rule.rows(cells)
    if not rule.uses() & {"round", "changes"}:
        rows = rows[0]          # the same in every round: a stationary file
    strategy = json.dumps(strategy_data(cells.aug, rows), indent=1)
    wrote = []
    if policy_out is not None:
        wrote.append(str(policy_out.write(strategy)))
    if folder is not None:
        with folder:
            folder.add("rule.toml", rule_text(rule, cells, f"rtplan explain, model "
                                                           f"{model.name}: {what}"))
            folder.add("strategy.json", strategy)
            folder.add("rule.png", tree_png(rule, model.actions, f"{model.name}: {what}"))
            wrote += [str(p) for p in folder.commit()]
    return wrote


def _score(args: argparse.Namespace, model, policy_out) -> int:
    """``--rule FILE``: the rule's exact numbers, loss and departures from the optimum."""
    from ..explain.cells import Cells
    from ..explain.report import loss_share, reference_values
    from ..explain.rule import rule_rows
    from ..explain.rulefile import read_rule
    from ..explain.why import departures
    from ..output.tables import number, table
    from ..pwd.evaluate import evaluate
    from ..pwd.forms import compile_episodic
    aug = compile_episodic(model, args.reward)
    cells = Cells.of(aug)
    per_cell, offer, first = read_rule(args.rule, cells)
    rows = rule_rows(cells, per_cell[None], offer, first)[0]
    evaluation = evaluate(aug, rows)
    optimum, worst = reference_values(aug)
    apart = departures(aug, rows)
    wrote = []
    if policy_out is not None:
        import json

        from ..strategies.files import strategy_data
        wrote.append(str(policy_out.write(json.dumps(strategy_data(aug, rows), indent=1))))
    lost = optimum - evaluation.value
    share = loss_share(lost, optimum, worst)
    d = {"read": [model.source, args.rule], "wrote": wrote, "model": model.name,
         "reward": aug.reward_set, **evaluation.as_dict(), "optimum": optimum, "worst": worst,
         "loss": lost, "loss_share": share, "departures": apart}
    if args.json:
        from ..output.jsonout import dumps
        print(dumps(d))
        return 0
    rows_shown = [[a["round"], a["state"], a["run"], a["changes"], a["rule"], a["optimum"],
                   number(a["probability"], ".4f"), number(a["worth"], ".4g")]
                  for a in apart[:12]]
    lines = [f"rtplan explain: {read_line(model.source, args.rule)} (model {model.name}, "
             f"reward {aug.reward_set})",
             f"value {evaluation.value:.6g} (optimum {optimum:.6g}, worst {worst:.6g}): loss "
             f"{lost:.6g}, {100 * share:.2f} % of the range; P(stop) {evaluation.p_stop:.4f}, "
             f"expected rounds {evaluation.expected_rounds:.4g}", "",
             f"Where it departs from the optimum ({len(apart)} (round, state) pairs a session "
             "under it reaches; the likeliest):",
             table(["round", "state", "run", "changes", "rule", "optimum", "P(there)",
                    "worth"], rows_shown, "rlrrllrr")]
    print("\n".join(lines + (["", *wrote_lines(wrote)] if wrote else [])))
    return 0


def _show_state(args: argparse.Namespace, model) -> int:
    """``--state S``: each action's Q-value where a session is in S."""
    from ..explain.why import why
    from ..output.tables import number, table
    from ..pwd.forms import compile_episodic
    aug = compile_episodic(model, args.reward)
    found = why(aug, args.state)
    d = {"read": [model.source], "wrote": [], "model": model.name, "reward": aug.reward_set,
         "state": args.state, "rows": found}
    if args.json:
        from ..output.jsonout import dumps
        print(dumps(d))
        return 0
    # consecutive rounds with the same run, changes, best and runner-up as one line
    groups: list[list] = []
    for r in found:
        key = (r["run"], r["changes"], r["best"], r["runner_up"])
        if groups and groups[-1][0] == key and groups[-1][2] == r["round"] - 1:
            groups[-1][2] = r["round"]
            groups[-1][3] = min(groups[-1][3], r["margin"])
        else:
            groups.append([key, r["round"], r["round"], r["margin"], r])
    rows = [[f"{g[1]}" if g[1] == g[2] else f"{g[1]}-{g[2]}", g[0][0], g[0][1], g[0][2],
             number(g[4]["q"][g[0][2]], ".5g"), g[0][3], number(g[4]["q"][g[0][3]], ".5g"),
             number(g[3], ".3g")] for g in sorted(groups, key=lambda g: (g[0][1], g[0][0],
                                                                          g[1]))]
    print("\n".join([
        f"rtplan explain: {read_line(model.source)} (model {model.name}, reward "
        f"{aug.reward_set}): why the optimum acts as it does in {args.state}",
        "(Q-values of the first round of each span; margin: the least over the span)", "",
        table(["rounds", "run", "changes", "best", "Q", "runner-up", "Q", "margin"], rows,
              "rrrlrlrr")]))
    return 0
