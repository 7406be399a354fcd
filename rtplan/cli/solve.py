"""``rtplan solve --exact``: the optimal strategy, its value and P(stop), exactly."""

from __future__ import annotations

import argparse

from ..pwd.exact import METHODS, PRECISION
from ..pwd.forms import EpisodicModel
from .common import (
    add_model_option,
    add_output_options,
    add_reward_option,
    load,
    progress_enabled,
    read_line,
    wrote_lines,
)

ALL_METHODS = tuple(dict.fromkeys(m for methods in METHODS.values() for m in methods))


def add_parser(sub) -> None:
    """Add the subcommand to the subparsers ``sub``."""
    p = sub.add_parser(
        "solve", help="solve a model exactly: optimal strategy, value, P(stop)",
        description=(
            "Compile the model into its augmented MDP and solve it exactly. Prints the expected "
            "discounted return from the start (and undiscounted, of the same strategy), "
            "P(stop) under the optimal strategy with P_min/P_max over all strategies, the "
            "expected rounds, and the optimal action for every PwD state and bad-moment run k "
            "(first round, first trigger), with the rounds at which it changes."),
        epilog=("Methods: episodic form: backward-induction (default; exact up to rounding), "
                "lp (an LP on the unrolled MDP as a cross-check; slow). Stationary form: "
                "policy-iteration (default; stops when no state can improve), value-iteration "
                "(stops when ||V - V*|| <= --precision is proven), lp (its greedy strategy "
                "evaluated exactly, converged when its proven bound is within --precision)."))
    p.add_argument("--exact", action="store_true",
                   help="exact solvers (the only kind so far; accepted for clarity)")
    add_model_option(p)
    add_reward_option(p)
    p.add_argument("--form", choices=tuple(METHODS), default="episodic",
                   help="episodic: rounds and triggers limited, the paper's objective (default); "
                        "stationary: states (s, k), infinite discounted horizon")
    p.add_argument("--method", choices=ALL_METHODS, default=None,
                   help="solver (default: backward-induction, or policy-iteration for stationary)")
    p.add_argument("--precision", type=float, default=None, metavar="EPS",
                   help="value-iteration and lp only: the proven bound on ||V - V*||_inf to "
                        "reach (default " + ", ".join(f"{PRECISION[m]:g} for {m}"
                                                     for m in PRECISION) + ")")
    p.add_argument("--policy-out", metavar="FILE", default=None,
                   help="write the optimal strategy as JSON (time-dependent for the episodic "
                        "form), for check --policy FILE")
    p.add_argument("--constraint", metavar="PROPERTY", default=None,
                   help="the best strategy subject to a bound, e.g. 'P<=0.3 [F \"stopped\"]' "
                        "or 'R{\"bad\"}<=8 [C<=50]' (episodic form; the answer may mix two "
                        "strategies)")
    add_output_options(p)
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """Solve, print the table or the JSON."""
    from ..output.files import OutputFile
    from ..output.jsonout import dumps
    from ..output.progress import Progress
    from ..pwd.exact import solve_exact
    policy_out = OutputFile(args.policy_out, "policy_out") if args.policy_out else None
    model = load(args)
    if args.constraint is not None:
        return run_constrained(args, model, policy_out)
    rounds = 3 * model.episode.max_rounds if args.form == "episodic" else 0
    with Progress(rounds, "solving (rounds of backward induction)",
                  enabled=progress_enabled(args)) as bar:
        result = solve_exact(model, args.reward, args.form, args.method, args.precision, bar)
    report = result_data(result)
    if policy_out is not None:
        from ..strategies.files import strategy_data
        report["wrote"].append(str(policy_out.write(
            dumps(strategy_data(result.aug, result.solution.policy)))))
    print(dumps(report) if args.json else render(report))
    return 0


