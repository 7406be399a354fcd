"""Many episodic models of one shape, solved at once by one compiled backward sweep each.

Models of one *shape* (:func:`shape_key`: the same states, actions, episode sizes and the same
zero pattern of their tables) compile to kernels with the same rows and the same successor
table; only the probabilities and rewards on the rows differ. So the structure is laid out
once (:class:`Shape`: the compile's :func:`~rtplan.pwd.forms.layout` and forced rows, and what
each round can reach; no row is built) and every model contributes only its arrays: its
tables ``P[a, s, s']``, its reward table and the probabilities and rewards of its forced rows
and the opening where the first kind is drawn or chosen (:func:`~rtplan.pwd.forms.fixed_rows`,
the compile's own rules). A decision state's round is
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
    fixed_rows,
    layout,
    opening_entries,
)


def class_columns(model: PwdModel) -> np.ndarray | None:
    """Per PwD state (a decision state's class), the states its rows can reach, shape (S,
    S_b): with trigger kinds the states of its own kind (a kind's rows stay in its block);
    None for a model without kinds (every state)."""
    if model.kinds is None:
        return None
    n = model.kinds.base.n_states
    return model.kinds.of_states(n)[:, None] * n + np.arange(n)[None, :]


def shape_key(model: PwdModel) -> tuple:
    """What must be equal for two models to share a :class:`Shape`: their space, their episode
    sizes and where their tables are zero (which decides what a session can reach)."""
    ep = model.episode
    kinds = model.kinds
    opening = (kinds.opening, None if kinds.first_probabilities is None else
               (kinds.first_probabilities > 0).tobytes()) if kinds is not None else None
    return (tuple(model.state_names), model.initial, model.actions, model.forced_action,
            ep.max_rounds, ep.max_triggers, ep.choice_after, (model.transitions > 0).tobytes(),
            (model.choice > 0).tobytes(), opening)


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
        The fixed rows' states and their targets (:func:`~rtplan.pwd.forms.fixed_rows`: the
        forced rows, then the opening's).
    forced_offer : ndarray of int
        Per fixed row, its action less ``n_actions``.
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
    forced_offer: np.ndarray
    columns: np.ndarray | None
    decision_k: np.ndarray
    table_states: np.ndarray
    active: np.ndarray

    @property
    def tabular(self) -> Tabular:
        """The kernel as the engine's tabular fast path reads it: the decision states of each
        PwD state's class, the forced rows and the opening's fixed (several per state where
        the robot chooses), ``stopped`` the target."""
        return Tabular(tabular_layout(self.layout, self.forced, self.forced_targets,
                                      self.columns), self.horizon, self.active)

    @classmethod
    def of_model(cls, model: PwdModel, at_k: np.ndarray | None = None) -> Shape:
        """The shape of ``model``'s episodic form; its strategy table is read at ``at_k`` (per
        PwD state; default :attr:`decision_k`)."""
        ep = model.episode
        S, K, T, M = model.n_states, ep.choice_after, ep.max_rounds, ep.max_triggers
        lay = layout(model, M, True)
        forced, targets, probs, _, offer = fixed_rows(model, model.reward_table(), lay)
        columns = class_columns(model)
        reaches = model.transitions > 0                             # (A, S, S)
        support = np.asarray(reaches.any(axis=0))                   # some action reaches s'
        if columns is not None:
            support = np.take_along_axis(support, columns, axis=1)
        structure = tabular_layout(lay, forced, targets, columns)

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
                   forced_offer=offer, columns=columns, decision_k=decision_k,
                   table_states=table_states, active=reach(start)[:T])


def tabular_layout(lay: Layout, forced: np.ndarray, targets: np.ndarray,
                   columns: np.ndarray | None = None) -> TabularLayout:
    """The compile's layout as a tabular kernel: decision state i of PwD state s is of class
    s, its j-th successor the state after the PwD moves to s_j (with trigger kinds, the j-th
    state of its kind: ``columns``); the forced rows fixed."""
    dec = lay.decision_states
    succ = lay.successor if columns is None else \
        np.take_along_axis(lay.successor, columns[lay.pwd[dec]], axis=1)
    first = np.concatenate([[True], forced[1:] != forced[:-1]]) if forced.size else \
        np.zeros(0, dtype=bool)
    n_pwd = columns.shape[0] if columns is not None else lay.successor.shape[1]
    group = np.zeros(n_pwd, dtype=np.int64) if columns is None else columns[:, 0] // \
        columns.shape[1]
    return TabularLayout(choice=dec, cls=lay.pwd[dec], succ=np.ascontiguousarray(succ),
                         fixed=forced, fixed_targets=targets, fixed_first=first, rgroup=group,
                         target=lay.stopped, n=lay.n, initial=lay.initial)


def class_tables(shape: Shape, P: np.ndarray, R: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Models' arrays in the tabular kernel's terms: ``P`` (B, S, A, S) to each class's
    columns (B, S, A, S_b), ``R`` (B, A, S) to the reward groups (B, G, A, S_b): one group,
    or one per trigger kind (the space lists the states kind by kind)."""
    if shape.columns is None:
        return P, R[:, None]
    B, A, n = R.shape[0], R.shape[1], shape.columns.shape[1]
    P = np.take_along_axis(P, shape.columns[None, :, None, :], axis=3)
    return P, np.ascontiguousarray(R.reshape(B, A, -1, n).transpose(0, 2, 1, 3))


