"""Building an MDP from listed entries (``MDP.from_rows``): zero entries dropped, duplicates
merged with every expectation kept, rows in target order; against a plain-dict reference."""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from rtplan.mdp import MDP


def reference(entry_row, entry_target, entry_prob, entry_reward, n_rows):
    rows = [dict() for _ in range(n_rows)]
    for r, j, p, w in zip(entry_row, entry_target, entry_prob, entry_reward):
        if p > 0:
            mass, weighted = rows[r].get(j, (0.0, 0.0))
            rows[r][j] = (mass + p, weighted + p * w)
    return [sorted((j, m, w / m) for j, (m, w) in row.items()) for row in rows]


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 10_000), n_states=st.integers(1, 6), contiguous=st.booleans())
def test_from_rows_drops_merges_and_orders_entries(seed, n_states, contiguous):
    rng = np.random.default_rng(seed)
    rows_per = rng.integers(1, 4, size=n_states)
    row_state = np.repeat(np.arange(n_states), rows_per)
    n_rows = row_state.size
    per_row = rng.integers(1, 7, size=n_rows)
    entry_row = np.repeat(np.arange(n_rows), per_row)
    if not contiguous:
        entry_row = rng.permutation(entry_row)
    size = entry_row.size
    entry_target = rng.integers(0, n_states, size=size)     # duplicates and disorder
    entry_prob = np.where(rng.random(size) < 0.2, 0.0, rng.random(size))
    first = np.unique(entry_row, return_index=True)[1]
    entry_prob[first] += 0.5                                    # no row without mass
    entry_prob /= np.bincount(entry_row, weights=entry_prob)[entry_row]
    entry_reward = rng.normal(size=size)
    mdp = MDP.from_rows(row_state, np.zeros(n_rows, dtype=int), entry_row, entry_target,
                        entry_prob, entry_reward, n_states, gamma=0.9, initial=0)
    expected = reference(entry_row, entry_target, entry_prob, entry_reward, n_rows)
    for r in range(n_rows):
        lo, hi = mdp.indptr[r], mdp.indptr[r + 1]
        got = list(zip(mdp.indices[lo:hi], mdp.data[lo:hi], mdp.entry_reward[lo:hi]))
        assert [j for j, _, _ in got] == [j for j, _, _ in expected[r]]
        np.testing.assert_allclose([p for _, p, _ in got], [p for _, p, _ in expected[r]],
                                   rtol=1e-12)
        np.testing.assert_allclose([w for _, _, w in got], [w for _, _, w in expected[r]],
                                   rtol=1e-9, atol=1e-12)
    np.testing.assert_array_equal(mdp.row_start,
                                  np.concatenate([[0], np.cumsum(rows_per)]))
