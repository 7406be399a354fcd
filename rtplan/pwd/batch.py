"""Many episodic models of one shape, solved at once by one compiled backward sweep each.

Models of one *shape* (:func:`shape_key`: the same states, actions, episode sizes and the same
zero pattern of their tables) compile to kernels with the same rows and the same successor
table; only the probabilities and rewards on the rows differ. So the structure is laid out
once (:class:`Shape`: the compile's :func:`~rtplan.pwd.forms.layout` and forced rows, and what
each round can reach; no row is built) and every model contributes only its arrays: its
tables ``P[a, s, s']``, its reward table and the probabilities and rewards of its forced rows
(:func:`~rtplan.pwd.forms.forced_entries`, the compile's own rule). A decision state's round is
then a few dense 18-term products.

One backward sweep per model (numba, serial and without the GIL: callers parallelise over
processes or threads) computes, from the start state:

* ``value``: V*_0, the optimum's expected discounted return (first row that attains the
  maximum on ties, as :func:`~rtplan.mdp.backward_induction`);
* ``p_stop`` and ``rounds``: P(the PwD stops within the session) and the expected number of
  rounds under that optimum;
* ``p_min``, ``p_max``: the smallest and largest P(stop) over all strategies (optional);
* ``first_round``: the optimal first-round action of every PwD state, at the k a session
  decides there with and trigger 1 (:attr:`~rtplan.pwd.forms.CompiledModel.decision_k`);
* ``nominal_value``: the value of a given time-dependent strategy (optional).

The rounds are limited to the states reachable from the start and from the strategy table's
states (closed forward, so the values there are exact). The numbers equal the generic path's
(:func:`~rtplan.pwd.exact.solve_exact`) to rounding; a test compares them on random models.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..mdp.tabular import Layout as TabularLayout
from ..mdp.tabular import Tabular, TabularSolution
from ..model import PwdModel
from .forms import (
    EpisodicModel,
    Layout,
    augmented_index,
    first_decision_k,
    forced_entries,
    layout,
)


def fits(model: PwdModel) -> bool:
    """Whether the structured kernel takes ``model``: it lays out one forced row per state,
    so not a model whose robot chooses the trigger kind it offers (the generic engine does)."""
    return len(model.offers) == 1


def shape_key(model: PwdModel) -> tuple:
    """What must be equal for two models to share a :class:`Shape`: their space, their episode
    sizes and where their tables are zero (which decides what a session can reach)."""
    ep = model.episode
    return (tuple(model.state_names), model.initial, model.actions, model.forced_action,
            ep.max_rounds, ep.max_triggers, ep.choice_after, (model.transitions > 0).tobytes(),
            (model.choice > 0).tobytes())


@dataclass(frozen=True, eq=False)
class Shape:
    """The structure models of one :func:`shape_key` share, laid out for the engine's
    tabular fast path (:class:`~rtplan.mdp.tabular.Tabular`): the episodic form's
    :class:`~rtplan.pwd.forms.Layout` and forced rows, and the rounds in which each state can
    be reached. No row of the kernel is built.

    Attributes
    ----------
    layout : Layout
    horizon : int
    forced, forced_targets : ndarray
        The forced states and their outcomes' targets (:func:`~rtplan.pwd.forms.forced_entries`).
    decision_k : ndarray of int, shape (S,)
        Per PwD state, the first k < K a session can decide there with (0 where none does), as
        :attr:`~rtplan.pwd.forms.CompiledModel.decision_k`.
    table_states : ndarray of int, shape (S,)
        Per PwD state, the augmented state its first-round action is read at.
    active : ndarray of bool, shape (horizon, n)
        The states reachable in round t from the start or from the table's states.
    """

    layout: Layout
    horizon: int
    forced: np.ndarray
    forced_targets: np.ndarray
    decision_k: np.ndarray
    table_states: np.ndarray
    active: np.ndarray

    @property
    def tabular(self) -> Tabular:
        """The kernel as the engine's tabular fast path reads it: the decision states of each
        PwD state's class, the forced rows single, ``stopped`` the target."""
        return Tabular(tabular_layout(self.layout, self.forced, self.forced_targets),
                       self.horizon, self.active)

    @classmethod
    def of_model(cls, model: PwdModel, at_k: np.ndarray | None = None) -> Shape:
        """The shape of ``model``'s episodic form; its strategy table is read at ``at_k`` (per
        PwD state; default :attr:`decision_k`).

        Raises
        ------
        ValueError
            For a model the structured kernel does not take (:func:`fits`).
        """
        if not fits(model):
            raise ValueError(f"model {model.name!r}: the robot chooses the trigger kind it "
                             "offers, and the structured kernel lays out one forced row per "
                             "state")
        ep = model.episode
        S, K, T, M = model.n_states, ep.choice_after, ep.max_rounds, ep.max_triggers
        lay = layout(model, M, True)
        forced, targets, probs, _ = forced_entries(model, model.reward_table(), lay)
        support = np.asarray((model.transitions > 0).any(axis=0))   # some action reaches s'


        structure = tabular_layout(lay, forced, targets)

        def reach(start: np.ndarray) -> np.ndarray:
            return Tabular.layers(structure, start, T, support, probs > 0,
                                  np.array([lay.stopped, lay.ended]))

        start = np.zeros(lay.n, dtype=bool)
        start[lay.initial] = True
        seen = np.asarray(reach(start).any(axis=0))
        decision_k = first_decision_k(lay.pwd, lay.k, seen, S, K)
        at_k = decision_k if at_k is None else np.asarray(at_k)
        table_states = augmented_index(np.arange(S), at_k, 1, S, K)
        start[table_states] = True
        return cls(layout=lay, horizon=T, forced=forced, forced_targets=targets,
                   decision_k=decision_k, table_states=table_states,
                   active=reach(start)[:T])


