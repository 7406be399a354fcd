"""What ``rtplan compare-ql`` reports: learned and simple strategies, evaluated exactly.

Every row is the exact evaluation, on the episodic model, of one strategy:

* ``optimum``: backward induction (time-dependent);
* ``stationary-optimum``: the optimal strategy of the stationary form, over (s, k) (only for
  gamma < 1: the stationary form is the discounted infinite-horizon problem);
* one row per Q-learning variant: its final strategy pi*' (mean and sd over seeds);
* ``random``, ``always-easy``, ``clinician-rule`` (comfort if Neg, repeat if confused, else
  easy).

``gap_pct`` is the shortfall in discounted value relative to the optimum, in percent;
``differs`` counts the PwD states where the strategy's action (at the first k with which a
session decides in the state) differs from the optimum's first-round action.

Under noisy perception (``perception``), the learners train on what the robot perceives
(the sessions follow the product chain of :mod:`rtplan.perception.product`, their tables are
indexed by the perceived state and run) and every row is the exact evaluation of its strategy
acting on perceptions; ``optimum`` is then perfect perception's optimum acting on
perceptions (the naive deployment), the rows ``best-lower-bound`` and ``best-upper-bound``
bound the best strategy acting on perceptions (:mod:`rtplan.mdp.beliefs`; the lower one is a
controller's exact evaluation), and ``gap_pct`` is measured against the upper bound.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..mdp.errors import OptionError
from ..model import PwdModel
from ..model.perception import Perception
from ..pwd.evaluate import Evaluation, batch_rows, evaluate
from ..pwd.exact import ExactResult, solve_compiled, solve_exact
from ..pwd.forms import EpisodicModel, compile_episodic
from ..strategies.rows import strategy_rows, uniform_random
from .protocol import ProtocolResult, ProtocolSettings, check_seed, check_variant, run_seeds

DEFAULT_SETTINGS = ProtocolSettings()     # the paper's


def metrics(model: PwdModel) -> tuple[str, ...]:
    """The metrics of a row, by the names :meth:`Evaluation.as_dict` gives them."""
    return ("value", "value_undiscounted", "p_stop", "expected_rounds",
            f"expected_{model.good_measure}", "bad_share")


@dataclass
class Row:
    """One strategy's row of the table: its exact metrics (means over seeds for a learner),
    its gap to the optimum, how many states' actions differ from the optimum's."""

    name: str
    metrics: dict[str, float | None]
    gap_pct: float
    differs: float | None
    policy: dict[str, str] | None = None         # {state: action} while no choice is due
    sd: dict[str, float] = field(default_factory=dict)
    seeds: int | None = None
    policy_seeds: list[int] = field(default_factory=list)   # a learner's: whose pi*' policy is
    offers: dict[str, str] | None = None   # where the robot chooses the kind: its offer per state

    def as_dict(self) -> dict:
        """The row as ``compare-ql --json`` prints it."""
        out: dict[str, Any] = {"name": self.name, **self.metrics, "gap_pct": self.gap_pct,
               "differs": self.differs}
        if self.policy is not None:
            out["policy"] = self.policy
        if self.offers is not None:
            out["offers"] = self.offers
        if self.seeds is not None:
            out["seeds"] = self.seeds
            out["sd"] = self.sd
            out["policy_seeds"] = self.policy_seeds
        return out


@dataclass
class Comparison:
    """Everything ``compare-ql`` reports: the rows, each learner's runs and exact-value curves,
    and ``notes`` on rows left out (and why)."""

    model: PwdModel
    reward_set: str
    aug: EpisodicModel
    optimum: ExactResult
    rows: list[Row]
    runs: dict[str, list[ProtocolResult]]
    curves: dict[str, np.ndarray]   # variant -> (seeds, points, 2): exact discounted, undiscounted
    curve_epochs: np.ndarray
    settings: ProtocolSettings
    notes: list[str] = field(default_factory=list)

    def within_one_percent(self, variant: str) -> list[int | None]:
        """Per seed: the first epoch at which the exact value of the greedy strategy comes
        within 1 % of its final value."""
        out = []
        for curve in self.curves[variant][:, :, 0]:
            final = curve[-1]
            close = np.flatnonzero(np.abs(curve - final) <= 0.01 * abs(final))
            out.append(int(self.curve_epochs[close[0]]) if close.size else None)
        return out


def policy_table(model: PwdModel, actions: np.ndarray, at_k: dict[str, int]) -> dict[str, str]:
    """{state: action} at the k each state is decided with; ``actions`` shape (S, K)."""
    return {st.name: model.actions[actions[s, at_k[st.name]]] for s, st in enumerate(model.states)}


def states_differing(policy: dict[str, str], optimum: dict[str, dict[int, str]],
                     at_k: dict[str, int]) -> int:
    """In how many PwD states ``policy`` (:func:`policy_table`) differs from the optimum's
    action (``ExactResult.strategy()``) at the k each state is decided with."""
    return sum(policy[state] != optimum[state][at_k[state]] for state in policy)


class _Judge:
    """Exact evaluation of strategies on the model's rows (chosen rows, or row weights):
    seen exactly, or, with a perceived session, acting on perceptions (its product chain)."""

    def __init__(self, aug: EpisodicModel, session=None):
        self.aug, self.session = aug, session

    def __call__(self, rows: np.ndarray) -> Evaluation:
        if self.session is None:
            return evaluate(self.aug, rows)
        return evaluate(self.session.product, self.session.product_rows(rows))

    def values(self, rows: np.ndarray) -> np.ndarray:
        """(discounted, undiscounted) values of many strategies' rows, shape (B, 2)."""
        if self.session is None:
            return self.aug.finite.values_of(rows)
        product = self.session.product
        return product.finite.values_of(self.session.product_rows(rows))


