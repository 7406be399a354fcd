"""``rtplan perception``: what noisy perception costs — the exact value of strategies that act
on what the robot perceives, and proven bounds on the best such strategy."""

from __future__ import annotations

import argparse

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
        "perception", help="the exact cost of noisy perception, and bounds on the best "
                           "strategy under it",
        description=(
            "The robot perceives the PwD through classifiers that are wrong some of the time "
            "(the model's [perception] section, or --accuracy). Rewards follow the true "
            "state; the bad-moment run, the forced choice and the strategy follow the "
            "perceived one. Reports, exactly (the product chain of true and perceived "
            "states), the optimum of perfect perception applied to perceptions (naive) and "
            "any --policy; and a lower bound that a finite-state controller attains and an "
            "upper bound on every strategy that acts on perceptions, refined until --gap or "
            "--time-limit. Episodic form."),
        epilog=("--accuracy emotion=0.8,confusion=0.75 gives each named factor one accuracy "
                "(the error spread evenly over its other levels), replacing the model's "
                "matrix for that factor."))
    add_model_option(p)
    add_reward_option(p)
    p.add_argument("--accuracy", metavar="FACTOR=A,...", default=None,
                   help="per factor, the share of levels perceived right (0..1)")
    p.add_argument("--policy", metavar="STRATEGY", action="append", default=[],
                   help="also score this strategy acting on perceptions (repeatable): "
                        "optimal, random, clinician-rule, or a strategy file (optimal is "
                        "scored always, as naive)")
    p.add_argument("--gap", type=float, default=0.01, metavar="SHARE",
                   help="refine the bounds until upper - lower <= SHARE times the upper "
                        "bound's size (default 0.01)")
    p.add_argument("--time-limit", type=float, default=10.0, metavar="SECONDS",
                   help="stop refining after this long; both bounds hold (default 10)")
    p.add_argument("--no-bounds", action="store_true",
                   help="score the strategies only")
    p.add_argument("--sweep", metavar="FACTOR=LO:HI[:N]", default=None,
                   help="the value of perception: for N accuracies of FACTOR from LO to HI "
                        "(default 6), the naive deployment and the bounded best strategy "
                        "against perfect perception (--time-limit each); with --out, "
                        "perception.png")
    p.add_argument("--policy-out", metavar="FILE", default=None,
                   help="write the lower bound's controller (JSON, with the perception it "
                        "was made for), which check --policy FILE and simulate --policy "
                        "FILE run")
    add_output_folder(p, "write the POMDP into this folder, unrolled with the round in the "
                         "state: pomdp.drn (Storm's DRN, @type: POMDP; reward structure "
                         "\"reward\", label \"done\") and session.pomdp (Cassandra's format); "
                         "with --sweep, perception.png (the figure) instead")
    add_output_options(p)
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """Read the model and the accuracies, score, bound, print."""
    from ..mdp.errors import OptionError
    model = load(args)
    perception = _perception(args, model)
    from ..output.files import OutputFolder
    if args.sweep is not None:
        return _sweep(args, model, perception)
    folder = OutputFolder(args.out, FILES) if args.out is not None else None
    from ..output.files import OutputFile
    policy_out = None
    if args.policy_out is not None:
        if args.no_bounds:
            raise OptionError("policy_out", args.policy_out, "writes the bounds' "
                              "controller (not with --no-bounds)")
        policy_out = OutputFile(args.policy_out, "policy_out")
    if not 0.0 <= args.gap < 1.0:
        raise OptionError("gap", args.gap, "must lie in [0, 1)")
    if not args.time_limit > 0:
        raise OptionError("time-limit", args.time_limit, "must be positive")
    from ..strategies.named import kernel_strategy
    strategies = {}
    for name in args.policy:
        strategies[name] = (lambda aug, n=name: kernel_strategy(aug, n))
    from ..output.progress import Progress
    from ..perception.report import perception_report
    with Progress(args.time_limit, "perception: seconds of bound refinement",
                  enabled=progress_enabled(args) and not args.no_bounds, counts=False) as bar:
        import time
        began = [time.monotonic()]

        def tick(lower: float, upper: float) -> None:
            now = time.monotonic()
            bar(now - began[0])
            began[0] = now

        report = perception_report(model, perception, args.reward, strategies,
                                   bounds=not args.no_bounds, gap=args.gap,
                                   time_limit=args.time_limit, progress=tick)
    d = _data(model, report)
    d["wrote"] = _write(folder, report.session, model) if folder is not None else []
    if policy_out is not None:
        d["wrote"].append(str(_write_controller(policy_out, report)))
    if args.json:
        from ..output.jsonout import dumps
        print(dumps(d))
        return 0
    print("\n".join(_table(d)))
    return 0


