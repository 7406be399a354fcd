"""What a task computes: the rows of one chunk of a study's points.

One row per point x analysis (``compare-ql``: per point x seed; ``check``: per point x
property). The columns (:func:`columns`) are the same for every row; an analysis leaves the
ones it does not fill empty:

==================  =========================================================================
point, seed         the point's index in the study; the seed (``compare-ql`` only)
analysis            solve, constrained, check, compare-ql or sensitivity
model, reward       the model and reward set of the point
<parameter>         one column per varied parameter, its value at the point
error               why the point has no result (its values leave the model's domain, an
                    infeasible constraint, ...); empty when it has one
value               solve: V*_0; constrained: the constrained optimum's value; compare-ql: the
                    exact value of the learned strategy pi*'
p_stop, rounds      P(the PwD stops) and expected rounds under that strategy (solve, compare-ql)
p_stop_min/max      over all strategies (solve)
first.<state>       the strategy's first-round action per PwD state (solve, compare-ql)
property, result    check: the property and its value at the start; constrained: the
                    constraint and the quantity the optimum attains (the least attainable,
                    when infeasible)
feasible            constrained: whether the bound can be met
gap_pct, differs    compare-ql: 100 (V* - V(pi*')) / |V*|, and in how many PwD states the
                    first-round action differs from the optimum's
top_knob,           sensitivity: the knob with the largest |dV*/dknob| (parametric models)
top_knob_dvalue
top_direction,      sensitivity: the row-stochastic direction of largest |dV*| ("action @
top_direction_      state: from -> to")
dvalue
min_margin,         sensitivity: the smallest first-round decision margin Q*(best) -
min_margin_state    Q*(runner-up), and where
==================  =========================================================================

Every number comes from the exact machinery: ``solve`` from :mod:`rtplan.pwd.batch` (one compile per
model shape and process, then a compiled sweep per point), the others from the commands'
own library functions.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any

from ..mdp.errors import ModelError
from ..model import PwdModel
from .params import PointError, point_model, ql_settings
from .study_file import DEFAULT_MODEL, Study

METRICS = ("value", "p_stop", "rounds", "p_stop_min", "p_stop_max")
LATER = ("property", "result", "feasible", "gap_pct", "differs", "top_knob", "top_knob_dvalue",
         "top_direction", "top_direction_dvalue", "min_margin", "min_margin_state")
MAX_SHAPES = 32   # compiled structures one process keeps


def state_names(study: Study) -> list[str]:
    """The PwD states of the study's models, in their order (each once)."""
    return list(dict.fromkeys(name for m in study.models.values() for name in m.state_names))


def columns(study: Study) -> list[str]:
    """The results table's columns, in order."""
    return ["point", "seed", "analysis", "model", "reward",
            *[p for p in study.parameters if p not in ("model", "reward")], "error", *METRICS,
            *(f"first.{s}" for s in state_names(study)), *LATER]


class Shapes:
    """The compiled structures (:class:`rtplan.pwd.batch.Shape`) a process has made, by shape key:
    a worker compiles each model shape once, however many points and tasks share it."""

    def __init__(self) -> None:
        self._made: dict[tuple, Any] = {}

    def __call__(self, model: PwdModel):
        from ..pwd.batch import Shape, shape_key
        key = shape_key(model)
        if key not in self._made:
            if len(self._made) >= MAX_SHAPES:
                self._made.pop(next(iter(self._made)))
            self._made[key] = Shape.of_model(model)
        return self._made[key]


_PROCESS_SHAPES = Shapes()   # one per process: what "compiled once per worker" rests on


def run_chunk(study: Study, chunk: int) -> list[dict[str, Any]]:
    """The rows of the study's task ``chunk`` (what an executor runs)."""
    return chunk_rows(study, study.chunk(chunk), _PROCESS_SHAPES)