class _ValueCache:
    """Exact values of stationary (S, K) strategies, computed once per distinct strategy:
    every metric for the rows of the table (:meth:`__call__`), the two values of the curves
    in batches (:meth:`values`)."""

    def __init__(self, aug: EpisodicModel, judge: _Judge):
        self.aug = aug
        self.judge = judge
        self.seen: dict[bytes, Evaluation] = {}
        self.valued: dict[bytes, tuple[float, float]] = {}

    def __call__(self, actions: np.ndarray) -> Evaluation:
        key = actions.tobytes()
        if key not in self.seen:
            self.seen[key] = self.judge(strategy_rows(self.aug, actions))
        return self.seen[key]

    def values(self, policies: np.ndarray) -> list[tuple[float, float]]:
        """(discounted, undiscounted) value of each strategy; the unseen ones in one batch."""
        keys = [p.tobytes() for p in policies]
        fresh = {k: i for i, k in enumerate(keys) if k not in self.valued}
        if fresh:
            found = self.judge.values(batch_rows(self.aug, policies[list(fresh.values())]))
            self.valued.update({k: (float(v[0]), float(v[1]))
                                for k, v in zip(fresh, found, strict=True)})
        return [self.valued[k] for k in keys]


def _curve(cache: _ValueCache, policies: np.ndarray, progress) -> list[tuple[float, float]]:
    """(discounted, undiscounted) exact value of each strategy; one tick when done."""
    values = cache.values(policies)
    if progress is not None:
        progress(1)
    return values