FILES = ("pomdp.drn", "session.pomdp")
SWEEP_FILES = ("perception.png",)


def _sweep(args: argparse.Namespace, model, perception) -> int:
    """``--sweep``: the value of perception over one factor's accuracies."""
    from ..mdp.errors import OptionError
    from ..output.files import OutputFolder
    from ..output.progress import Progress
    from ..perception.value import parse_sweep, sweep_png, value_of_perception
    if args.policy or args.no_bounds or args.policy_out:
        raise OptionError("sweep", args.sweep, "takes no --policy, --no-bounds or "
                          "--policy-out (it scores the naive deployment and bounds the "
                          "best strategy)")
    base = model.factor_space
    factor, accuracies = parse_sweep(args.sweep, tuple(f.name for f in base.factors))
    folder = OutputFolder(args.out, SWEEP_FILES) if args.out is not None else None
    with Progress(accuracies.size, "perception: accuracies", enabled=progress_enabled(args)) \
            as bar:
        sweep = value_of_perception(model, factor, accuracies, perception, args.reward,
                                    args.gap, args.time_limit, progress=bar)
    d = {"read": [model.source], "wrote": [], "model": model.name, "factor": factor,
         "perfect": sweep.perfect,
         "points": [_point(p, sweep.perfect) for p in sweep.points],
         "naive_within": {f"{100 * k:g} %": v for k, v in sweep.naive_within.items()},
         "best_within": {f"{100 * k:g} %": v for k, v in sweep.best_within.items()}}
    if folder is not None:
        with folder:
            folder.add("perception.png", sweep_png(sweep, f"{model.name}: the value of "
                                                          f"perceiving {factor}"))
            d["wrote"] = [str(p) for p in folder.commit()]
    if args.json:
        from ..output.jsonout import dumps
        print(dumps(d))
        return 0
    print("\n".join(_sweep_table(d)))
    return 0


def _point(p, perfect: float) -> dict:
    b, naive = p.report.bounds, p.report.scored[0].perceived
    return {"accuracy": p.accuracy, "naive": naive.value, "naive_p_stop": naive.p_stop,
            "lower": b.lower, "upper": b.upper, "converged": b.converged,
            "controller_p_stop": p.report.controller["p_stop"],
            "naive_difference": naive.value - perfect, "lower_difference": b.lower - perfect,
            "upper_difference": b.upper - perfect}


def _sweep_table(d: dict) -> list[str]:
    from ..output.tables import number, table
    rows = [[f"{p['accuracy']:.3g}", number(p["naive"]), number(p["naive_p_stop"], ".4f"),
             number(p["naive_difference"], "+.4g"), number(p["lower"]), number(p["upper"]),
             number(p["controller_p_stop"], ".4f"),
             f"[{p['lower_difference']:+.4g}, {p['upper_difference']:+.4g}]"]
            for p in d["points"]]

    def shown(v) -> str:
        return "at none of the accuracies swept" if v is None else f"from accuracy {v:.3g}"

    return [f"rtplan perception --sweep: {read_line(d['read'][0])} (model {d['model']}); "
            f"perfect perception scores {d['perfect']:.6g}", "",
            table([f"{d['factor']} accuracy", "naive", "P(stop)", "vs perfect", "best: lower",
                   "upper", "P(stop)", "vs perfect"], rows, "rrrrrrrl"), "",
            *(f"within {k} of perfect perception: naive {shown(v)}, the best (proven) "
              f"{shown(d['best_within'][k])}" for k, v in d["naive_within"].items()),
            "(differences are signed: noise can skip a forced choice; the best strategy's "
            "bounds are proven at the time limit per point)",
            *(["", *wrote_lines(d["wrote"])] if d["wrote"] else [])]




def _write(folder, session, model) -> list[str]:
    """The POMDP's exports, all or none."""
    from ..perception.exports import cassandra_text, drn_text, unrolled_pomdp
    pomdp = unrolled_pomdp(session)
    about = (f"rtplan perception: model {model.name} ({model.source}) under noisy "
             f"perception, unrolled ({pomdp.mdp.n_states} states); observation = perceived "
             "state, run, trigger and round")
    with folder:
        folder.add("pomdp.drn", drn_text(pomdp, about))
        folder.add("session.pomdp", cassandra_text(pomdp, about))
        return [str(p) for p in folder.commit()]