def chunk_rows(study: Study, points: Iterable[int], shapes: Shapes) -> list[dict[str, Any]]:
    """The rows of ``points``, in point order, then analysis order, then seed or property."""
    prepared = [_prepare(study, i) for i in points]
    by_point: dict[int, list[dict]] = {p["point"]: [] for p in prepared}
    if "solve" in study.analyses:
        for p, row in _solve_rows(prepared, shapes):
            by_point[p].append(row)
    for p in prepared:
        for analysis in study.analyses:
            if analysis != "solve":
                by_point[p["point"]].extend(_rows(study, p, analysis))
    order = {a: i for i, a in enumerate(study.analyses)}
    out = []
    for p in prepared:
        out.extend(sorted(by_point[p["point"]], key=lambda r: order[r["analysis"]]))
    return out


def _prepare(study: Study, i: int) -> dict[str, Any]:
    values = study.point(i)
    base = study.model_of(values)
    head = {"point": i, "model": values.get("model", DEFAULT_MODEL),
            "reward": values.get("reward", base.default_reward),
            **{k: v for k, v in values.items() if k not in ("model", "reward")}}
    try:
        model: PwdModel | None = point_model(base, values, study.choice_rest)
        error = None
    except PointError as exc:
        model, error = None, str(exc)
    return {"point": i, "head": head, "model": model, "error": error, "values": values}


def _row(p: dict, analysis: str, **metrics) -> dict[str, Any]:
    return {**p["head"], "seed": metrics.pop("seed", None), "analysis": analysis,
            "error": metrics.pop("error", p["error"]), **metrics}


def _first(model: PwdModel, actions) -> dict[str, str]:
    """The ``first.<state>`` columns of first-round action ids (per PwD state)."""
    return {f"first.{st.name}": model.actions[a] for st, a in zip(model.states, actions,
                                                                     strict=True)}


def _solve_rows(prepared: list[dict], shapes: Shapes):
    """``solve`` for the chunk: its points grouped by shape, each group solved at once."""
    from ..pwd.batch import shape_key, solve_models
    groups: dict[tuple, list[dict]] = {}
    for p in prepared:
        if p["model"] is None:
            yield p["point"], _row(p, "solve")
            continue
        try:
            p["model"].reward_set(p["head"]["reward"])
            key = shape_key(p["model"])
        except (ModelError, ValueError) as exc:
            yield p["point"], _row(p, "solve", error=str(exc))
            continue
        groups.setdefault(key, []).append(p)
    for members in groups.values():
        models = [p["model"] for p in members]
        try:
            shape = shapes(models[0])
        except ModelError as exc:           # a model too large to compile, say
            for p in members:
                yield p["point"], _row(p, "solve", error=str(exc))
            continue
        got = solve_models(shape, models, [p["head"]["reward"] for p in members])
        assert got.p_min is not None and got.p_max is not None
        for j, p in enumerate(members):
            yield p["point"], _row(
                p, "solve", value=float(got.value[j]), p_stop=float(got.p_target[j]),
                rounds=float(got.steps[j]), p_stop_min=float(got.p_min[j]),
                p_stop_max=float(got.p_max[j]), **_first(p["model"], got.first_round[j]))


def _rows(study: Study, p: dict, analysis: str) -> list[dict[str, Any]]:
    """The rows of one point and one analysis other than ``solve``; a failure is a row with
    its error (every seed's or property's row, so that the table stays rectangular)."""
    keys = row_keys(study, analysis)
    if p["model"] is None:
        return [_row(p, analysis, **k) for k in keys]
    try:
        return RUN[analysis](study, p)
    except (ModelError, PointError, ValueError, ArithmeticError) as exc:
        return [_row(p, analysis, **k, error=f"{exc}") for k in keys]


def row_keys(study: Study, analysis: str) -> list[dict[str, Any]]:
    """What tells apart the rows of one point and analysis: the seed (compare-ql), the
    property (check), or nothing."""
    if analysis == "compare-ql":
        return [{"seed": s} for s in study.seeds]
    if analysis == "check":
        return [{"property": q} for q in study.properties]
    return [{}]


def rows_per_point(study: Study) -> int:
    """How many rows each point has: one per analysis, seed (compare-ql) and property
    (check)."""
    return sum(len(row_keys(study, a)) for a in study.analyses)


