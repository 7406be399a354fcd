"""``rtplan check``: PRISM-style properties, checked exactly on a PwD model or a DRN file."""

from __future__ import annotations

import argparse
import re
from typing import Any

from .common import (
    add_model_option,
    add_output_options,
    add_policy_option,
    add_reward_option,
    read_line,
    refuse_pwd_options,
    wrote_lines,
)


def add_parser(sub) -> None:
    """Add the subcommand to the subparsers ``sub``."""
    p = sub.add_parser(
        "check", help="check PRISM-style properties exactly",
        description=(
            "Check properties in the PRISM notation (P=? [F \"stopped\"], Pmax=? [F<=10 "
            "\"bad\"], R{\"R1\"}max=? [C<=50], Rmax=? [Cdiscount=0.95], P<=0.3 [F "
            "\"stopped\"], ...) on a PwD model (the episodic form by default: a step is a "
            "round, F means within the session) or on an MDP or DTMC from a DRN file. Reward "
            "structures: the model's reward sets and their components, rounds, the "
            "good-moment count (rr in the paper's model, good otherwise), bad; labels: "
            "stopped, ended, the model's rules (bad, ...), <factor>_<level>, forced."))
    p.add_argument("properties", nargs="*", metavar="PROPERTY",
                   help="properties, several separated by ';'")
    p.add_argument("--file", metavar="FILE", help="read properties from a file (one a line, "
                   "or ';'-separated; // starts a comment); with --prism also const and label "
                   "lines, as in PRISM's property files")
    add_model_option(p)
    add_reward_option(p)
    p.add_argument("--form", choices=("episodic", "stationary"), default=None,
                   help="which form of a PwD model (default episodic)")
    p.add_argument("--drn", metavar="FILE", help="check an MDP or DTMC from a DRN file")
    p.add_argument("--prism", metavar="FILE",
                   help="check a DTMC or MDP written in the PRISM language (built by "
                        "exploration from its initial states, as Storm builds it); "
                        "properties may use its variables, constants and formulas")
    p.add_argument("--const", metavar="NAME=VALUE,...", default=None,
                   help="with --prism: values of the constants the program leaves open")
    add_policy_option(p, None, "check P=?/R=? under this strategy (PwD models)",
                      controllers=True)
    p.add_argument("--policy-out", metavar="FILE", default=None,
                   help="write the strategy that attains the (last) min/max property, as "
                        "solve --policy-out does (PwD models; time-dependent where the "
                        "property is step-bounded or the form episodic)")
    from ..mdp.reach import METHODS, PRECISION
    p.add_argument("--method", choices=METHODS, default="auto",
                   help="unbounded properties on a cyclic MDP: exact (policy iteration "
                        "with sparse LU solves), optimistic (value iteration whose guessed "
                        "bounds are proven), interval (interval iteration; for rewards, as "
                        "optimistic) or auto (exact up to 2,000 undecided states, or where "
                        "iteration has not settled in 1,000 sweeps; else optimistic; "
                        "default)")
    p.add_argument("--precision", type=float, default=None, metavar="EPS",
                   help=f"auto, optimistic and interval on --drn and --form stationary: "
                        f"iteration stops when the proven bounds are within 2 EPS (times "
                        f"the largest value, for rewards above 1), so the answer is within "
                        f"EPS (default {PRECISION:g})")
    add_output_options(p)
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """Parse and validate every property first (a fault is one line), then check them in
    turn."""
    from ..checking.queries import check_all, parse_all, validate_all
    from ..mdp.errors import OptionError
    from ..mdp.props.ast import Multi
    from ..output.files import OutputFile
    from ..output.jsonout import dumps
    from ..output.progress import Progress
    from .common import progress_enabled
    if args.drn:
        refuse_pwd_options(args, "--drn")
    if args.prism:
        refuse_pwd_options(args, "--prism")
        if args.drn:
            raise OptionError("prism", args.prism, "checks one model: --prism or --drn")
    elif args.const is not None:
        raise OptionError("const", args.const, "gives a PRISM program's constants (--prism)")
    args.form = args.form or "episodic"
    entries = _properties(args)
    declarations, entries = _declarations(entries, bool(args.prism))
    program = _prism(args, declarations) if args.prism else None
    properties, names = _named(entries)
    queries = parse_all(properties, None if program is None else program.expressions)
    policy_out = OutputFile(args.policy_out, "policy_out") if args.policy_out else None
    if policy_out is not None and (args.drn or args.prism or args.policy):
        raise OptionError("policy_out", args.policy_out, "writes the optimal strategy of a PwD "
                          "model (not with --drn, --prism or --policy)")
    if program is not None:
        program.check_labels(queries)        # before any state is built
        model, strategy, source = program.build(), None, args.prism
    else:
        model, strategy, source = _model(args, queries)
    numerics = _numerics(args, model)
    validate_all(model, queries, strategy)           # every fault before any work
    with Progress(len(queries), "checking", enabled=progress_enabled(args)) as bar:
        note = _first_call_note(model)
        if note:
            bar.note(note)
        results = check_all(model, queries, strategy, numerics, bar)
    wrote = []
    if policy_out is not None:
        if isinstance(results[-1].query, Multi):
            raise OptionError("policy_out", args.policy_out, "writes the strategy of a min/max "
                              "property, not of a multi-objective query")
        wrote.append(str(_write_policy(args, model, results[-1], policy_out)))
    data = _summary(args, model, source, numerics, results, wrote)
    for r, name in zip(data["results"], names, strict=True):
        if name is not None:
            r["name"] = name
    if program is not None:
        data["deadlocks"] = program.built.deadlocks
        data["constants"] = program.resolved.constants
        _over_initial_states(data, results, program.built.initial)
    print(dumps(data) if args.json else render(data))
    return 0


