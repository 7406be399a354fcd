"""The sensitivity analysis: every section of the report computed exactly, as the data that
``report.json`` holds (:func:`analyse`); :mod:`.render` turns it into Markdown, HTML and figures."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..mdp.errors import OptionError, check_float, check_int
from ..model import PwdModel
from ..pwd.exact import solve_compiled
from ..pwd.forms import compile_episodic
from .gradient import gradients, knob_gradients, top_directions
from .robust import nominal_actions, nominal_offers, robust_backward_induction
from .sampling import MAX_CONCENTRATION, MAX_SAMPLES, Samples, sample_models
from .switching import direction_intervals, knob_intervals

QUANTILES = (0.05, 0.25, 0.5, 0.75, 0.95)


@dataclass
class Sensitivity:
    """The analysis: ``data`` is what report.json holds; ``samples`` the drawn models'
    answers (for the figures), if any were drawn."""

    model: PwdModel
    data: dict
    samples: Samples | None


def check_settings(samples: int, concentration: float, radii: tuple[float, ...],
                   seed: int) -> None:
    """Raise :class:`~rtplan.mdp.errors.OptionError` for the first setting out of its domain
    (before any work)."""
    check_int("samples", samples, 0, MAX_SAMPLES)
    check_float("concentration", concentration, 0.0, MAX_CONCENTRATION, low_open=True)
    if not radii:
        raise OptionError("radius", "", "needs at least one radius")
    for rho in radii:
        # an L1 distance between two distributions is at most 2
        check_float("radius", rho, 0.0, 2.0)
    check_int("seed", seed, 0, 2**63 - 1)


# what the progress counts, in the time of one drawn model: a switching interval costs ~20
# exact re-solves, ~800 drawn models' worth (measured on the bundled model, ~0.4 s vs 0.5 ms)
SWITCHING_COST = 800.0


def progress_total(model: PwdModel, samples: int, switching: bool, directions: int = 5
                   ) -> float:
    """The work :func:`analyse` reports to its ``progress``, in its units."""
    intervals = (len(model.knobs) + directions) if switching else 0
    return samples + SWITCHING_COST * intervals


def analyse(model: PwdModel, reward_set: str | None = None, samples: int = 1000,
          concentration: float = 50.0, radii: tuple[float, ...] = (0.05, 0.1, 0.2),
          seed: int = 0, switching: bool = True, directions: int = 5,
          progress=None, posterior: bool = False) -> Sensitivity:
    """The sensitivity report of one model and reward set: every section of ``rtplan
    sensitivity``.

    Parameters
    ----------
    model : PwdModel
    reward_set : str, optional
        Default: the model's.
    samples : int
        Models drawn for the uncertainty section (0: none).
    concentration : float
        C: each drawn row is Dirichlet(C x the nominal row), as if estimated from C
        observations.
    radii : tuple of float
        The L1 radii of the robust values.
    seed : int
        The draws' seed: the same seed gives the same numbers.
    switching : bool
        Find the switching points of the knobs (exact re-solves and bisection).
    directions : int
        How many of the steepest directions the report details.
    progress : callable, optional
        Called as the switching points and the drawn models are done, with the work done in
        the units of :func:`progress_total` (time, so that a bar moves at the pace of the work).
    posterior : bool
        Draw from the model's own posterior (a fitted model, :class:`rtplan.model.Posterior`)
        instead, and rank the rows by their share of the value's posterior variance
        (:func:`posterior_ranking`).

    Returns
    -------
    Sensitivity
        The gradients, margins, switching points, draws and robust values, and the data the
        report is written from.
    """
    reward_set = model.reward_set(reward_set)
    check_settings(samples, concentration, radii, seed)
    if posterior and model.posterior is None:
        raise OptionError("posterior", model.name, "the model records no posterior (fit one "
                          "with rtplan fit)")
    aug = compile_episodic(model, reward_set)
    nominal = solve_compiled(aug)
    sol = nominal.solution
    at_k = nominal.decision_k()
    names = model.state_names
    grads = gradients(aug, sol)
    knobs = knob_gradients(aug, grads)
    top = top_directions(aug, grads, 20)
    data = {
        "model": model.name, "source": model.source, "reward": reward_set,
        "nominal": {"value": nominal.value, "p_stop": nominal.evaluation.p_stop,
                    "strategy": nominal.first_round()},
        "states": names,               # the order of the gradient tables' rows and columns
        "gradient": {"value": {a: grads.value[i] for i, a in enumerate(model.actions)},
                     "p_stop": {a: grads.p_stop[i] for i, a in enumerate(model.actions)}},
        "knob_gradient": knobs,
        "top_directions": top,
        "margins": nominal.margins(),
        "decision_k": at_k,
    }
    def per_interval(n: int) -> None:
        if progress is not None:
            progress(n * SWITCHING_COST)

    if switching:
        data["switching"] = {
            "knobs": [iv.as_dict() for iv in knob_intervals(model, reward_set, at_k,
                                                            progress=per_interval)]
            if model.family else [],
            "directions": [iv.as_dict() for iv in direction_intervals(
                model, reward_set, at_k, top[:directions], progress=per_interval)],
        }
    row_concentration = None
    if posterior:
        assert model.posterior is not None
        row_concentration = model.posterior.row_concentration()
        data["posterior"] = posterior_ranking(model, grads.value, row_concentration)
    sampled = None
    if samples > 0:
        s = sampled = sample_models(
            aug, sol, at_k, samples,
            concentration if row_concentration is None else row_concentration, seed,
            progress=progress)
        data["samples"] = {
            "n": samples, "seed": seed,
            "concentration": concentration if row_concentration is None else "posterior",
            "quantiles": list(QUANTILES),
            "value": np.quantile(s.value, QUANTILES), "p_stop": np.quantile(s.p_stop, QUANTILES),
            "regret": {"mean": float(s.regret.mean()),
                       "quantiles": np.quantile(s.regret, QUANTILES)},
            "stability": dict(zip(names, s.stability, strict=True)),
        }
    nominal_dec = nominal_actions(aug, sol.policy)
    position = {int(x): i for i, x in enumerate(aug.decision_states)}
    table = [position[aug.state(s, at_k[n], 1)] for s, n in enumerate(names)]
    robust = []
    for rho in radii:
        worst = robust_backward_induction(aug, rho, nominal_dec,
                                          nominal_offers(aug, sol.policy))[0][0, aug.mdp.initial]
        values, chosen = robust_backward_induction(aug, rho)
        robust.append({"radius": rho, "nominal_worst_case": float(worst),
                       "robust_optimum": float(values[0, aug.mdp.initial]),
                       "robust_strategy": {n: model.actions[chosen[0, i]]
                                           for n, i in zip(names, table, strict=True)}})
    data["robust"] = robust
    data["summary"] = summary(data, model)
    return Sensitivity(model=model, data=data, samples=sampled)


def posterior_ranking(model: PwdModel, gradient: np.ndarray, alpha0: np.ndarray,
                      top: int = 20) -> dict:
    """Each (action, state) row's share of the optimal value's posterior variance, to first
    order: a row p ~ Dirichlet(alpha0 p) has covariance (diag p - p p^T) / (alpha0 + 1), so
    with g = dV/dp over the row it contributes (sum p g^2 - (sum p g)^2) / (alpha0 + 1).
    Rows whose concentration is 0 (no data, no prior) carry no posterior and count 0. The top
    of the list is the row to observe more."""
    P = model.transitions
    mean_g = (P * gradient).sum(-1)
    spread = (P * gradient**2).sum(-1) - mean_g**2
    contribution = np.where(alpha0 > 0, np.maximum(spread, 0) / (alpha0 + 1), 0.0)
    total = float(contribution.sum())
    order = np.argsort(-contribution, axis=None)[:top]
    rows = []
    for flat in order:
        a, s = np.unravel_index(flat, contribution.shape)
        rows.append({"action": model.actions[a], "state": model.state_names[s],
                     "concentration": float(alpha0[a, s]),
                     "share": float(contribution[a, s] / total) if total > 0 else 0.0,
                     "sd": float(np.sqrt(contribution[a, s]))})
    return {"linearised_sd": float(np.sqrt(total)), "rows": rows}


def summary(data: dict, model: PwdModel) -> str:
    """What to measure first, written from the numbers."""
    parts = []
    top = data["top_directions"][:3]
    if top:
        items = "; ".join(f"after *{d['action']}* in {d['state']}, {d['from']} vs {d['to']} "
                          f"(dV/dp = {d['dvalue']:.1f})" for d in top)
        parts.append(f"The value of the optimal strategy depends most on these transition "
                     f"probabilities: {items}. These rows are the first to estimate from "
                     "clinical sessions.")
    margins = sorted((e["margin"], s, k, e["best"], e["runner_up"])
                     for s, by_k in data["margins"].items() for k, e in by_k.items()
                     if k == data["decision_k"][s])
    if margins:
        m, s, k, best, runner = margins[0]
        parts.append(f"The closest decision is in {s}: {best} beats {runner} by only {m:.3f} "
                     "in value, so a small error in the model there flips the strategy.")
    if "samples" in data:
        stab = data["samples"]["stability"]
        weakest = sorted(stab, key=stab.get)[:3]
        c = data["samples"]["concentration"]
        drawn = ("Drawn from the posterior the model records" if c == "posterior" else
                 f"If each row were estimated from {c:g} observations")
        parts.append(
            f"{drawn}, the nominal strategy would lose on average "
            f"{data['samples']['regret']['mean']:.2f} in value against the true optimum; its "
            f"action stays optimal least often in {', '.join(weakest)} "
            f"({', '.join(f'{stab[w]:.0%}' for w in weakest)} of the drawn models).")
    if data.get("switching", {}).get("knobs"):
        narrow = min(data["switching"]["knobs"],
                     key=lambda iv: min(iv["nominal"] - iv["low"], iv["high"] - iv["nominal"]))
        parts.append(f"Of the model's knobs, {narrow['name']} is the most fragile: the strategy "
                     f"holds only for {narrow['low']:.3f} < {narrow['name']} < "
                     f"{narrow['high']:.3f} (nominal {narrow['nominal']:g}).")
    if data["robust"]:
        r = data["robust"][-1]
        parts.append(f"If every row may be off by {r['radius']:g} in L1 distance, the nominal "
                     f"strategy is guaranteed {r['nominal_worst_case']:.2f} and the robust "
                     f"strategy {r['robust_optimum']:.2f} (nominal value "
                     f"{data['nominal']['value']:.2f}).")
    if "posterior" in data and data["posterior"]["rows"]:
        rows = data["posterior"]["rows"][:3]
        items = "; ".join(f"after *{r['action']}* in {r['state']} ({100 * r['share']:.0f} %, "
                          f"{r['concentration']:g} observations' worth)" for r in rows)
        parts.append(f"Under the posterior the model records, the rows that carry most of the "
                     f"optimal value's variance (sd {data['posterior']['linearised_sd']:.3f} "
                     f"to first order) are: {items}. Observe these rows more first.")
    return " ".join(parts)
