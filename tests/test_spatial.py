"""The compiled grid neighbour search against all pairs."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from deadlock_cbf.sensing import neighbor_indices
from deadlock_cbf.spatial import within_reach


def _brute(x, p, rad, rs, self_search):
    dist = np.linalg.norm(x[:, None] - p[None], axis=-1) - rad[None]
    ok = dist <= rs
    if self_search:
        np.fill_diagonal(ok, False)
    rows = [np.flatnonzero(r) for r in ok]
    k = max((len(r) for r in rows), default=0)
    out = np.full((len(rows), k), -1)
    for i, r in enumerate(rows):
        out[i, : len(r)] = r
    return out


@settings(max_examples=60, deadline=None)
@given(n=st.integers(1, 60), m=st.integers(1, 30), d=st.sampled_from([2, 3]), spread=st.floats(0.1, 1e4),
       rs=st.floats(0.0, 50.0), seed=st.integers(0, 2**31 - 1), self_search=st.booleans())
def test_grid_equals_all_pairs(n, m, d, spread, rs, seed, self_search):
    rng = np.random.default_rng(seed)
    x = rng.uniform(-spread, spread, (n, d))
    if self_search:
        p, rad = x, rng.uniform(0.1, 3.0, n)
    else:
        p, rad = rng.uniform(-spread, spread, (m, d)), rng.uniform(0.1, 30.0, m)
    np.testing.assert_array_equal(within_reach(x, p, rad, rs, self_search), _brute(x, p, rad, rs, self_search))


def test_clustered_far_apart_and_duplicates():
    """Two dense clusters 1e6 apart (the grid is widened) and coincident points."""
    rng = np.random.default_rng(3)
    x = np.concatenate([rng.normal(0, 5, (300, 2)), rng.normal(1e6, 5, (300, 2)), np.zeros((3, 2))])
    rad = np.full(len(x), 1.0)
    np.testing.assert_array_equal(neighbor_indices(x, rad, 4.0), _brute(x, x, rad, 4.0, True))


def test_query_points_outside_the_obstacle_grid():
    x = np.array([[-1e9, 0.0], [0.0, 0.0], [1e12, 1e12]])
    obs = np.array([[1.0, 0.0], [50.0, 0.0]])
    rad = np.array([0.5, 0.5])
    np.testing.assert_array_equal(neighbor_indices(x, np.ones(3), 2.0, obs, rad), _brute(x, obs, rad, 2.0, False))


def test_non_finite_positions_are_an_error_not_a_crash():
    x = np.array([[0.0, 0.0], [np.nan, 1.0], [2.0, 0.0]])
    with pytest.raises(ValueError, match="finite"):
        within_reach(x, x, np.ones(3), 1.0, True)