def _over_initial_states(data: dict, results, initial) -> None:
    """Where a program has several initial states (init ... endinit), each answer over all
    of them, as Storm reports it: the range of the values, and whether a bound holds in
    every one."""
    import numpy as np
    data["initial_states"] = int(initial.size)
    if initial.size < 2:
        return
    for shown, r in zip(data["results"], results, strict=True):
        values = getattr(r, "values", None)
        if values is None:
            continue
        at = np.asarray(values)[initial]
        shown["initial"] = {"min": float(at.min()), "max": float(at.max())}
        if shown["holds"] is not None and r.query.comparison is not None:
            from ..mdp.props.check import holds_everywhere
            shown["holds"] = bool(holds_everywhere(r.query, at).all())


def _named(found):
    """Named properties (``"c2": Pmin=? [...]``, as in PRISM's property files): the texts
    without their names, and the names (None where unnamed)."""
    from ..mdp.props.parse import split_name
    texts, names = [], []
    for text, where in found:
        name, rest = split_name(text)
        if name is not None and where is not None:
            where = (where[0], where[1], where[2] + len(text) - len(rest))
        texts.append((rest, where))
        names.append(name)
    return texts, names


def _declarations(entries, prism: bool):
    """The declarations among the property entries (a PRISM property file's ``const`` and
    ``label`` lines), parsed, and the properties left; a declaration without a program
    (``prism`` False) is a fault."""
    declarations, properties = [], []
    for text, where in entries:
        if re.match(r"(const|label)\s", text):
            # imported here: a check without declarations does not load the PRISM reader
            from ..checking.prismfile import fault_in_file
            from ..mdp.errors import ModelError
            from ..mdp.prism.parser import parse_declaration
            if not prism:
                raise fault_in_file(ModelError("", "line 1, column 1", "a declaration (const, "
                                               "label) belongs to a PRISM program's "
                                               "properties: it is read with --prism"), where)
            try:
                declarations.append((parse_declaration(text, "<declaration>"), where))
            except ModelError as exc:
                raise fault_in_file(exc, where) from None
        else:
            properties.append((text, where))
    if not properties:
        from ..mdp.errors import OptionError
        raise OptionError("properties", "", "give at least one property (the file holds "
                          "declarations only)")
    return declarations, properties


def _prism(args, declarations):
    """The program of ``--prism`` (with ``--const``) and the property file's declarations,
    parsed and resolved: every fault in them found before any state is built."""
    from ..checking.prismfile import PrismProgram
    from ..machine import available_memory
    from ..mdp.prism.properties import parse_constants
    constants = parse_constants(args.const) if args.const is not None else {}
    return PrismProgram.read(args.prism, constants, available_memory(), declarations)


def _numerics(args, model):
    """The method, precision and memory of the engine's checker (on an explicit model)."""
    from ..checking.kernel import KernelModel
    from ..machine import available_memory
    from ..mdp.props.check import Numerics
    from ..mdp.reach import PRECISION
    _check_numerics(args, isinstance(model, KernelModel))
    return Numerics(args.method, PRECISION if args.precision is None else args.precision,
                    available_memory())