def failed_rows(study: Study, chunk: int, fault: str) -> list[dict[str, Any]]:
    """The rows of a task that could not run: every point x analysis, with the fault."""
    rows: list[dict[str, Any]] = []
    for i in study.chunk(chunk):
        p = {**_prepare(study, i), "error": fault}
        rows.extend(_row(p, analysis, **k) for analysis in study.analyses
                    for k in row_keys(study, analysis))
    return rows


def _constrained(study: Study, p: dict) -> list[dict]:
    from ..checking.safety import constrained_optimum
    assert study.constraint is not None
    got = constrained_optimum(p["model"], p["head"]["reward"], study.constraint).result
    if not got.feasible:
        return [_row(p, "constrained", property=study.constraint, result=got.min_cost,
                     feasible=False, error=f"infeasible: the least attainable is "
                                           f"{got.min_cost:.6g}")]
    return [_row(p, "constrained", value=got.value, property=study.constraint, result=got.cost,
                 feasible=True)]


def _check(study: Study, p: dict) -> list[dict]:
    from ..checking.kernel import check_kernel, kernel_model
    from ..mdp.props.parse import parse_property
    checked = kernel_model(p["model"], p["head"]["reward"])
    return [_row(p, "check", property=text,
                 result=float(check_kernel(checked, parse_property(text)).value))
            for text in study.properties]


def _compare_ql(study: Study, p: dict) -> list[dict]:
    from ..pwd.evaluate import evaluate
    from ..pwd.exact import solve_compiled
    from ..pwd.forms import compile_episodic
    from ..ql.compare import policy_table, states_differing
    from ..ql.protocol import run_protocol
    from ..strategies.rows import strategy_rows
    model = p["model"]
    settings = ql_settings(study.ql, p["values"])
    settings.validate()
    aug = compile_episodic(model, p["head"]["reward"])
    optimum = solve_compiled(aug)
    best, opt_table, at_k = optimum.evaluation.value, optimum.strategy(), optimum.decision_k()
    rows = []
    for seed in study.seeds:
        learned = run_protocol(aug, study.variant, seed, settings, threads=1).best.policy
        ev = evaluate(aug, strategy_rows(aug, learned))
        table = policy_table(model, learned, at_k)
        rows.append(_row(p, "compare-ql", seed=seed, value=ev.value, p_stop=ev.p_stop,
                         rounds=ev.expected_rounds,
                         gap_pct=100.0 * (best - ev.value) / abs(best) if best else 0.0,
                         differs=states_differing(table, opt_table, at_k),
                         **{f"first.{state}": a for state, a in table.items()}))
    return rows


def _sensitivity(study: Study, p: dict) -> list[dict]:
    from ..pwd.exact import solve_compiled
    from ..pwd.forms import compile_episodic
    from ..sensitivity.gradient import gradients, knob_gradients, top_directions
    aug = compile_episodic(p["model"], p["head"]["reward"])
    result = solve_compiled(aug)
    grads = gradients(aug, result.solution)
    knobs = knob_gradients(aug, grads)
    top_knob = max(knobs, key=lambda k: abs(knobs[k]["value"])) if knobs else None
    direction = top_directions(aug, grads, n=1)
    margins = result.margins()
    at_k = result.decision_k()
    reachable = result.reachable()
    smallest = min((m for m in margins if reachable[m]),
                   key=lambda s: margins[s][at_k[s]]["margin"], default=None)
    d = direction[0] if direction else None
    return [_row(p, "sensitivity", top_knob=top_knob,
                 top_knob_dvalue=knobs[top_knob]["value"] if top_knob else None,
                 top_direction=(f"{d['action']} @ {d['state']}: {d['from']} -> {d['to']}"
                                if d else None),
                 top_direction_dvalue=d["dvalue"] if d else None,
                 min_margin=(margins[smallest][at_k[smallest]]["margin"]
                             if smallest else None),
                 min_margin_state=smallest)]


RUN = {"constrained": _constrained, "check": _check, "compare-ql": _compare_ql,
       "sensitivity": _sensitivity}
