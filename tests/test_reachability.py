"""Reachability of the goals among static discs: pockets sealed by gaps narrower than the agent are found, and the
obstacle-field class never draws one (checked against an independent geodesic distance, scikit-fmm)."""

from __future__ import annotations

import numpy as np
import pytest
import skfmm
from hypothesis import given, settings
from hypothesis import strategies as st

from deadlock_cbf import builtin
from deadlock_cbf.reachability import MARGIN, unreachable_goals


def _ring(centre, radius, post, gap_widths, turn):
    """Posts of radius ``post`` on a circle of ``radius`` about ``centre`` with the given surface gaps between
    neighbours (their count is the post count), turned by ``turn``."""
    gaps = np.asarray(gap_widths, dtype=float)
    # the chord between neighbouring centres is gap + 2 post: the angles they subtend, scaled to close the circle
    chords = gaps + 2 * post
    angles = 2 * np.arcsin(np.clip(chords / (2 * radius), -1, 1))
    at = turn + np.concatenate([[0.0], np.cumsum(angles)[:-1]])
    return centre + radius * np.stack([np.cos(at), np.sin(at)], axis=1), angles.sum()


@settings(max_examples=60, deadline=None)
@given(scale=st.floats(0.2, 5.0), turn=st.floats(0, 2 * np.pi), cx=st.floats(-50, 50), cy=st.floats(-50, 50),
       wide=st.booleans(), k=st.integers(0, 7), odd=st.floats(0.0, 1.0))
def test_a_goal_in_a_ring_of_posts_is_reachable_exactly_when_one_gap_fits_the_agent(scale, turn, cx, cy, wide, k,
                                                                                     odd):
    r, post = 1.0 * scale, 0.7 * scale
    count = 8
    # every gap 1.6 r (< 2r) except gap k: open (2.25–2.5 r: above 2(1 + MARGIN + CELL) r and a row of cells more)
    # or closed however little (1.9–1.999 r: the band where the posts' reaches overlap is then thinner than a cell)
    widths = np.full(count, 1.6 * r)
    widths[k] = (2.25 + 0.25 * odd if wide else 1.999 - 0.099 * odd) * r
    # the ring's radius so that the chords close it: solve Σ 2 asin(chord/2R) = 2π by bisection
    lo, hi = max(widths + 2 * post) / 2 + 1e-9, 100.0 * scale
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if _ring(np.zeros(2), mid, post, widths, 0.0)[1] < 2 * np.pi else (mid, hi)
    centre = np.array([cx, cy])
    posts, total = _ring(centre, hi, post, widths, turn)
    assert abs(total - 2 * np.pi) < 1e-6
    starts = np.array([centre + [0.0, 0.0], centre + [3.0 * hi + 4 * r, 0.5 * r]])  # one inside, one outside
    goals = np.array([centre + [3.0 * hi + 4 * r, -3 * r], centre + [0.3 * r, -0.2 * r]])  # each to the other side
    bad = unreachable_goals(starts, goals, np.full(2, r), posts, np.full(count, post))
    assert list(bad) == ([] if wide else [0, 1])


def _geodesic_reachable(start, goal, r, ox, orad, cell=0.05):
    """Independent oracle: the fast-marching distance from the goal over the cells clearing every obstacle by
    (1 + MARGIN) r is finite at the start."""
    lo = np.minimum(np.minimum(start, goal), (ox - orad[:, None]).min(axis=0)) - 3 * r
    hi = np.maximum(np.maximum(start, goal), (ox + orad[:, None]).max(axis=0)) + 3 * r
    xs, ys = (np.arange(lo[k], hi[k], cell * r) for k in range(2))
    X, Y = np.meshgrid(xs, ys, indexing="ij")
    clear = np.min(np.hypot(X[..., None] - ox[:, 0], Y[..., None] - ox[:, 1]) - orad, axis=-1)
    phi = np.hypot(X - goal[0], Y - goal[1]) - 2 * cell * r
    dist = skfmm.distance(np.ma.MaskedArray(phi, clear < (1 + MARGIN) * r), dx=float(cell * r))
    i, j = (int(np.round((start[k] - lo[k]) / (cell * r))) for k in range(2))
    return not np.ma.is_masked(dist[i, j])


@pytest.mark.parametrize("seed", [214, 215])
def test_obstacle_fields_never_seal_a_goal_off(seed):
    # seed 214 first drew a goal in a pocket of two posts and a wall's end (gaps 1.0, 1.8 and 1.45 for a diameter
    # of 2): it is drawn again; seed 215 was fine and is unchanged by the check
    sc = builtin("obstacle-field", 20, seed)
    assert len(unreachable_goals(sc.starts, sc.goals, sc.radii, sc.obstacles_x, sc.obstacles_r)) == 0
    for i in range(sc.n_agents):
        assert _geodesic_reachable(sc.starts[i], sc.goals[i], sc.radii[i], sc.obstacles_x, sc.obstacles_r), i


def test_a_pocket_the_oracle_and_the_check_agree_on():
    # the sealed pocket of the old draw of seed 214 (centres and radii rounded): an agent's goal inside it
    ox = np.array([[1.48, 8.46], [1.45, 5.19], [-0.79, 8.19], [-1.15, 4.87]])
    orad = np.array([0.785, 0.666, 0.5, 0.5])
    wall_a = np.linspace([-0.79, 8.19], [-5.5, 8.0], 9)  # the two arms of the wall, meeting on the left
    wall_b = np.linspace([-1.15, 4.87], [-5.5, 8.0], 9)
    ox, orad = np.concatenate([ox, wall_a, wall_b]), np.concatenate([orad, np.full(18, 0.5)])
    start, goal = np.array([3.92, 8.27]), np.array([0.35, 6.81])
    assert list(unreachable_goals(start[None], goal[None], np.ones(1), ox, orad)) == [0]
    assert not _geodesic_reachable(start, goal, 1.0, ox, orad)
    # an agent of radius 0.6 passes every gap of that pocket
    assert len(unreachable_goals(start[None], goal[None], np.full(1, 0.6), ox, orad)) == 0
    assert _geodesic_reachable(start, goal, 0.6, ox, orad)


def test_reachability_is_2d_and_says_so():
    with pytest.raises(ValueError, match=r"2-D: starts must be \(N, 2\)"):
        unreachable_goals(np.zeros((1, 3)), np.ones((1, 3)), np.ones(1), np.zeros((1, 3)), np.ones(1))


def test_a_scenario_with_a_sealed_goal_warns_before_it_runs():
    # a goal inside a ring of eight posts whose gaps (≈ 1.3) are narrower than the agent (2): a clear warning naming
    # the agent and the fix; a smaller agent (radius 0.5) passes the same gaps and gets none
    import warnings

    from deadlock_cbf.errors import ImpossibleTaskWarning
    from deadlock_cbf.scenarios import Scenario

    ring = 2.9 * np.stack([np.cos(np.arange(8) * np.pi / 4), np.sin(np.arange(8) * np.pi / 4)], axis=1)
    kw = dict(name="ring", starts=np.array([[10.0, 0.5], [-9.0, 0.0]]), goals=np.array([[-10.0, 0.0], [0.2, 0.1]]),
              obstacles_x=ring, obstacles_r=np.full(8, 0.45))
    with pytest.warns(ImpossibleTaskWarning, match=r"seal agent 1's goal \[0\.2, 0\.1\] off .* radius 1 .*widen a gap"):
        Scenario(radii=np.ones(2), **kw)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        Scenario(radii=np.full(2, 0.5), **kw)
