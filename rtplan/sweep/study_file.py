"""The study file: what varies, which seeds, what to compute; read, validated and expanded.

.. code-block:: toml

    [study]
    name = "reward weights"
    seeds = 8                       # 0..7, or a list [3, 5, 8]
    analyses = ["solve", "compare-ql"]
    design = "grid"                 # or "latin-hypercube", "sobol" (with [ranges])
    samples = 64                    # draws of the ranges (latin-hypercube, sobol)
    design_seed = 0                 # seeds the draws
    choice_rest = "continue"        # the choice outcome that takes what the others leave

    [grid]                          # every combination of these values
    model = ["yuan2021"]            # default: the bundled model
    "rewards.emotion.Pos" = [1.0, 2.0, 3.0]
    knobs.rel_easy = [0.3, 0.5]     # the same as "knobs.rel_easy"

    [ranges]                        # [low, high], drawn by the design, crossed with the grid
    "knobs.stay_easy" = [0.0, 0.3]

    [check]
    properties = ['Pmax=? [F "stopped"]']

    [constrained]
    constraint = 'P<=0.3 [F "stopped"]'

    [compare-ql]
    variant = "revised"             # and any protocol setting: epochs = 300, alpha = 0.1, ...

The points are the grid's combinations (the last parameter fastest) times the design's draws;
the seeds apply to ``compare-ql`` (each point runs every seed). Every fault is a
:class:`~rtplan.mdp.errors.ModelError` naming the file and the entry (line and column for TOML
syntax).
"""

from __future__ import annotations

import dataclasses
import hashlib
import math
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np

from ..mdp.errors import ModelError
from ..mdp.io.text import parse_toml, read_text
from ..model import CHOICE_OUTCOMES, EpisodeSettings, PwdModel, load_model
from ..model.fields import Fields, kind
from ..ql.contract import VARIANTS
from ..ql.protocol import ProtocolSettings
from . import params

ANALYSES = ("solve", "constrained", "check", "compare-ql", "sensitivity")
DESIGNS = ("grid", "latin-hypercube", "sobol")
DEFAULT_MODEL = "yuan2021"
MAX_POINTS = 10**7
MAX_SEEDS = 10**4
# what one point of each analysis costs, in seconds (measured on the bundled model), so that a
# task of points costs about TASK_SECONDS; compare-ql adds per seed a Q-learning run of
# QL_SECONDS per 45,000 training sessions (the paper's protocol) and its evaluation
COST = {"solve": 0.004, "constrained": 0.05, "check": 0.01, "compare-ql": 0.03,
        "sensitivity": 0.06}
QL_SECONDS, QL_EVALUATION = 0.15, 0.01
TASK_SECONDS = 0.25
MAX_CHUNK = 1000


