"""The exact solvers agree with each other and with outside oracles on random MDPs."""

import numpy as np
import pytest
from helpers import random_mdp
from hypothesis import example, given
from hypothesis import strategies as st

from rtplan.mdp import (
    backward_induction,
    bellman_residual,
    linear_program,
    occupancy_program,
    policy_iteration,
    value_iteration,
)

seeds = st.integers(0, 2**31 - 1)
sizes = st.integers(2, 25)
actions = st.integers(1, 4)
gammas = st.sampled_from([0.5, 0.9, 0.95, 0.99])


@given(seeds, sizes, actions, gammas)
def test_value_iteration_policy_iteration_and_lp_agree(seed, n, m, gamma):
    mdp, *_ = random_mdp(seed, n, m, gamma)
    pi = policy_iteration(mdp)
    vi = value_iteration(mdp, precision=1e-9)
    lp = linear_program(mdp)
    assert pi.converged and vi.converged
    np.testing.assert_allclose(vi.values, pi.values, atol=1e-6)
    np.testing.assert_allclose(lp.values, pi.values, atol=1e-6)
    # each reports a bound it meets
    assert np.max(np.abs(vi.values - pi.values)) <= vi.bound + 1e-9
    assert pi.residual < 1e-8 and lp.residual < 1e-6
    assert lp.extra["duality_gap"] < 1e-6
    # the greedy policies are optimal: their exact values equal V*
    for sol in (vi, lp):
        q = mdp.q_values(pi.values)
        np.testing.assert_allclose(q[sol.policy], pi.values, atol=1e-6)


def test_value_iteration_says_when_it_has_not_converged():
    mdp, *_ = random_mdp(7, 20, 3, 0.99)
    vi = value_iteration(mdp, precision=1e-10, max_iter=5)
    exact = policy_iteration(mdp).values
    assert not vi.converged and vi.iterations == 5
    assert vi.bound > 1e-10
    # its bound is still a true bound
    assert np.max(np.abs(vi.values - exact)) <= vi.bound + 1e-12


@pytest.mark.oracle("mdptoolbox")
def test_value_iteration_bound_is_honest_where_pymdptoolbox_is_not():
    """pymdptoolbox's ValueIteration stops on a span test without the correction (its
    issue #39); rtplan returns the corrected midpoint and its certified bound."""
    import mdptoolbox.mdp
    mdp, P, R, _ = random_mdp(3, 36, 3, 0.95, single_action_share=0.0, sparsity=0.0)
    exact = policy_iteration(mdp).values
    theirs = mdptoolbox.mdp.ValueIteration(np.transpose(P, (1, 0, 2)), R, 0.95, epsilon=1e-8)
    theirs.run()
    ours = value_iteration(mdp, precision=1e-8)
    assert np.max(np.abs(ours.values - exact)) <= 1e-8
    assert np.max(np.abs(np.array(theirs.V) - exact)) > 1e-3  # the known fault, measured


@pytest.mark.oracle("quantecon")
@given(seeds, sizes, actions, gammas)
def test_policy_iteration_matches_quantecon(seed, n, m, gamma):
    from quantecon.markov import DiscreteDP
    mdp, P, R, available = random_mdp(seed, n, m, gamma)
    s_idx, a_idx = np.nonzero(available)
    ddp = DiscreteDP(R[s_idx, a_idx], P[s_idx, a_idx], gamma, s_idx, a_idx)
    theirs = ddp.solve(method="policy_iteration")
    np.testing.assert_allclose(policy_iteration(mdp).values, theirs.v, atol=1e-8)


@pytest.mark.oracle("mdptoolbox")
@given(seeds, sizes, actions, gammas)
def test_policy_iteration_matches_pymdptoolbox(seed, n, m, gamma):
    import mdptoolbox.mdp

    from rtplan.mdp import MDP
    _, P, R, _ = random_mdp(seed, n, m, gamma)
    mdp = MDP.from_dense(P, R, gamma)          # pymdptoolbox needs every action everywhere
    theirs = mdptoolbox.mdp.PolicyIteration(np.transpose(P, (1, 0, 2)), R, gamma)
    theirs.run()
    np.testing.assert_allclose(policy_iteration(mdp).values, theirs.V, atol=1e-8)


