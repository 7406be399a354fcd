"""The engine: explicit MDPs and what is computed on them; it knows nothing of PwDs and
imports nothing else of rtplan.

* :mod:`.core`: :class:`MDP`, the state-action-pair structure (sparse rows, labels, rewards)
  and the operators the solvers share;
* :mod:`.horizon`: the one finite-horizon engine, a round kernel applied T rounds (optimal
  and strategy backward induction, forward distributions, the scalarised pass), and
  :mod:`.tabular`, the same sweep for many kernels of one shape;
* :mod:`.solve`: value iteration with certified bounds, policy iteration, exact policy
  evaluation; :mod:`.lp`: the primal LP and the dual occupancy LP (cvxpy + Clarabel);
* :mod:`.graph`: graph pre-computation (prob0/prob1) and forward reachability layers;
  :mod:`.reach`: P_min / P_max of reaching a target, absorption in Markov chains;
* :mod:`.props`: the property grammar, its AST and the checker; :mod:`.constrained`: the best
  strategy under a bound, and Pareto fronts;
* :mod:`.sampling`: the one row sampler of sessions; :mod:`.explicit`: an MDP with named
  reward structures; :mod:`.io`: DRN, JSON, text files; :mod:`.results`: the fields every
  answer carries; :mod:`.errors`: the faults a user can cause.

Only numpy is imported here; scipy and cvxpy load where they are used.
"""

from .core import MDP, Rows
from .errors import ModelError, OptionError, PropertyError, SolverError
from .graph import forward_layers, prob0a, prob0e, prob1a, prob1e, reachable, rows_into
from .lp import LP_TOLERANCE, LP_VALUE_TOLERANCE, Occupancy, linear_program, occupancy_program
from .reach import absorption_probability, reach_probability
from .solve import (
                    Solution,
                    backward_induction,
                    bellman_residual,
                    evaluate_rows,
                    policy_iteration,
                    value_iteration,
)

__all__ = [
    "LP_TOLERANCE", "LP_VALUE_TOLERANCE", "MDP", "ModelError", "Occupancy", "OptionError",
    "PropertyError", "Rows", "Solution", "SolverError",
    "absorption_probability", "backward_induction", "bellman_residual", "evaluate_rows",
    "forward_layers", "linear_program", "occupancy_program", "policy_iteration", "prob0a",
    "prob0e", "prob1a", "prob1e", "reach_probability", "reachable", "rows_into", "value_iteration",
]
