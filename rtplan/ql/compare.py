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
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..mdp.errors import OptionError
from ..model import PwdModel
from ..pwd.evaluate import Evaluation, evaluate, values_of_strategies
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
    metrics: dict[str, float]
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


class _ValueCache:
    """Exact values of stationary (S, K) strategies, computed once per distinct strategy:
    every metric for the rows of the table (:meth:`__call__`), the two values of the curves
    in batches (:meth:`values`)."""

    def __init__(self, aug: EpisodicModel):
        self.aug = aug
        self.seen: dict[bytes, Evaluation] = {}
        self.valued: dict[bytes, tuple[float, float]] = {}

    def __call__(self, actions: np.ndarray) -> Evaluation:
        key = actions.tobytes()
        if key not in self.seen:
            self.seen[key] = evaluate(self.aug, strategy_rows(self.aug, actions))
        return self.seen[key]

    def values(self, policies: np.ndarray) -> list[tuple[float, float]]:
        """(discounted, undiscounted) value of each strategy; the unseen ones in one batch."""
        keys = [p.tobytes() for p in policies]
        fresh = {k: i for i, k in enumerate(keys) if k not in self.valued}
        if fresh:
            found = values_of_strategies(self.aug, policies[list(fresh.values())])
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

    def __init__(self, optimum: ExactResult, model: PwdModel):
        self.metrics = metrics(model)
        self.best = optimum.evaluation.value     # every number in the table from one evaluation
        self.optimum_table = optimum.strategy()
        self.at_k = optimum.decision_k()
        self.rows: list[Row] = []

    def add(self, name: str, source: Evaluation | dict[str, float],
            policy: dict[str, str] | None = None, sd: dict[str, float] | None = None,
            n_seeds: int | None = None, differs: float | None = None,
            policy_seeds: Sequence[int] = (), offers: dict[str, str] | None = None) -> None:
        numbers = source if isinstance(source, dict) else source.as_dict()
        metrics = {m: float(numbers[m]) for m in self.metrics}
        best = self.best
        gap = 100.0 * (best - metrics["value"]) / abs(best) if best else 0.0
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

    def simple_rules(self, model: PwdModel, aug: EpisodicModel) -> None:
        """The rows of ``random``, ``always-<action>`` and (if the model has one) its
        ``clinician-rule``."""
        self.add("random", evaluate(aug, uniform_random(aug)))
        simple = "easy" if "easy" in model.actions else model.actions[0]
        self.add(f"always-{simple}", evaluate(aug, strategy_rows(aug, [simple] * model.n_states)),
                 {st.name: simple for st in model.states})
        if model.clinician is not None:
            rule = model.clinician
            self.add("clinician-rule", evaluate(aug, strategy_rows(aug, rule)),
                     {st.name: model.actions[a] for st, a in zip(model.states, rule, strict=True)})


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
            curve_every: int = 10, threads: int = 2, progress=None) -> Comparison:
    """Every row of the comparison table, each an exact evaluation. ``progress``, if given, is
    called with 1 twice per Q-learning run: when the run ends and when its exact-value curve
    (every ``curve_every``-th epoch's greedy strategy) is evaluated.

    Raises
    ------
    ModelError
        For settings out of their domain (before any work).
    """
    reward_set = model.reward_set(reward_set)
    _check_arguments(variants, seeds, settings)
    aug = compile_episodic(model, reward_set)
    optimum = solve_compiled(aug)
    table = _Rows(optimum, model)
    notes = []
    table.add("optimum", optimum.evaluation, differs=0,   # time-dependent: its table is solve's
              offers=optimum.offers())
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
        table.add("stationary-optimum",
                  evaluate(aug, strategy_rows(aug, stat_actions, offers)),
                  policy_table(model, stat_actions, table.at_k), offers=found)

    cache = _ValueCache(aug)
    runs, curves = {}, {}
    curve_epochs = np.unique(np.concatenate([np.arange(0, settings.epochs, curve_every),
                                             [settings.epochs - 1]]))
    for variant in variants:
        runs[variant] = run_seeds(aug, variant, list(seeds), settings, threads, progress)
        table.learner(variant, model, runs[variant], cache)
        curves[variant] = np.array([_curve(cache, r.greedy_policies[curve_epochs], progress)
                                    for r in runs[variant]])
    table.simple_rules(model, aug)
    return Comparison(model=model, reward_set=reward_set, aug=aug, optimum=optimum,
                      rows=table.rows, runs=runs, curves=curves, curve_epochs=curve_epochs,
                      settings=settings, notes=notes)