def _write_controller(out, report):
    """The bounds' controller as a file (the nodes its sessions reach)."""
    from ..output.jsonout import dumps
    from ..perception.controlled import ControlledSession
    from ..perception.controllerfile import controller_data
    assert report.session is not None and report.bounds is not None
    controlled = ControlledSession(report.session, report.bounds.controller)
    return out.write(dumps(controller_data(controlled)))


def _perception(args: argparse.Namespace, model):
    """The model's perception with ``--accuracy`` applied (None: the model's own)."""
    from ..model.perception import with_accuracies
    if args.accuracy is None:
        return None
    base = model.factor_space
    return with_accuracies(base, model.perception, args.accuracy)


def _data(model, report) -> dict:
    session = report.session
    assert session is not None          # a single report keeps its session
    perception = session.perception
    d = {"read": [model.source], "wrote": [], "model": model.name,
         "reward": session.seen.reward_set,
         "perception": {"accuracy": perception.accuracy(), "exact": perception.exact,
                        "matrix": perception.matrix.tolist()},
         "optimum": report.optimum,
         "strategies": [{"name": s.name, "perfect": s.perfect.as_dict(),
                         "perceived": s.perceived.as_dict(),
                         "difference": s.perceived.value - s.perfect.value}
                        for s in report.scored],
         "product": {"states": session.product.n_states,
                     "transitions": int(session.product.mdp.indices.size)}}
    b = report.bounds
    if b is not None:
        d["bounds"] = {"lower": b.lower, "upper": b.upper, "gap": b.gap,
                       "relative_gap": b.gap / abs(b.upper) if b.upper else 0.0,
                       "target": b.target, "converged": b.converged,
                       "fully_observed_upper": b.mdp_upper, "informed_upper": b.informed_upper,
                       "seed": b.seed,
                       "trials": b.trials, "backups": b.backups, "seconds": b.seconds,
                       "method": b.method, "controller": {
                           "plans": b.controller.plans, **report.controller}}
    return d


def _table(d: dict) -> list[str]:
    from ..output.tables import number, table
    acc = d["perception"]["accuracy"]
    seen = ("exact" if d["perception"]["exact"] else
            ", ".join(f"{k} {100 * v:.0f} %" for k, v in acc.items()) if acc
            else "a matrix over states")
    lines = [f"rtplan perception: {read_line(d['read'][0])} (model {d['model']}, reward "
             f"{d['reward']}); perception: {seen}",
             f"product chain of true and perceived states: {d['product']['states']} states, "
             f"{d['product']['transitions']} transitions", ""]
    rows = []
    for s in d["strategies"]:
        good = next(k for k in s["perceived"] if k.startswith("expected_") and
                    k != "expected_rounds")
        for how in ("perfect", "perceived"):
            e = s[how]
            rows.append([s["name"], how, number(e["value"]), number(e["p_stop"], ".4f"),
                         number(e["expected_rounds"], ".4g"), number(e[good], ".4g")])
    lines += [table(["strategy", "perception", "value", "P(stop)", "E[rounds]",
                     "E[" + good.removeprefix("expected_") + "]"], rows, "llrrrr"), ""]
    b = d.get("bounds")
    if b is not None:
        c = b["controller"]
        lines += [f"Best strategy acting on perceptions: value in [{b['lower']:.6g}, "
                  f"{b['upper']:.6g}] (gap {b['gap']:.4g}, {100 * b['relative_gap']:.2f} % of "
                  f"the upper bound; {'within' if b['converged'] else 'not within'} the target "
                  f"{b['target']:.4g}) after {b['seconds']:.1f} s",
                  f"  lower: a controller of {c['plans']} plans over the seed strategy, "
                  f"evaluated exactly: value "
                  f"{c['value']:.6g}, P(stop) {c['p_stop']:.4f}, E[rounds] "
                  f"{c['expected_rounds']:.4g}",
                  f"  upper: from the fast informed bound {b['informed_upper']:.6g} (the robot "
                  f"seeing the true state: {b['fully_observed_upper']:.6g}; perfect perception: "
                  f"{d['optimum']:.6g})",
                  f"  the lower bound's strategy started from the naive one improved by PSDP: "
                  f"{b['seed']:.6g}",
                  f"  ({b['method']})"]
    return lines + (["", *wrote_lines(d["wrote"])] if d["wrote"] else [])