def _first_call_note(model) -> str | None:
    """What the progress line says while the engine's loops compile (an explicit model)."""
    from ..checking.kernel import KernelModel
    if isinstance(model, KernelModel):
        return None
    from ..mdp import graphloops, reachloops
    from ..output import numba_note
    return numba_note.first_call_note((graphloops.prob1e, graphloops.end_components,
                                       reachloops.interval_iteration),
                                      "the graph pre-computation and interval iteration")


def _summary(args, model, source: str, numerics, results, wrote: list[str]) -> dict:
    """What ``check --json`` prints, and :func:`render` shows."""
    from ..checking.kernel import KernelModel
    from ..strategies.named import STRATEGIES
    kernel = isinstance(model, KernelModel)
    explicit = model.explicit() if kernel else model
    size = model.aug.live.sum() + 2 if kernel else explicit.mdp.n_states
    read = [source]
    if args.file:
        read.append(args.file)
    if args.policy is not None and args.policy not in STRATEGIES:
        read.append(args.policy)
    return {"read": read, "wrote": wrote,
            "model": (explicit.kind.upper() if args.drn or args.prism
                      else "the episodic form perceived through noise, run by a controller "
                           "(the chain of state and node)" if explicit.kind == "dtmc"
                      else f"the {args.form} form"),
            "states": int(size), "choices": explicit.mdp.n_rows if not kernel else None,
            "policy": args.policy, "numerics": {"method": numerics.method,
                                                "precision": numerics.precision},
            "results": [_result(r) for r in results]}


def _properties(args) -> list[tuple[str, tuple[str, int, int] | None]]:
    """Each property's text, and where in a file it stands (None: on the command line)."""
    from pathlib import Path

    from ..mdp.errors import OptionError
    from ..mdp.props.parse import split_properties
    found: list[tuple[str, tuple[str, int, int] | None]] = [
        (t, None) for text in args.properties for t, _, _ in split_properties(text)]
    if args.file:
        from ..mdp.errors import ModelError
        from ..mdp.io.text import read_text
        in_file = split_properties(read_text(Path(args.file)))
        if not in_file:
            raise ModelError(args.file, "line 1", "the file holds no property (one a line, "
                             "or ';'-separated; // starts a comment)")
        found += [(t, (args.file, line, column)) for t, line, column in in_file]
    if not found:
        raise OptionError("properties", "", "give at least one property (or --file)")
    return found


def _check_numerics(args, kernel: bool) -> None:
    """``--method`` and ``--precision`` apply to unbounded properties on a cyclic MDP; the
    episodic form of a PwD model is checked by backward induction, exact up to rounding, and
    so is ``--method exact``."""
    from ..mdp.errors import OptionError, check_float
    if args.precision is None:
        return
    if kernel:
        raise OptionError("precision", args.precision, "does not apply to a PwD model's "
                          "episodic form, which is checked by backward induction (exact up "
                          "to rounding); it applies to --drn and --form stationary")
    if args.method == "exact":
        raise OptionError("precision", args.precision, "does not apply to --method exact "
                          "(sparse LU solves, exact up to rounding); it applies to auto, "
                          "optimistic and interval")
    check_float("precision", args.precision, 0.0, 0.5, low_open=True, high_open=True)


def _model(args, queries):
    """The model to check (a KernelModel for a PwD model's episodic form, else an
    ExplicitModel), the strategy to check under (None: over all strategies) and the file the
    model came from."""
    if args.drn:
        from ..machine import available_memory
        from ..mdp.io.drn import load_drn
        return load_drn(args.drn, available_memory()), None, args.drn
    from ..pwd.forms import compile_model
    from ..strategies.named import STRATEGIES, kernel_strategy, strategy_on_explicit
    from .common import load
    model = load(args)
    if args.policy is not None and args.policy not in STRATEGIES:
        from ..perception.controllerfile import is_controller_file, read_controller
        if is_controller_file(args.policy):
            if args.form != "episodic":
                from ..mdp.errors import OptionError
                raise OptionError("policy", args.policy, "is a controller: it runs on the "
                                  "episodic form")
            from ..checking.queries import reward_structures
            controlled = read_controller(args.policy, model, args.reward)
            used = reward_structures(queries, model.reward_set(args.reward))
            return controlled.explicit(args.reward, used), None, model.source
    if args.form == "episodic":
        from ..checking.kernel import kernel_model
        checked = kernel_model(model, args.reward)
        strategy = kernel_strategy(checked.aug, args.policy) if args.policy else None
        return checked, strategy, model.source
    import dataclasses

    from ..pwd.exported import explicit_model
    explicit = explicit_model(model, args.form, None)
    explicit = dataclasses.replace(explicit, default=model.reward_set(args.reward))
    strategy = None
    if args.policy is not None:
        aug = compile_model(model, args.reward, args.form)
        strategy = strategy_on_explicit(aug, explicit, args.policy)
    return explicit, strategy, model.source


