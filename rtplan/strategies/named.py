"""The strategies a user can name for a PwD model, as rows of its round kernel or of its
explicit model (:mod:`rtplan.pwd.exported`), for the checkers.

Strategies (``--policy``):

* ``optimal``: the exact optimum of the reward set (time-dependent in the episodic form);
* ``random``: every learnable action with equal probability (a randomised strategy);
* ``clinician-rule``: the model's clinician rule (``[rules] clinician``; in the paper's model:
  comfort if the emotion is negative, repeat if confused, else easy);
* a strategy file (:mod:`rtplan.strategies.files`).
"""

from __future__ import annotations

import numpy as np

from ..mdp import backward_induction, policy_iteration
from ..mdp.errors import OptionError
from ..mdp.explicit import ExplicitModel
from ..pwd.forms import CompiledModel, EpisodicModel
from .rows import strategy_rows

STRATEGIES = ("optimal", "random", "clinician-rule")


def strategy_on_explicit(aug: CompiledModel, explicit: ExplicitModel,
                         name: str) -> np.ndarray:
    """The named strategy as rows (or row weights, for ``random``) of ``explicit``, the
    explicit model of ``aug`` (:func:`rtplan.pwd.exported.explicit_model`, same form)."""
    kernel = kernel_strategy(aug, name)
    if kernel.dtype.kind == "f":
        mdp = explicit.mdp
        return 1.0 / np.diff(mdp.row_start)[mdp.row_state]
    return rows_on_explicit(aug, explicit, kernel)


def rows_on_explicit(aug: CompiledModel, explicit: ExplicitModel,
                     kernel_policy: np.ndarray) -> np.ndarray:
    """Kernel rows (per state, or per round and state) as rows of the explicit model."""
    mdp = explicit.mdp
    if not isinstance(aug, EpisodicModel):
        return kernel_policy
    # the unrolled states are the live (round, state) pairs in order, then stopped, ended;
    # each copies its kernel state's rows in order
    t_of, x_of = np.nonzero(aug.live)
    rounds = kernel_policy if kernel_policy.ndim == 2 else np.tile(kernel_policy,
                                                                  (aug.horizon, 1))
    offset = rounds[t_of, x_of] - aug.mdp.row_start[x_of]
    rows = mdp.row_start[:-1].copy()
    rows[:t_of.size] += offset
    return rows


def kernel_policy(aug: CompiledModel, explicit: ExplicitModel, policy: np.ndarray) -> np.ndarray:
    """A strategy of the explicit model (rows per state, or per step and state as bounded
    properties give it) as kernel rows: per state (stationary form) or per round and state
    (episodic form; a kernel state no session reaches in a round keeps its first row)."""
    if not isinstance(aug, EpisodicModel):
        return policy[0] if policy.ndim == 2 else policy
    mdp = explicit.mdp
    t_of, x_of = np.nonzero(aug.live)
    live = np.arange(t_of.size)
    # an unrolled state is met at its own round only: the step the strategy has done then
    chosen = policy[np.minimum(t_of, policy.shape[0] - 1), live] if policy.ndim == 2 \
        else policy[live]
    rows = np.tile(aug.mdp.row_start[:-1], (aug.horizon, 1))
    rows[t_of, x_of] = aug.mdp.row_start[x_of] + (chosen - mdp.row_start[live])
    return rows


def kernel_strategy(aug: CompiledModel, name: str) -> np.ndarray:
    """The named strategy (or a strategy file) as kernel rows (per state, or per round and
    state), or row weights for ``random``."""
    if name not in STRATEGIES:
        from pathlib import Path
        if not Path(name).exists():
            raise OptionError("policy", name, "is neither a strategy (one of "
                              f"{', '.join(STRATEGIES)}) nor a strategy file")
        from .files import read_strategy
        return read_strategy(name, aug)
    if name == "random":
        from .rows import uniform_random
        return uniform_random(aug)
    if name == "optimal":
        if isinstance(aug, EpisodicModel):
            return backward_induction(aug.mdp, aug.horizon).policy
        return policy_iteration(aug.mdp).policy
    if aug.model.clinician is None:
        raise OptionError("policy", name, f"model {aug.model.name!r} has no clinician rule "
                          "([rules] clinician in its file)")
    return strategy_rows(aug, aug.model.clinician)
