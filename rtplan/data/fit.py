"""Fitting a PwD model to session logs: a Dirichlet posterior for every row.

For each (action a, state s) row of the transition tables, with ``n[a, s, s']`` the logged
transitions and ``p`` the prior model's row, the posterior is
``Dirichlet(C p + n[a, s])`` with C the prior strength (the prior counts as C observations).
The fitted model's row is its mean ``(C p + n) / (C + N)``, ``N = sum n``; with C = 0 that is
the maximum-likelihood ``n / N``, and a row without data (N = 0) keeps the prior's row and is
flagged (:attr:`Fit.unobserved`). The choice's outcome probabilities per state are fitted the
same way from the logged choice rows. The counts travel with the fitted model
(:class:`rtplan.model.Posterior`), so that the posterior can be rebuilt from the file.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from ..mdp.errors import OptionError
from ..model import Posterior, PwdModel
from .log import SessionLog, counted_rows


@dataclass(frozen=True, eq=False)
class Fit:
    """A fitted model and what it was fitted from.

    Attributes
    ----------
    model : PwdModel
        The posterior-mean model (explicit tables, no family), with its :class:`Posterior`.
    prior : PwdModel
    unobserved : ndarray of bool, shape (n_actions, S)
        Rows without a logged transition: they are the prior's.
    choice_unobserved : ndarray of bool, shape (S,)
        States without a logged choice.
    transitions : int
        Logged transitions counted (learnable actions with a next state).
    choices : int
        Logged choices counted.
    """

    model: PwdModel
    prior: PwdModel
    unobserved: np.ndarray
    choice_unobserved: np.ndarray
    transitions: int
    choices: int


def fit(log: SessionLog, prior: PwdModel, strength: float, name: str | None = None) -> Fit:
    r"""Fit a model to a session log: the posterior mean of a Dirichlet prior for every row.

    For each (action a, state s) row with ``n[a, s, s']`` the logged transitions and ``p`` the
    prior model's row, the posterior is :math:`\mathrm{Dirichlet}(C p + n_{a,s})` and the
    fitted row its mean :math:`(C p + n_{a,s}) / (C + N)`, :math:`N = \sum_{s'} n_{a,s,s'}`;
    with C = 0 that is the maximum-likelihood :math:`n / N`, and a row without data keeps the
    prior's row and is flagged. The choice's outcome probabilities are fitted the same way.

    Parameters
    ----------
    log : SessionLog
        The log (:func:`rtplan.data.log.read_log`).
    prior : PwdModel
        The prior model: its rows centre the prior, its rules and rewards carry over.
    strength : float
        C, the prior's weight in observations (>= 0).
    name : str, optional
        The fitted model's name (default: the prior's, with ``-fitted``).

    Returns
    -------
    Fit
        The fitted model (its counts kept as its posterior), the counts and the rows without
        data.

    Raises
    ------
    OptionError
        For a negative or non-finite strength.
    """
    if not (np.isfinite(strength) and strength >= 0):
        raise OptionError("prior_strength", str(strength), "must be a number of at least 0")
    A, S = prior.n_actions, prior.n_states
    learnable, forced = counted_rows(prior, log)
    flat = np.ravel_multi_index((log.action[learnable], log.state[learnable],
                                 log.next_state[learnable]), (A, S, S))
    counts = np.bincount(flat, minlength=A * S * S).reshape(A, S, S).astype(float)
    choice_counts = np.bincount(log.state[forced] * 3 + log.outcome[forced],
                                minlength=S * 3).reshape(S, 3).astype(float)
    tables, unobserved = _posterior_mean(prior.transitions, counts, strength)
    choice, choice_unobserved = _posterior_mean(prior.choice, choice_counts, strength)
    for array in (tables, choice, counts, choice_counts):
        array.setflags(write=False)
    posterior = Posterior(prior=prior.name, prior_strength=float(strength), counts=counts,
                          choice_counts=choice_counts)
    model = dataclasses.replace(
        prior, name=name or f"{prior.name}-fitted", source="(fitted)",
        description=f"{prior.name} fitted to {int(counts.sum())} logged transitions and "
                    f"{int(choice_counts.sum())} choices (prior strength {strength:g})",
        transitions=tables, choice=choice, family=None, knobs={}, posterior=posterior,
        kinds=None if prior.kinds is None else dataclasses.replace(
            prior.kinds, families=tuple((None, ()) for _ in prior.kinds.names)))
    return Fit(model=model, prior=prior, unobserved=unobserved,
               choice_unobserved=choice_unobserved, transitions=int(counts.sum()),
               choices=int(choice_counts.sum()))


def _posterior_mean(prior: np.ndarray, counts: np.ndarray,
                    strength: float) -> tuple[np.ndarray, np.ndarray]:
    """Row by row ``(C p + n) / (C + N)``; the prior's row where ``C + N`` is 0. Returns the
    rows and where no count was observed."""
    total = counts.sum(-1, keepdims=True)
    weight = strength + total
    mean = np.divide(strength * prior + counts, weight, out=np.array(prior, dtype=float),
                     where=weight > 0)
    return mean, total[..., 0] == 0