def result_data(result) -> dict:
    """What ``solve --exact --json`` prints."""
    aug, sol, ev, b = result.aug, result.solution, result.evaluation, result.bounds
    report = {
        "read": [result.model.source], "wrote": [], "model": result.model.name,
        "source": result.model.source, "reward": aug.reward_set,
        "form": aug.form, "value": result.value, "value_undiscounted": ev.value_undiscounted,
        "p_stop": ev.p_stop, "p_stop_min": b.p_min, "p_stop_max": b.p_max,
        "expected_rounds": ev.expected_rounds,
        f"expected_{result.model.good_measure}": ev.expected_good,
        "good_measure": result.model.good_measure, "bad_share": ev.bad_share,
        **sol.summary(), "p_stop_bounds_method": b.method,
        "states": {"augmented": aug.n_states,
                   "reachable": int(aug.mdp.labels["reachable"].sum())},
        "policy": result.strategy(), "reachable": result.reachable(),
        "bad_states": [st.name for st, bad in zip(result.model.states,
                                                  result.model.rules["bad"], strict=True) if bad],
    }
    model = result.model
    offers = result.offers()
    if offers is not None:      # where the robot chooses the trigger kind it offers
        report["offers"] = offers
    first = result.first_kind()
    if first is not None:       # where it chooses the first trigger's kind
        report["first"] = first
    if model.space.is_paper:
        from ..model import paper_factors
        report["state_index_form"] = {st.name: [int(r), int(e), int(c)] for st, r, e, c in zip(
            model.states, *paper_factors(model.space), strict=True)}
    if isinstance(aug, EpisodicModel):
        report["horizon"] = aug.horizon
        report["changes"] = result.changes()
    if result.cross_check is not None:
        lp = result.cross_check
        report.update(method="lp", value=lp["value"], precision=lp["precision"],
                      residual=lp["residual"], bound=lp["bound"], converged=lp["converged"],
                      duality_gap=lp["duality_gap"], solver_tolerance=lp["solver_tolerance"],
                      lp_vs_strategy=lp["lp_vs_strategy"],
                      iterations=lp["iterations"], stopping_rule=lp["stopping_rule"],
                      policy_method="backward-induction",
                      lp_vs_backward_induction=lp["max_abs_diff_vs_backward_induction"],
                      states={**report["states"], "unrolled": lp["unrolled_states"]})
    return report


def render(r: dict) -> str:
    """The report as text tables."""
    from ..output.tables import table
    lines = [f"rtplan solve --exact: {read_line(r['source'])} (model {r['model']}), reward "
             f"{r['reward']}, {r['form']} form"
             + (f", {r['horizon']} rounds" if "horizon" in r else ""),
             f"method {r['method']}, gamma {r['gamma']}"
             + (f", precision {r['precision']:g}" if r["precision"] is not None else "")
             + f", residual {r['residual']:.3g}, bound {r['bound']:.3g}, converged "
             f"{'yes' if r['converged'] else 'NO'} ({r['stopping_rule']})"]
    if "duality_gap" in r:
        line = (f"the LP itself (its values, not the answer): duality gap "
                f"{r['duality_gap']:.3g}, max |LP - its strategy's exact value| "
                f"{r['lp_vs_strategy']:.3g}")
        if "lp_vs_backward_induction" in r:
            line += f"; max |answer - backward induction| {r['lp_vs_backward_induction']:.3g}"
        lines.append(line)
    lines.append("")
    lines.append(table(["quantity", "value"], [
        ["value at the start (discounted)", r["value"]],
        ["expected return, undiscounted", r["value_undiscounted"]],
        ["P(stop), optimal strategy", r["p_stop"]],
        ["P(stop), min over strategies", r["p_stop_min"]],
        ["P(stop), max over strategies", r["p_stop_max"]],
        ["expected rounds", r["expected_rounds"]],
        ["expected relevant responses" if r["good_measure"] == "rr" else
         "expected good moments", r[f"expected_{r['good_measure']}"]],
        ["share of bad moments", r["bad_share"]]], "lr"))
    ks = sorted(next(iter(r["policy"].values())))
    rows = []
    for state, by_k in r["policy"].items():
        cells = [state, *([str(r["state_index_form"][state])] if "state_index_form" in r else []),
                 "yes" if state in r["bad_states"] else ""]
        cells += [by_k[k] + ("" if k in r["reachable"][state] else " (unreached)")
                  for k in ks]
        if "offers" in r:
            cells.append(r["offers"][state])
        if "changes" in r:
            notes = []
            for k in ks:
                ch = r["changes"][state][k]
                if k in r["reachable"][state]:
                    notes += [f"k={k}: {c['action']} from round {c['round']}" for c in ch["rounds"]]
                    if ch["triggers"]:
                        notes.append(f"k={k}: differs at trigger m={_ranges(ch['triggers'])}")
            cells.append("; ".join(notes))
        rows.append(cells)
    when = "first round, first trigger" if "horizon" in r else "every round: the stationary form"
    if "first" in r:
        lines += ["", f"The robot opens with the kind {r['first']} (its first prompt: the "
                  "action below in that kind's initial state, k=0)."]
    lines += ["", f"Optimal action per PwD state and bad-moment run k ({when}):"]
    index = ["[rel, emo, conf]"] if "state_index_form" in r else []
    offer = ["offer at the choice"] if "offers" in r else []
    lines.append(table(["state", *index, "bad"] + [f"k={k}" for k in ks] + offer
                       + (["changes (reachable k)"] if "changes" in r else []), rows))
    return "\n".join(lines + wrote_lines(r["wrote"]))