class _Rows:
    """The table's rows as they are added, each measured against the optimum: its gap, and
    in how many states its policy differs."""

    def __init__(self, optimum: ExactResult, model: PwdModel, best: float | None = None):
        self.metrics = metrics(model)
        # every number in the table from one evaluation (or the proven bound under noise)
        self.best = optimum.evaluation.value if best is None else best
        self.optimum_table = optimum.strategy()
        self.at_k = optimum.decision_k()
        self.rows: list[Row] = []

    def add(self, name: str, source: Evaluation | Mapping[str, float | None],
            policy: dict[str, str] | None = None, sd: dict[str, float] | None = None,
            n_seeds: int | None = None, differs: float | None = None,
            policy_seeds: Sequence[int] = (), offers: dict[str, str] | None = None) -> None:
        numbers = source.as_dict() if isinstance(source, Evaluation) else source
        metrics: dict[str, float | None] = {
            m: None if (v := numbers[m]) is None else float(v) for m in self.metrics}
        best, value = self.best, metrics["value"]
        assert value is not None            # every row has a value
        gap = 100.0 * (best - value) / abs(best) if best else 0.0
        if differs is None and policy is not None:
            differs = states_differing(policy, self.optimum_table, self.at_k)
        self.rows.append(Row(name=name, metrics=metrics, gap_pct=gap, differs=differs,
                             policy=policy, sd=sd or {}, seeds=n_seeds,
                             policy_seeds=list(policy_seeds), offers=offers))

    def learner(self, variant: str, model: PwdModel, results: list[ProtocolResult],
                cache: _ValueCache) -> None:
        """A Q-learning variant's row: the mean and sd over seeds of its final strategy's
        metrics; the policy column is the pi*' that most seeds found."""
        at_k = self.at_k
        per_seed = [{**cache(r.best.policy).as_dict(),
                     "differs": states_differing(policy_table(model, r.best.policy, at_k),
                                                 self.optimum_table, at_k)}
                    for r in results]
        mean = {m: float(np.mean([p[m] for p in per_seed])) for m in (*self.metrics, "differs")}
        sd = {m: float(np.std([p[m] for p in per_seed], ddof=1)) if len(per_seed) > 1 else 0.0
              for m in (*self.metrics, "differs")}
        keys = [r.best.policy.tobytes() for r in results]
        most = keys[max(range(len(keys)), key=lambda i: keys.count(keys[i]))]
        common = results[keys.index(most)].best.policy
        K = len(next(iter(self.optimum_table.values())))
        offers = {st.name: model.offers[common[s, K]] for s, st in enumerate(model.states)} \
            if common.shape[1] > K else None
        self.add(variant, mean, policy_table(model, common, at_k), sd, len(results),
                 mean["differs"], [r.seed for r, k in zip(results, keys, strict=True) if k == most],
                 offers)

    def simple_rules(self, model: PwdModel, aug: EpisodicModel, judge: _Judge) -> None:
        """The rows of ``random``, ``always-<action>`` and (if the model has one) its
        ``clinician-rule``."""
        self.add("random", judge(uniform_random(aug)))
        simple = "easy" if "easy" in model.actions else model.actions[0]
        self.add(f"always-{simple}", judge(strategy_rows(aug, [simple] * model.n_states)),
                 {st.name: simple for st in model.states})
        if model.clinician is not None:
            rule = model.clinician
            self.add("clinician-rule", judge(strategy_rows(aug, rule)),
                     {st.name: model.actions[a] for st, a in zip(model.states, rule, strict=True)})


@dataclass(frozen=True)
class _Bounds:
    lower: float
    upper: float
    method: str
    controller_numbers: dict[str, float]


def _perceived(model: PwdModel, perception: Perception, reward_set: str,
               optimum: ExactResult, time_limit: float):
    """The perceived session, the arrays its learners sample, and the bounds on the best
    strategy acting on perceptions (seeded by the optimum acting on them)."""
    from ..mdp.beliefs import belief_bounds
    from ..mdp.pomdp import evaluate_controller
    from ..perception.product import perceived_session
    from ..perception.report import observed_pomdp
    from .arrays import perceived_arrays, sim_arrays
    session = perceived_session(model, perception, reward_set)
    seen, product = session.seen, session.product
    perceived = seen.pwd[session.observation]
    sim = perceived_arrays(sim_arrays(product), perceived, model.n_states, model.change_to)
    pomdp = observed_pomdp(session)
    found = belief_bounds(pomdp, optimum.solution.policy - seen.mdp.row_start[:-1],
                          time_limit=time_limit)
    mdp = product.mdp
    numbers = evaluate_controller(pomdp, found.controller, {
        "value_undiscounted": mdp.reward, "p_stop": product.stop_step,
        "expected_rounds": (~product.terminal[mdp.row_state]).astype(float),
        f"expected_{model.good_measure}": product.row_measures["good"]})
    return session, sim, _Bounds(lower=found.lower, upper=found.upper, method=found.method,
                                 controller_numbers=numbers)


