"""Exact evaluation of a given strategy on a compiled model; P_min / P_max of stopping.

A strategy is given as the chosen kernel row of every augmented state: shape (n_states,) for a
stationary strategy, (horizon, n_states) for a time-dependent one (a backward-induction
policy). :func:`strategy_rows` turns a strategy over PwD states, or over (PwD state, k), into
rows; the forced choice is taken wherever it is due. A stochastic stationary strategy is given
as a weight per row (:func:`uniform_random`); it is evaluated through its Markov chain.

Episodic form (distribution ``d_t`` of the augmented state after t rounds, ``d_0`` = start):

* ``value``            = sum_t gamma^t  d_t . r_pi_t   (expected discounted return)
* ``value_undiscounted`` = sum_t d_t . r_pi_t
* ``p_stop``           = d_T(stopped)                  (the PwD stops within the session)
* ``expected_rounds``  = sum_t d_t(not stopped, not ended)
* ``expected_good``    = expected number of rounds in which a learnable action led to a good
                         moment (the model's ``good_rule``; in the paper's model a relevant
                         response, reported as ``expected_rr``)
* ``bad_share``        = E[rounds after which the PwD is in a bad moment] / E[rounds]

Stationary form: the same quantities over the infinite horizon, from linear solves (the
undiscounted ones are infinite unless the PwD stops almost surely).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from ..mdp import MDP, evaluate_rows
from ..mdp.horizon import FiniteHorizon
from .forms import CompiledModel, EpisodicModel


@dataclass(frozen=True)
class Evaluation:
    r"""The exact numbers of one strategy from the start.

    With ``d_t`` the distribution of the augmented state after t rounds (episodic form) and
    ``r_pi_t`` the strategy's expected reward in round t:

    .. math::

        \text{value} = \sum_t \gamma^t\, d_t \cdot r_{\pi,t}, \qquad
        \text{value\_undiscounted} = \sum_t d_t \cdot r_{\pi,t}, \qquad
        \text{p\_stop} = d_T(\text{stopped}).

    The stationary form gives the same quantities over the infinite horizon, from linear
    solves.

    Parameters
    ----------
    value : float
        The expected discounted return.
    value_undiscounted : float
        The expected return, undiscounted (infinite in the stationary form unless the PwD stops
        almost surely).
    p_stop : float
        The probability that the PwD stops the session.
    expected_rounds : float
        The expected rounds before the session stops or ends.
    expected_good : float
        The expected number of rounds in which a learnable action led to a good moment (the
        model's ``good_rule``; in the paper's model a relevant response).
    bad_share : float
        E[rounds after which the PwD is in a bad moment] / E[rounds].
    good_measure : str
        What the model calls the good-moment count (``rr`` in the paper's model).
    """

    value: float
    value_undiscounted: float
    p_stop: float
    expected_rounds: float
    expected_good: float
    bad_share: float
    good_measure: str = "good"     # what the model calls the good-moment count

    def as_dict(self) -> dict:
        """The numbers by name.

        Returns
        -------
        dict of str to float
            The fields, the good-moment count named ``expected_<good_measure>``.
        """
        numbers = asdict(self)
        good = numbers.pop("good_measure")
        return {(f"expected_{good}" if k == "expected_good" else k): v
                for k, v in numbers.items()}


def evaluate(aug: CompiledModel, strategy: np.ndarray) -> Evaluation:
    """Evaluate a strategy exactly from the start state.

    Parameters
    ----------
    aug : CompiledModel
        The compiled model.
    strategy : ndarray
        The chosen kernel row of every augmented state: int, shape (n_states,) for a
        stationary strategy or, episodic form, (horizon, n_states) for a time-dependent one
        (:func:`~rtplan.strategies.rows.strategy_rows` builds it from actions); or row weights,
        float, shape (n_rows,), for a stochastic stationary strategy (such as
        :func:`uniform_random`), evaluated through its Markov chain.

    Returns
    -------
    Evaluation

    Raises
    ------
    ValueError
        For row weights of the wrong shape.
    """
    strategy = np.asarray(strategy)
    mdp, measures = aug.mdp, aug.row_measures
    if strategy.dtype.kind == "f":
        if strategy.shape != (mdp.n_rows,):
            raise ValueError(f"row weights need shape ({mdp.n_rows},), not {strategy.shape}")
        # the strategy's Markov chain: one row per state, measures mixed by the weights
        measures = {name: np.bincount(mdp.row_state, weights=strategy * m,
                                      minlength=mdp.n_states) for name, m in measures.items()}
        mdp, strategy = mdp.mixture(strategy), np.arange(mdp.n_states)
    if isinstance(aug, EpisodicModel):
        return _evaluate_episodic(aug, mdp, strategy, measures)
    return _evaluate_stationary(aug, mdp, strategy, measures)


def values_of_strategies(aug: EpisodicModel, policies: np.ndarray) -> np.ndarray:
    """Exact (discounted, undiscounted) values of many stationary strategies at once, shape
    (B, 2): each given per (PwD state, k) as action ids, shape (B, S, K). The numbers are
    :func:`evaluate`'s (the engine's forward pass, compiled and parallel over strategies:
    :meth:`~rtplan.mdp.horizon.FiniteHorizon.values_of`), for the exact-value curves that
    evaluate hundreds of strategies per learner."""
    return aug.finite.values_of(batch_rows(aug, policies))


def batch_rows(aug: EpisodicModel, policies: np.ndarray) -> np.ndarray:
    """The chosen rows (shape (B, n_states)) of many stationary strategies given per (PwD
    state, k) as action ids (shape (B, S, K), or with the offer's and the first kind's
    columns as the learners' tables have them)."""
    policies = np.asarray(policies)
    mdp, model = aug.mdp, aug.model
    S, K = model.n_states, aug.choice_after
    opening = aug.opening
    offers = 1 if len(model.offers) > 1 else 0          # the offer's column, where it has one
    width = K + offers + (1 if opening is not None and not opening.drawn else 0)
    if policies.ndim != 3 or policies.shape[1:] not in ((S, K), (S, width)):
        raise ValueError(f"strategies need shape (B, {S}, {width}), not {policies.shape}")
    # the chosen row in every deciding state; other states have one row, their first (the
    # forced choice's first offer, unless the strategies say which)
    deciding = np.flatnonzero((aug.pwd >= 0) & (aug.k < K))
    rows = np.tile(mdp.row_start[:-1], (len(policies), 1))
    chosen = policies[:, aug.pwd[deciding], aug.k[deciding]]          # (B, deciding)
    rows[:, deciding] = aug.action_rows[deciding[None, :], chosen]
    full = policies.shape[2] == width
    if full and offers:
        forced = np.flatnonzero((aug.pwd >= 0) & (aug.k == K))
        rows[:, forced] = mdp.row_start[forced][None, :] + policies[:, aug.pwd[forced], K]
    if opening is not None:         # the row the first kind and the starts' prompts make
        first = None if opening.drawn else policies[:, 0, -1] if full else \
            np.zeros(len(policies), dtype=np.int64)
        local = opening.rows_for(policies[:, aug.pwd[opening.starts], 0], first)
        rows[:, opening.state] = mdp.row_start[opening.state] + local
    return rows


def _evaluate_episodic(aug: EpisodicModel, mdp: MDP, rows: np.ndarray, measures) -> Evaluation:
    T, gamma = aug.horizon, mdp.gamma
    live = ~aug.terminal
    d = FiniteHorizon(mdp, T).distributions(rows)
    if rows.ndim == 1:
        per_round = {name: d[:T] @ m[rows] for name, m in measures.items()}
    else:
        per_round = {name: np.einsum("tn,tn->t", d[:T], m[rows]) for name, m in measures.items()}
    rounds = float(d[:T, live].sum())
    return Evaluation(value=float(per_round["reward"] @ gamma ** np.arange(T)),
                      value_undiscounted=float(per_round["reward"].sum()),
                      p_stop=float(d[T, aug.stopped]), expected_rounds=rounds,
                      expected_good=float(per_round["good"].sum()),
                      good_measure=aug.model.good_measure,
                      bad_share=_share(float(per_round["bad"].sum()), rounds))


def _share(part: float, whole: float) -> float:
    """``part / whole`` as a share: a row's probabilities sum to 1 only within the model's
    rounding, so a part that is the whole (every round ends in a bad moment) may come out
    an ulp above it; a share is at most 1."""
    return min(1.0, part / whole) if whole else 0.0


def _evaluate_stationary(aug: CompiledModel, mdp: MDP, rows: np.ndarray, measures) -> Evaluation:
    """Linear solves on the strategy's Markov chain. The undiscounted totals are finite only
    if the PwD stops almost surely; otherwise they are reported as inf (rounds, good moments)
    or nan."""
    from scipy.sparse import identity
    from scipy.sparse.linalg import spsolve

    from ..mdp import absorption_probability, reachable
    value = float(evaluate_rows(mdp, rows)[mdp.initial])
    chain = mdp.chain(rows)
    p_stop = float(absorption_probability(chain, mdp.labels["stopped"])[mdp.initial])
    if p_stop < 1.0 - 1e-12:
        return Evaluation(value=value, value_undiscounted=float("nan"), p_stop=p_stop,
                          expected_rounds=float("inf"), expected_good=float("inf"),
                          bad_share=float("nan"), good_measure=aug.model.good_measure)
    # every state the chain reaches stops almost surely too: the expected totals solve
    # (I - P_TT) y = f on the transient states T
    transient = np.flatnonzero(reachable(chain) & ~mdp.labels["stopped"])
    a = identity(transient.size, format="csc") - chain.csr()[transient][:, transient].tocsc()
    start = int(np.searchsorted(transient, mdp.initial))

    def total(per_row: np.ndarray) -> float:
        return float(np.atleast_1d(spsolve(a, per_row[rows][transient]))[start])

    rounds = total(np.ones(mdp.n_rows))
    return Evaluation(value=value, value_undiscounted=total(measures["reward"]), p_stop=p_stop,
                      expected_rounds=rounds, expected_good=total(measures["good"]),
                      bad_share=_share(total(measures["bad"]), rounds),
                      good_measure=aug.model.good_measure)


@dataclass(frozen=True)
class StopBounds:
    """P_min and P_max over all strategies of the PwD stopping, and how they were found."""

    p_min: float
    p_max: float
    method: str


def stop_bounds(aug: CompiledModel, progress=None) -> StopBounds:
    """P_min and P_max over all strategies of the PwD stopping (within the session in the
    episodic form; ever, in the stationary form)."""
    mdp = aug.mdp
    target = mdp.labels["stopped"]
    if isinstance(aug, EpisodicModel):
        # P(F<=T stop): the rounds' probabilities of entering `stopped`, undiscounted
        step, reached = aug.stop_step, aug.layers[:aug.horizon]   # only the start is asked for
        rounds = FiniteHorizon(mdp, aug.horizon, active=reached)
        hi = rounds.optimum(reward=step, gamma=1.0, progress=progress)
        lo = rounds.optimum(reward=step, gamma=1.0, minimise=True, progress=progress)
        return StopBounds(p_min=float(lo.values[0, mdp.initial]),
                          p_max=float(hi.values[0, mdp.initial]),
                          method="backward-induction (bounded reachability)")
    from ..mdp import reach_probability
    low = reach_probability(mdp, target, maximise=False)
    high = reach_probability(mdp, target, maximise=True)
    return StopBounds(p_min=float(low.values[mdp.initial]),
                      p_max=float(high.values[mdp.initial]), method=low.method)