def tabular_layout(lay: Layout, forced: np.ndarray, targets: np.ndarray) -> TabularLayout:
    """The compile's layout as a tabular kernel: decision state i of PwD state s is of class
    s, its j-th successor the state after the PwD moves to s_j; the forced states single."""
    dec = lay.decision_states
    return TabularLayout(choice=dec, cls=lay.pwd[dec], succ=lay.successor, fixed=forced,
                         fixed_targets=targets, target=lay.stopped, n=lay.n,
                         initial=lay.initial)


def solve_arrays(shape: Shape, P: np.ndarray, R: np.ndarray, f_probs: np.ndarray,
                 f_rewards: np.ndarray, gamma: np.ndarray, bounds: bool = True,
                 nominal: np.ndarray | None = None) -> TabularSolution:
    """The tabular sweep of ``shape`` for models given as arrays: ``P`` (B, S, A, S'), ``R``
    (B, A, S') the learnable actions' rewards, ``f_probs``/``f_rewards`` (B, F, 3) and
    ``gamma`` (B,); ``p_target`` is P(stop), ``steps`` the expected rounds, ``first_round``
    the action per PwD state. ``nominal``: the action id of a time-dependent strategy in
    every round and decision state (shape (horizon, n_decision)), whose value in each model
    is wanted."""
    lay = shape.layout
    index_of = np.full(lay.n, -1)
    index_of[lay.decision_states] = np.arange(lay.decision_states.size)
    return shape.tabular.sweep(P, R, f_probs, f_rewards, gamma, index_of[shape.table_states],
                               bounds, nominal)


def solve_models(shape: Shape, models: Sequence[PwdModel],
                 reward_sets: Sequence[str | None] | None = None,
                 bounds: bool = True) -> TabularSolution:
    """Solve ``models`` (each of ``shape``'s :func:`shape_key`), each under its reward set
    (default: its own default)."""
    reward_sets = [None] * len(models) if reward_sets is None else reward_sets
    A = models[0].n_actions
    tables = [m.reward_table(r) for m, r in zip(models, reward_sets, strict=True)]
    forced = [forced_entries(m, R, shape.layout) for m, R in zip(models, tables, strict=True)]
    # one model's tables as a view (no copy of its S x A x S entries)
    P = models[0].transitions.transpose(1, 0, 2)[None] if len(models) == 1 else \
        np.stack([m.transitions.transpose(1, 0, 2) for m in models])
    R = np.stack([t[:A] for t in tables])
    f_probs = np.stack([f[2] for f in forced])
    f_rewards = np.stack([f[3] for f in forced])
    gamma = np.array([m.episode.gamma for m in models], dtype=float)
    return solve_arrays(shape, P, R, f_probs, f_rewards, gamma, bounds)


def scalarised_solver(aug: EpisodicModel, reward: np.ndarray, cost: np.ndarray,
                      gamma: float):
    """The ``best(lam)`` of :func:`rtplan.mdp.constrained.lagrangian` and
    :func:`~rtplan.mdp.constrained.pareto_front` on the episodic kernel ``aug`` (per-row
    ``reward`` discounted by ``gamma``, ``cost`` undiscounted), by the engine's tabular fast
    path over the states the start reaches in each round; None where the structured kernel
    does not take the model (:func:`fits`: the engine's generic pass then)."""
    if not fits(aug.model):
        return None
    lay = layout(aug.model, aug.model.episode.max_triggers, True)
    forced, targets, _, _ = forced_entries(aug.model, aug.model.reward_table(aug.reward_set),
                                           lay)
    kernel = Tabular(tabular_layout(lay, forced, targets), aug.horizon,
                     aug.layers[:aug.horizon])
    return kernel.scalarised(aug.mdp, aug.model.transitions.transpose(1, 0, 2), reward, cost,
                             gamma)