@pytest.mark.oracle("mdptoolbox", "quantecon")
@given(seeds, sizes, actions, st.integers(1, 30), st.sampled_from([0.9, 1.0]))
def test_backward_induction_matches_pymdptoolbox_and_quantecon(seed, n, m, horizon, gamma):
    import mdptoolbox.mdp
    from quantecon.markov import DiscreteDP
    from quantecon.markov import backward_induction as qe_bi

    from rtplan.mdp import MDP
    _, P, R, _ = random_mdp(seed, n, m, gamma if gamma < 1 else 0.9, single_action_share=0.0)
    mdp = MDP.from_dense(P, R, gamma)
    ours = backward_induction(mdp, horizon)
    fh = mdptoolbox.mdp.FiniteHorizon(np.transpose(P, (1, 0, 2)), R, gamma, horizon)
    fh.run()
    np.testing.assert_allclose(ours.values.T, fh.V, atol=1e-9)     # theirs: (S, N+1)
    vs, _ = qe_bi(DiscreteDP(R, P, gamma), horizon)
    np.testing.assert_allclose(ours.values, vs, atol=1e-9)


@given(seeds, sizes, actions, gammas)
@example(seed=108, n=2, m=4, gamma=0.99)   # a state visited with occupancy ~1e-7 of 100
@example(seed=88135, n=4, m=1, gamma=0.9)  # a dual 3e-5 off where the occupancy is 1e-5
def test_occupancy_lp_is_the_dual(seed, n, m, gamma):
    mdp, *_ = random_mdp(seed, n, m, gamma)
    v = policy_iteration(mdp).values
    occ = occupancy_program(mdp)
    assert occ.objective == pytest.approx(v[mdp.initial], abs=1e-6)
    assert occ.duality_gap < 1e-6
    # occupancy flows: x >= 0 and total discounted mass 1 / (1 - gamma)
    assert occ.x.min() >= 0
    assert occ.x.sum() == pytest.approx(1 / (1 - gamma), rel=1e-6)
    # in states it visits, the occupancy policy is optimal; an interior-point answer pins the
    # duals only where the flow stands clear of its tolerance (here: 1e-6 of the total)
    visited = np.zeros(mdp.n_states, dtype=bool)
    np.logical_or.at(visited, mdp.row_state, occ.x > 1e-6 * occ.x.sum())
    q = mdp.q_values(v)
    np.testing.assert_allclose(q[occ.policy][visited], v[visited], atol=1e-5)
    # the flow duals are V* there, to about the square root of the solver's tolerances; the
    # values, their greedy strategy's, are V* there to rounding
    np.testing.assert_allclose(occ.duals[visited], v[visited], atol=1e-4)
    np.testing.assert_allclose(occ.values[visited], v[visited], atol=1e-9)
    assert np.all(occ.values <= v + 1e-9)


def test_solutions_record_method_precision_and_residual():
    mdp, *_ = random_mdp(11, 10, 3, 0.9)
    for sol in (value_iteration(mdp, precision=1e-7), policy_iteration(mdp), linear_program(mdp),
                backward_induction(mdp, 5)):
        s = sol.summary()
        assert {"method", "gamma", "precision", "residual", "bound", "converged",
                "stopping_rule"} <= set(s)
        assert s["gamma"] == 0.9
    assert bellman_residual(mdp, policy_iteration(mdp).values) < 1e-9


def test_undiscounted_solvers_refuse_gamma_one():
    from rtplan.mdp import MDP
    _, P, R, _ = random_mdp(1, 5, 2, 0.9)
    mdp = MDP.from_dense(P, R, 1.0)
    for solver in (value_iteration, policy_iteration, linear_program):
        with pytest.raises(ValueError, match="gamma < 1"):
            solver(mdp)
