"""Uncertainty: models drawn row-wise from Dirichlet(C * nominal row), each solved exactly.

C reads as "each row was estimated from C observations". For each drawn model the compiled
kernel's structure is kept (:class:`rtplan.pwd.batch.Shape`); only P(s' | s, a) changes. One
backward sweep per model (:meth:`rtplan.mdp.tabular.Tabular.sweep`, two threads) computes at once:

* the optimal value V*_0 and the optimal first-round action of every PwD state (at the k a
  session decides with, trigger 1),
* P(stop) under that model's optimal strategy,
* the value of the *nominal* optimal strategy in that model (its regret is V*_0 minus it).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..mdp import Solution
from ..mdp.errors import OptionError, check_float, check_int
from ..mdp.parallel import worker_pool
from ..pwd.batch import Shape, opening_probs, solve_arrays
from ..pwd.forms import EpisodicModel, fixed_rows

MAX_SAMPLES = 10**7          # drawn models; each costs ~1 ms
# beyond this a Dirichlet draw is the nominal row to double precision (and inf gives NaN)
MAX_CONCENTRATION = 1e15


@dataclass(frozen=True, eq=False)
class Samples:
    """The drawn models' answers (see the module docstring)."""

    concentration: float | np.ndarray     # one C, or per row (A, S): a posterior
    value: np.ndarray            # (n,) optimal value of each drawn model
    p_stop: np.ndarray           # (n,) P(stop) under each model's optimal strategy
    nominal_value: np.ndarray    # (n,) value of the nominal optimal strategy in each model
    strategy: np.ndarray         # (n, S) optimal first-round action per PwD state
    nominal_strategy: np.ndarray  # (S,)

    @property
    def regret(self) -> np.ndarray:
        """V* of each drawn model minus the nominal strategy's value in it (>= 0)."""
        return self.value - self.nominal_value

    @property
    def stability(self) -> np.ndarray:
        """Per PwD state: the share of drawn models in which the nominal action stays optimal."""
        return (self.strategy == self.nominal_strategy[None, :]).mean(axis=0)


def draw(P: np.ndarray, concentration, n: int, rng: np.random.Generator) -> np.ndarray:
    """``n`` tables with each row ~ Dirichlet(C * nominal row) (zero entries stay zero),
    returned as (n, S, A, S'): the rows of one PwD state side by side. ``concentration`` is
    one C for every row, or one per row (shape (A, S): a fitted model's posterior); a row of
    concentration 0 carries no uncertainty and stays the nominal row."""
    per_row = np.broadcast_to(np.asarray(concentration, dtype=float), P.shape[:2])
    fixed = (per_row == 0).T                                   # (S, A)
    alpha = (np.where(per_row == 0, 1.0, per_row)[..., None] * P).transpose(1, 0, 2)
    gam = rng.standard_gamma(np.broadcast_to(alpha, (n, *alpha.shape)))
    total = gam.sum(axis=-1, keepdims=True)
    if not np.all(total > 0):
        # every entry of a row drew 0: at this concentration the draws underflow
        raise OptionError("concentration", concentration, "is too small: some rows' Dirichlet "
                          "draws underflow to 0 (use a larger concentration)")
    gam /= total
    if fixed.any():
        gam[:, fixed] = P.transpose(1, 0, 2)[fixed]
    return gam


def sample_models(aug: EpisodicModel, solution: Solution, at_k: dict[str, int], n: int,
                  concentration, seed: int, batch: int = 500, progress=None) -> Samples:
    """Solve ``n`` models drawn around ``aug``'s (episodic form, backward-induction optimum
    ``solution``), reproducibly from ``seed``; ``concentration``: one C, or one per row
    (:func:`draw`)."""
    if np.ndim(concentration) == 0:
        check_float("concentration", concentration, 0.0, MAX_CONCENTRATION, low_open=True)
    check_int("samples", n, 0, MAX_SAMPLES)
    check_int("seed", seed, 0, 2**63 - 1)
    model = aug.model
    shape = Shape.of_model(model, np.array([at_k[st.name] for st in model.states]))
    table = model.reward_table(aug.reward_set)
    _, _, f_probs, f_rewards, _ = fixed_rows(model, table, shape.layout)
    nominal_strategy = aug.mdp.row_action[solution.policy[0, shape.table_states]]
    nominal = aug.mdp.row_action[solution.policy[:, aug.decision_states]]
    # the nominal strategy's offer where the robot chooses the kind (0: the first, or none)
    nominal_offers = np.maximum(aug.mdp.row_action[solution.policy] - model.n_actions, 0)

    def solve(drawn: np.ndarray):
        B = len(drawn)
        return solve_arrays(
            shape, drawn, np.broadcast_to(table[:model.n_actions], (B, *table[:-1].shape)),
            opening_probs(shape, model, drawn, f_probs),
            np.broadcast_to(f_rewards, (B, *f_rewards.shape)),
            np.full(B, aug.mdp.gamma), bounds=False, nominal=nominal,
            nominal_offers=nominal_offers)

    # each batch draws from its own stream spawned from the seed (the same numbers whatever
    # the threads); the next batch is drawn while this one is solved, in two halves
    sizes = [min(batch, n - lo) for lo in range(0, n, batch)]
    rngs = [np.random.default_rng(s) for s in np.random.SeedSequence(seed).spawn(len(sizes))]
    parts = []
    with worker_pool(3) as pool:
        def submit(i: int):
            return pool.submit(draw, model.transitions, concentration, sizes[i], rngs[i])

        # one batch drawn ahead, no more: a batch holds batch x S x A x S floats
        pending = [submit(0)] if sizes else []
        for i in range(len(sizes)):
            drawn = pending.pop().result()
            if i + 1 < len(sizes):
                pending.append(submit(i + 1))
            half = (len(drawn) + 1) // 2
            for piece in [pool.submit(solve, drawn[:half]), pool.submit(solve, drawn[half:])]:
                got = piece.result()
                parts.append((got.value, got.p_target, got.nominal_value, got.first_round))
            if progress:
                progress(len(drawn))
    value, p_stop, nominal_value, strategy = (np.concatenate(x) for x in zip(*parts, strict=True))
    return Samples(concentration=concentration, value=value, p_stop=p_stop,
                   nominal_value=nominal_value, strategy=strategy,
                   nominal_strategy=nominal_strategy)