def _write_policy(args, model, result, out):
    from ..checking.kernel import KernelModel
    from ..mdp.errors import OptionError
    from ..output.jsonout import dumps
    from ..pwd.forms import compile_model
    from ..strategies.files import strategy_data
    from ..strategies.named import kernel_policy
    from .common import load
    if result.policy is None:
        raise OptionError("policy_out", args.policy_out, f"{result.query.text!r} has no "
                          "strategy to write (no min/max over strategies)")
    if isinstance(model, KernelModel):          # its policy is per round of the kernel
        return out.write(dumps(strategy_data(model.aug, result.policy)))
    aug = compile_model(load(args), args.reward, args.form)
    return out.write(dumps(strategy_data(aug, kernel_policy(aug, model, result.policy))))


def _result(r) -> dict:
    """One result as ``--json`` prints it (a multi-objective query: its kind, and a Pareto
    query's vertices as ``points``)."""
    from ..mdp.props.ast import Multi
    if isinstance(r.query, Multi):             # a MultiResult
        out: dict[str, Any] = {"property": r.query.text, "kind": r.kind, "value": r.value,
                               "holds": r.holds, "method": r.method, "residual": 0.0,
                               "bound": 0.0, "lower": r.value, "upper": r.value}
        if r.points is not None:
            out["points"] = [list(p) for p in r.points]
        return out
    out = {"property": r.query.text, "value": r.value, "holds": r.holds, "method": r.method,
           "residual": r.residual, "bound": r.bound, "lower": r.lower, "upper": r.upper}
    if getattr(r, "printed", None) is not None:     # filter(print, ...): every state's value
        out["printed"] = r.printed
    return out


def render(data: dict) -> str:
    """The results as a table (and a Pareto query's vertices under it)."""
    from ..output.tables import number, table
    rows, fronts = [], []
    for r in data["results"]:
        if "points" in r:
            value = f"front: {len(r['points'])} vertices"
            fronts.append(r)
        elif r.get("kind") == "numerical":
            value = number(r["value"], ".10g") if r["value"] is not None else "infeasible"
        elif r["holds"] is not None:
            value = "true" if r["holds"] else "false"
        else:
            value = number(r["value"], ".10g") if r["value"] is not None else "inf"
        if "initial" in r and r["holds"] is None:
            low, high = (number(r["initial"][k], ".10g") for k in ("min", "max"))
            value = f"[{low}, {high}]"
        shown = f"\"{r['name']}\": {r['property']}" if r.get("name") else r["property"]
        rows.append([shown, value, r["method"], number(r["bound"], ".2g")])
    size = f"{data['states']} states" + (f", {data['choices']} choices" if data["choices"]
                                         else " unrolled, checked on the round kernel")
    head = (f"rtplan check: {read_line(*data['read'])}: {data['model']}, {size}"
            + (f", under the {data['policy']} strategy" if data["policy"] else ""))
    if data.get("initial_states", 1) > 1:
        head += (f"; {data['initial_states']} initial states (each value: its range over "
                 "them; a bound: whether it holds in all)")
    if data.get("deadlocks"):
        head += (f"; {data['deadlocks']} deadlock state(s) given a self-loop (label "
                 "\"deadlock\"), as PRISM and Storm do")
    lines = [head, "", table(["property", "value", "method", "bound"], rows, "lrlr")]
    for r in data["results"]:
        if "printed" in r:
            lines += ["", f"{r['property']}:", table(["state", "value"], [
                [state, number(v, ".10g")] for state, v in r["printed"].items()], "lr")]
    for r in fronts:
        first, second = (q.strip() for q in _objectives(r["property"]))
        lines += ["", f"Pareto front of {r['property']}:",
                  table([first, second], [[number(a, ".10g"), number(b, ".10g")]
                                          for a, b in r["points"]], "rr")]
    return "\n".join(lines + wrote_lines(data["wrote"]))


def _objectives(text: str) -> tuple[str, str]:
    """The two objectives' texts of a multi(...) query."""
    from ..mdp.props.parse import parse_multi
    a, b = parse_multi(text).objectives
    return a.text, b.text