@dataclass(frozen=True, eq=False)
class Study:
    """A validated study.

    Attributes
    ----------
    source : str
        The study file.
    digest : str
        SHA-256 of the study file and of the model files it names: what a resumed run must
        find unchanged.
    grid : tuple of (name, values)
    ranges : tuple of (name, low, high)
    models : dict
        Each ``model`` value, loaded.
    """

    source: str
    digest: str
    name: str
    grid: tuple[tuple[str, tuple[Any, ...]], ...]
    ranges: tuple[tuple[str, float, float], ...]
    design: str
    samples: int
    design_seed: int
    seeds: tuple[int, ...]
    analyses: tuple[str, ...]
    choice_rest: str
    models: dict[str, PwdModel]
    properties: tuple[str, ...] = ()
    constraint: str | None = None
    variant: str = "revised"
    ql: ProtocolSettings = field(default_factory=ProtocolSettings)

    @property
    def model_files(self) -> list[str]:
        """The model files the study reads, each once."""
        return list(dict.fromkeys(model.source for model in self.models.values()))

    @property
    def parameters(self) -> list[str]:
        """The varied parameters, grid first: the table's parameter columns."""
        return [name for name, _ in self.grid] + [name for name, _, _ in self.ranges]

    @property
    def n_points(self) -> int:
        """Grid combinations times draws."""
        return math.prod(len(v) for _, v in self.grid) * (self.samples if self.ranges else 1)

    @cached_property
    def draws(self) -> np.ndarray:
        """The design's draws of the ranges, shape (samples, len(ranges))."""
        if not self.ranges:
            return np.zeros((1, 0))
        import warnings

        from scipy.stats import qmc
        d = len(self.ranges)
        if self.design == "sobol":
            engine: Any = qmc.Sobol(d, scramble=True, seed=self.design_seed)
            with warnings.catch_warnings():   # balance needs 2^m points; any count is allowed
                warnings.simplefilter("ignore", UserWarning)
                unit = engine.random(self.samples)
        else:
            unit = qmc.LatinHypercube(d, seed=self.design_seed).random(self.samples)
        low = np.array([lo for _, lo, _ in self.ranges])
        high = np.array([hi for _, _, hi in self.ranges])
        return qmc.scale(unit, low, high)

    def point(self, i: int) -> dict[str, Any]:
        """The values of point ``i`` (grid combination ``i // samples``, draw ``i % samples``)."""
        draws = self.samples if self.ranges else 1
        combo, draw = divmod(i, draws)
        sizes = [len(v) for _, v in self.grid]
        at = np.unravel_index(combo, sizes) if sizes else ()
        values = {name: v[j] for (name, v), j in zip(self.grid, at, strict=True)}
        for (name, _, _), x in zip(self.ranges, self.draws[draw], strict=True):
            values[name] = float(x)
        return values

    def model_of(self, values: dict[str, Any]) -> PwdModel:
        """The loaded model a point names (before its parameters apply)."""
        return self.models[values.get("model", DEFAULT_MODEL)]

    @property
    def chunk_size(self) -> int:
        """Points per task: about :data:`TASK_SECONDS` of work (fixed by the study alone, so
        that the parts of a resumed run line up whatever runs them)."""
        per_point = sum(COST[a] * (max(1, len(self.properties)) if a == "check" else 1)
                        for a in self.analyses)
        if "compare-ql" in self.analyses:
            sessions = self.ql.epochs * self.ql.episodes
            per_point += len(self.seeds) * (QL_SECONDS * sessions / 45000 + QL_EVALUATION)
        return max(1, min(MAX_CHUNK, math.ceil(TASK_SECONDS / max(per_point, 1e-9))))

    @property
    def n_chunks(self) -> int:
        """Tasks the points make."""
        return -(-self.n_points // self.chunk_size)

    def chunk(self, c: int) -> range:
        """The points of task ``c``."""
        return range(c * self.chunk_size, min(self.n_points, (c + 1) * self.chunk_size))


def read_study(path: str | Path) -> Study:
    """Read and validate a study file.

    Raises
    ------
    ModelError
        At the first fault, naming the file and the entry.
    """
    path = Path(path)
    text = read_text(path)
    return _Reader(path).study(parse_toml(path, text), text)


class _Reader(Fields):
    """The study file's sections, read with the model file's typed look-ups."""

    def __init__(self, path: Path):
        super().__init__(path)
        self.path: Path = path

    def study(self, data: dict, text: str) -> Study:
        allowed = {"study", "grid", "ranges", "check", "constrained", "compare-ql"}
        for key in data:
            if key not in allowed:
                self.fail(key, f"unknown section (expected one of: {', '.join(sorted(allowed))})")
        head = self.table(data, "study", "study")
        self.only(head, {"name", "seeds", "analyses", "design", "samples", "design_seed",
                         "choice_rest"}, "study")
        name = head.get("name", self.path.stem)
        if not isinstance(name, str):
            self.fail("study.name", f"must be a string, not {kind(name)}")
        seeds = self.seeds(head.get("seeds", 1))
        analyses = self.analyses(head.get("analyses", ["solve"]))
        design = head.get("design", "grid")
        if design not in DESIGNS:
            self.fail("study.design", f"{design!r} is not a design (use {', '.join(DESIGNS)})")
        grid = self.grid(self.table(data, "grid", "grid", required=False))
        ranges = self.ranges(self.table(data, "ranges", "ranges", required=False), design)
        samples = (self.integer(head, "samples", "study.samples", 1, MAX_POINTS) if ranges
                   else self.optional_integer(head, "samples", "study.samples", 1, MAX_POINTS))
        if "samples" in head and not ranges:
            self.fail("study.samples", "needs [ranges] to draw from")
        design_seed = self.optional_integer(head, "design_seed", "study.design_seed", 0, 2**32 - 1)
        rest = head.get("choice_rest", "continue")
        if rest not in CHOICE_OUTCOMES:
            self.fail("study.choice_rest", f"{rest!r} is not a choice outcome (use "
                      f"{', '.join(CHOICE_OUTCOMES)})")
        varied = [n for n, _ in grid] + [n for n, _, _ in ranges]
        both = sorted(set(n for n, _ in grid) & set(n for n, _, _ in ranges))
        if both:
            self.fail(f"ranges.{both[0]}", "is varied in [grid] too")
        if sum(n.startswith("choice.") for n in varied) == 3 or f"choice.{rest}" in varied:
            self.fail("study.choice_rest", f"the outcome {rest!r} takes what the others leave, "
                      "so it cannot be varied too")
        models, digest = self.models(dict(grid).get("model", (DEFAULT_MODEL,)), text)
        self.fit_models(models, grid, varied)
        extra = self.analysis_sections(data, analyses)
        self.fit_queries(models, extra.get("properties", ()), extra.get("constraint"))
        study = Study(source=str(self.path), digest=digest, name=name, grid=grid, ranges=ranges,
                      design=design, samples=samples or 1, design_seed=design_seed or 0,
                      seeds=seeds, analyses=analyses, choice_rest=rest, models=models, **extra)
        if study.n_points > MAX_POINTS:
            self.fail("grid", f"makes {study.n_points} points; a study has at most {MAX_POINTS}")
        return study

    def seeds(self, value) -> tuple[int, ...]:
        if isinstance(value, int) and not isinstance(value, bool):
            if not 1 <= value <= MAX_SEEDS:
                self.fail("study.seeds", f"must be from 1 to {MAX_SEEDS}, not {value}")
            return tuple(range(value))
        if not isinstance(value, list) or not value:
            self.fail("study.seeds", "must be a count or a non-empty array of seeds")
        for i, s in enumerate(value):
            if isinstance(s, bool) or not isinstance(s, int) or not 0 <= s < 2**63:
                self.fail(f"study.seeds[{i}]", f"must be an integer from 0 to 2^63-1, not {s!r}")
        if len(set(value)) != len(value):
            self.fail("study.seeds", "lists a seed twice")
        return tuple(value)

    def analyses(self, value) -> tuple[str, ...]:
        if not isinstance(value, list) or not value:
            self.fail("study.analyses", f"must be a non-empty array of: {', '.join(ANALYSES)}")
        for i, a in enumerate(value):
            if a not in ANALYSES:
                self.fail(f"study.analyses[{i}]", f"{a!r} is not an analysis (use "
                          f"{', '.join(ANALYSES)})")
        if len(set(value)) != len(value):
            self.fail("study.analyses", "lists an analysis twice")
        return tuple(value)

    def grid(self, table: dict) -> tuple[tuple[str, tuple[Any, ...]], ...]:
        out: list[tuple[str, tuple[Any, ...]]] = []
        for name, values in _flatten(table):
            entry = f"grid.{name}"
            self.name(name, entry)
            if name in dict(out):
                self.fail(entry, "is given twice (as a dotted key and as a quoted one)")
            if not isinstance(values, list) or not values:
                self.fail(entry, f"must be a non-empty array of values, not {kind(values)}")
            out.append((name, tuple(self.value(name, v, f"{entry}[{i}]")
                                    for i, v in enumerate(values))))
            if len(set(out[-1][1])) != len(values):
                self.fail(entry, "lists a value twice")
        return tuple(out)

    def ranges(self, table: dict, design: str) -> tuple[tuple[str, float, float], ...]:
        out: list[tuple[str, float, float]] = []
        for name, bounds in _flatten(table):
            entry = f"ranges.{name}"
            if name in (n for n, _, _ in out):
                self.fail(entry, "is given twice (as a dotted key and as a quoted one)")
            if design == "grid":
                self.fail(entry, "ranges are drawn by a design: set study.design to "
                          "latin-hypercube or sobol (or give the values in [grid])")
            self.name(name, entry)
            if name in params.CATEGORICAL or params.is_integer(name):
                self.fail(entry, "takes discrete values: give them in [grid]")
            if not isinstance(bounds, list) or len(bounds) != 2:
                self.fail(entry, "must be [low, high]")
            low, high = (self.value(name, b, f"{entry}[{i}]") for i, b in enumerate(bounds))
            if not low < high:
                self.fail(entry, f"low {low} must be below high {high}")
            out.append((name, low, high))
        return tuple(out)

    def name(self, name: str, entry: str) -> None:
        fault = params.kind_of(name)
        if fault:
            self.fail(entry, fault)

    def value(self, name: str, v, entry: str):
        if name in params.CATEGORICAL:
            if not isinstance(v, str):
                self.fail(entry, f"must be a string, not {kind(v)}")
            return v
        if params.is_integer(name):
            if isinstance(v, bool) or not isinstance(v, int):
                self.fail(entry, f"must be an integer, not {kind(v)}")
        elif isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
            self.fail(entry, f"must be a finite number, not {v!r}")
        head, _, setting = name.partition(".")
        if head == "episode":       # the model file's own rules for [episode]
            from ..model.fields import Fields
            from ..model.reader import read_episode
            try:
                read_episode(Fields(self.path),
                             {**dataclasses.asdict(EpisodeSettings()), setting: v})
            except ModelError as exc:
                self.fail(entry, exc.fault)
            return v if params.is_integer(name) else float(v)
        if head == "ql":
            try:
                dataclasses.replace(ProtocolSettings(), **{setting: v}).validate()
            except ModelError as exc:
                self.fail(entry, exc.fault)
            return v
        if head == "choice" and not 0.0 <= v <= 1.0:
            self.fail(entry, f"a probability must be in [0, 1], not {v}")
        return float(v) + 0.0

    def models(self, specs, study_text: str) -> tuple[dict[str, PwdModel], str]:
        digest = hashlib.sha256(study_text.encode())
        models = {}
        for i, spec in enumerate(specs):
            local = self.path.parent / spec
            target = local if local.is_file() else spec
            try:
                model = load_model(target)
            except ModelError as exc:
                entry = f"grid.model[{i}]" if specs != (DEFAULT_MODEL,) else "grid.model"
                self.fail(entry, f"{exc}")
            models[spec] = model
            digest.update(read_text(Path(model.source)).encode())
        return models, digest.hexdigest()

    def fit_models(self, models: dict[str, PwdModel], grid, varied: list[str]) -> None:
        for spec, model in models.items():
            found = params.check_names(model, varied)
            if found:
                self.fail(f"grid.{found[0]}" if found[0] in dict(grid) else f"ranges.{found[0]}",
                          found[1])
            for i, r in enumerate(dict(grid).get("reward", ())):
                if r not in model.reward_sets:
                    self.fail(f"grid.reward[{i}]", f"model {spec!r} has no reward set {r!r} "
                              f"(it has {', '.join(model.reward_sets)})")

    def fit_queries(self, models: dict[str, PwdModel], properties, constraint) -> None:
        """Each property and the constraint must make sense on each model (its labels and
        reward structures), before any work."""
        if not properties and constraint is None:
            return
        from ..checking.kernel import kernel_model
        from ..checking.safety import constraint_cost
        from ..mdp.props.check import validate
        from ..mdp.props.parse import parse_property
        for model in models.values():
            checked = kernel_model(model)
            for i, text in enumerate(properties):
                try:
                    validate(checked.explicit(), parse_property(text))
                except ModelError as exc:
                    self.fail(f"check.properties[{i}]", f"{exc.entry}: {exc.fault}")
            if constraint is not None:
                try:
                    constraint_cost(checked.aug, parse_property(constraint))
                except ModelError as exc:
                    self.fail("constrained.constraint", f"{exc.entry}: {exc.fault}")

    def analysis_sections(self, data: dict, analyses: tuple[str, ...]) -> dict:
        out: dict[str, Any] = {}
        for key, needs in (("check", "check"), ("constrained", "constrained"),
                           ("compare-ql", "compare-ql")):
            if key in data and needs not in analyses:
                self.fail(key, f"the study does not run {needs!r} (add it to study.analyses)")
        if "check" in analyses:
            from ..mdp.props.parse import parse_property
            table = self.table(data, "check", "check")
            self.only(table, {"properties"}, "check")
            props = table.get("properties")
            if not isinstance(props, list) or not props:
                self.fail("check.properties", "must be a non-empty array of properties")
            for i, text in enumerate(props):
                if not isinstance(text, str):
                    self.fail(f"check.properties[{i}]", f"must be a string, not {kind(text)}")
                try:
                    parse_property(text)
                except ModelError as exc:
                    self.fail(f"check.properties[{i}]", f"{exc.entry}: {exc.fault}")
            out["properties"] = tuple(props)
        if "constrained" in analyses:
            from ..mdp.props.parse import parse_property
            table = self.table(data, "constrained", "constrained")
            self.only(table, {"constraint"}, "constrained")
            text = table.get("constraint")
            if not isinstance(text, str):
                self.fail("constrained.constraint", "must be a property string, e.g. "
                          "'P<=0.3 [F \"stopped\"]'")
            try:
                parse_property(text)
            except ModelError as exc:
                self.fail("constrained.constraint", f"{exc.entry}: {exc.fault}")
            out["constraint"] = text
        if "compare-ql" in analyses:
            table = self.table(data, "compare-ql", "compare-ql", required=False)
            self.only(table, {"variant", *params.QL_SETTINGS}, "compare-ql")
            variant = table.get("variant", "revised")
            if variant not in VARIANTS:
                self.fail("compare-ql.variant", f"{variant!r} is not a variant (use "
                          f"{', '.join(VARIANTS)})")
            settings = {k: v for k, v in table.items() if k != "variant"}
            for k, v in settings.items():
                expected = type(getattr(ProtocolSettings(), k))
                if isinstance(v, bool) != (expected is bool) or not isinstance(v, expected | int):
                    self.fail(f"compare-ql.{k}", f"must be {kind(expected())}, not {kind(v)}")
            try:
                ql = ProtocolSettings(**settings)
                ql.validate()
            except ModelError as exc:
                self.fail(f"compare-ql.{exc.option if hasattr(exc, 'option') else ''}",
                          exc.fault)
            out["variant"], out["ql"] = variant, ql
        return out


def _flatten(table: dict, prefix: str = ""):
    """(dotted name, leaf) of a table whose keys may nest (``knobs.x = ...`` is
    ``{"knobs": {"x": ...}}``)."""
    for key, value in table.items():
        name = f"{prefix}{key}"
        if isinstance(value, dict):
            yield from _flatten(value, name + ".")
        else:
            yield name, value