def _ranges(values: list[int]) -> str:
    if values == list(range(values[0], values[-1] + 1)) and len(values) > 2:
        return f"{values[0]}..{values[-1]}"
    return ",".join(map(str, values))


def run_constrained(args: argparse.Namespace, model, policy_out) -> int:
    """``--constraint``: the constrained optimum, a strategy or a mixture of two."""
    from ..checking.safety import constrained_optimum, where_they_differ
    from ..mdp.errors import OptionError
    from ..output.jsonout import dumps
    if args.form != "episodic":
        raise OptionError("form", args.form, "--constraint applies to the episodic form")
    for option in ("method", "precision"):
        if getattr(args, option) is not None:
            raise OptionError(option, getattr(args, option), "does not apply with --constraint "
                              "(the constrained optimum is found by exact backward inductions)")
    if policy_out is not None:
        raise OptionError("policy_out", args.policy_out, "does not apply with --constraint "
                          "(its optimum may mix two strategies, which a strategy file cannot "
                          "hold)")
    found = constrained_optimum(model, args.reward, args.constraint)
    aug, result = found.aug, found.result
    at_k = dict(zip(model.state_names, map(int, aug.decision_k), strict=True))
    names = aug.mdp.action_names

    def first_actions(rows) -> dict[str, str]:
        first = aug.finite.first_reached_rows(rows)
        return {name: names[aug.mdp.row_action[first[aug.state(s, at_k[name])]]]
                for s, name in enumerate(model.state_names)
                if first[aug.state(s, at_k[name])] >= 0}

    strategies = [{"weight": w, "value": st.reward, "constrained": st.cost,
                   "policy": first_actions(st.rows)}
                  for st, w in zip(result.strategies, result.weights, strict=True)]
    data = {"read": [model.source], "wrote": [], "model": model.name, "source": model.source,
            "reward": aug.reward_set, "constraint": args.constraint,
            "feasible": result.feasible, "value": result.value,
            "constrained": result.cost, "min_constrained": result.min_cost,
            "multiplier": result.multiplier, "method": result.method,
            "backward_inductions": result.iterations, "strategies": strategies}
    if len(result.strategies) == 2:
        data["differences"] = where_they_differ(aug, result.strategies, result.weights)
    print(dumps(data) if args.json else render_constrained(data))
    return 0


def render_constrained(d: dict) -> str:
    """The constrained optimum as text."""
    from ..output.tables import number, table
    lines = [f"rtplan solve --exact --constraint {d['constraint']}: {read_line(d['source'])} "
             f"(model {d['model']}), reward {d['reward']}, episodic form; {d['method']}"]
    if not d["feasible"]:
        lines.append(f"infeasible: no strategy meets the bound; the least attainable is "
                     f"{number(d['min_constrained'], '.10g')} (its value "
                     f"{number(d['value'], '.6g')})")
        return "\n".join(lines)
    lines.append(f"value {number(d['value'], '.10g')} (discounted), constrained quantity "
                 f"{number(d['constrained'], '.10g')} (least attainable "
                 f"{number(d['min_constrained'], '.10g')})")
    if len(d["strategies"]) == 2:
        lines.append("a randomised strategy: at the start of a session, follow A with "
                     "probability w and B otherwise; each is time-dependent")
    heads = ["state"] + [f"{'AB'[i]} (w {number(s['weight'], '.4f')})"
                         for i, s in enumerate(d["strategies"])]
    rows = [[name] + [s["policy"][name] for s in d["strategies"]]
            for name in d["strategies"][0]["policy"]]
    rows += [["value"] + [number(s["value"], ".6g") for s in d["strategies"]],
             ["constrained"] + [number(s["constrained"], ".6g") for s in d["strategies"]]]
    lines += ["", "action per PwD state, the first round a session can be there (at the k it "
              "is reached with):",
              table(heads, rows)]
    if "differences" in d:
        diff = d["differences"]
        lines += ["", f"A and B differ in {len(diff)} (round, state) pairs that a session "
                  f"under A or B reaches; the {min(len(diff), SHOWN)} likeliest (P: the "
                  "chance that a session of the mixture is there):"]
        lines.append(table(["round", "state", "k", "trigger", "A", "B", "P"],
                           [[x["round"], x["state"], x["k"], x["trigger"], x["A"], x["B"],
                             number(x["probability"], ".4g")] for x in diff[:SHOWN]],
                           "rlrrllr"))
    return "\n".join(lines)


SHOWN = 12          # rows of a long table the text shows (the JSON has them all)