def solve_arrays(shape: Shape, P: np.ndarray, R: np.ndarray, f_probs: np.ndarray,
                 f_rewards: np.ndarray, gamma: np.ndarray, bounds: bool = True,
                 nominal: np.ndarray | None = None,
                 nominal_offers: np.ndarray | None = None) -> TabularSolution:
    """The tabular sweep of ``shape`` for models given as arrays: ``P`` (B, S, A, S'), ``R``
    (B, A, S') the learnable actions' rewards, ``f_probs``/``f_rewards`` (B, F, W) of the
    shape's fixed rows (:func:`~rtplan.pwd.forms.fixed_rows`) and ``gamma`` (B,);
    ``p_target`` is P(stop),
    ``steps`` the expected rounds, ``first_round`` the action per PwD state. ``nominal``: the
    action id of a time-dependent strategy in every round and decision state (shape
    (horizon, n_decision)), whose value in each model is wanted; ``nominal_offers`` its offer
    in every round and forced state where the robot chooses, and its opening row (its action
    less ``n_actions``, shape (horizon, n)), default the first."""
    lay = shape.layout
    index_of = np.full(lay.n, -1)
    index_of[lay.decision_states] = np.arange(lay.decision_states.size)
    P, R = class_tables(shape, P, R)
    picked = None
    if nominal is not None:
        offer = np.zeros((shape.horizon, lay.n), dtype=np.int64) if nominal_offers is None \
            else nominal_offers
        picked = offer[:, shape.forced] == shape.forced_offer[None, :]
    return shape.tabular.sweep(P, R, f_probs, f_rewards, gamma, index_of[shape.table_states],
                               bounds, nominal, picked)


def opening_probs(shape: Shape, model: PwdModel, P: np.ndarray, f_probs: np.ndarray
                  ) -> np.ndarray:
    """The fixed rows' probabilities ``f_probs`` (F, W) of one model
    (:func:`~rtplan.pwd.forms.fixed_rows`) for each of B models that differ from it in their
    tables ``P`` (B, S, A, S') only: the opening's rows copy the start states' rows, so they
    follow P; shape (B, F, W)."""
    lay = shape.layout
    if lay.opening < 0:
        return np.broadcast_to(f_probs, (P.shape[0], *f_probs.shape))
    entries = opening_entries(model, lay)
    got = entries.probs(P.transpose(0, 2, 1, 3))                     # (B, O, W_o)
    out = np.array(np.broadcast_to(f_probs, (P.shape[0], *f_probs.shape)))
    out[:, -got.shape[1]:, :got.shape[2]] = got
    return out


def solve_models(shape: Shape, models: Sequence[PwdModel],
                 reward_sets: Sequence[str | None] | None = None,
                 bounds: bool = True) -> TabularSolution:
    """Solve ``models`` (each of ``shape``'s :func:`shape_key`), each under its reward set
    (default: its own default)."""
    reward_sets = [None] * len(models) if reward_sets is None else reward_sets
    A = models[0].n_actions
    tables = [m.reward_table(r) for m, r in zip(models, reward_sets, strict=True)]
    forced = [fixed_rows(m, R, shape.layout) for m, R in zip(models, tables, strict=True)]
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
    path over the states the start reaches in each round; None where the robot chooses among
    offers or the first kind (the pass reads one row per state outside the decision states;
    the engine's generic pass serves then)."""
    model = aug.model
    if len(model.offers) > 1 or aug.opening is not None:
        return None
    lay = layout(model, model.episode.max_triggers, True)
    forced, targets, _, _, _ = fixed_rows(model, model.reward_table(aug.reward_set), lay)
    columns = class_columns(model)
    kernel = Tabular(tabular_layout(lay, forced, targets, columns), aug.horizon,
                     aug.layers[:aug.horizon])
    P = model.transitions.transpose(1, 0, 2)
    if columns is not None:
        P = np.take_along_axis(P, columns[:, None, :], axis=2)
    return kernel.scalarised(aug.mdp, P, reward, cost, gamma)