def _check_arguments(variants: tuple[str, ...], seeds: Sequence[int],
                     settings: ProtocolSettings) -> None:
    settings.validate()
    for variant in variants:
        check_variant(variant)
    if not seeds:
        raise OptionError("seeds", 0, "must be at least 1")
    for seed in seeds:
        check_seed(seed)


def compare(model: PwdModel, reward_set: str | None = None,
            variants: tuple[str, ...] = ("revised", "standard", "counter-aware"),
            seeds: Sequence[int] = (0,), settings: ProtocolSettings = DEFAULT_SETTINGS,
            curve_every: int = 10, threads: int = 2, progress=None,
            perception: Perception | None = None, time_limit: float = 10.0) -> Comparison:
    """Every row of the comparison table, each an exact evaluation. ``progress``, if given, is
    called with 1 twice per Q-learning run: when the run ends and when its exact-value curve
    (every ``curve_every``-th epoch's greedy strategy) is evaluated. With ``perception``, the
    learners act on what the robot perceives (see the module docstring); the bounds on the
    best strategy are refined for ``time_limit`` seconds.

    Raises
    ------
    ModelError
        For settings out of their domain (before any work).
    """
    reward_set = model.reward_set(reward_set)
    _check_arguments(variants, seeds, settings)
    aug = compile_episodic(model, reward_set)
    optimum = solve_compiled(aug)
    session = sim = bounds = None
    notes = []
    if perception is not None:
        session, sim, bounds = _perceived(model, perception, reward_set, optimum, time_limit)
        notes.append(f"noisy perception: every row acts on what the robot perceives; the best "
                     f"strategy acting on perceptions lies in [{bounds.lower:.6g}, "
                     f"{bounds.upper:.6g}] ({bounds.method}); gap_pct is against the upper "
                     "bound")
    judge = _Judge(aug, session)
    table = _Rows(optimum, model, None if bounds is None else bounds.upper)
    table.add("optimum", judge(optimum.solution.policy), differs=0,   # time-dependent: its
              offers=optimum.offers())                                  # table is solve's
    if bounds is not None:
        # what a bound does not say is None: the upper bound is a value only
        table.add("best-lower-bound", {m: bounds.controller_numbers.get(m)
                                       for m in table.metrics})
        table.add("best-upper-bound", {m: bounds.upper if m == "value" else None
                                       for m in table.metrics})
    if model.episode.gamma >= 1:
        notes.append("no stationary-optimum row: the stationary form is the discounted "
                     "infinite-horizon problem, and this model has gamma = 1")
    else:
        stationary = solve_exact(model, reward_set, "stationary")
        stat_actions = np.array([[model.actions.index(stationary.action_at(s, k))
                                  for k in range(aug.choice_after)]
                                 for s in range(model.n_states)])
        found = stationary.offers()
        offers = None if found is None else \
            np.array([model.offers.index(found[name]) for name in model.state_names])
        table.add("stationary-optimum", judge(strategy_rows(aug, stat_actions, offers)),
                  policy_table(model, stat_actions, table.at_k), offers=found)

    cache = _ValueCache(aug, judge)
    runs, curves = {}, {}
    curve_epochs = np.unique(np.concatenate([np.arange(0, settings.epochs, curve_every),
                                             [settings.epochs - 1]]))
    for variant in variants:
        runs[variant] = run_seeds(aug, variant, list(seeds), settings, threads, progress, sim)
        table.learner(variant, model, runs[variant], cache)
        curves[variant] = np.array([_curve(cache, r.greedy_policies[curve_epochs], progress)
                                    for r in runs[variant]])
    table.simple_rules(model, aug, judge)
    return Comparison(model=model, reward_set=reward_set, aug=aug, optimum=optimum,
                      rows=table.rows, runs=runs, curves=curves, curve_epochs=curve_epochs,
                      settings=settings, notes=notes)
