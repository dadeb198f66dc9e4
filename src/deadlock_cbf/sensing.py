"""What every agent senses of the world: neighbour search and the construction of all observations at once.

An agent j (or a static obstacle) is sensed by agent i when the nearest point of its disc is within the sensing
radius r_s of x_i: ‖x_i − x_j‖ − r_j ≤ r_s.  With ``sensing_radius=None`` every other agent and every obstacle is
sensed, as in the paper.  With a sensing radius, neighbours come from a k-d tree (:class:`scipy.spatial.cKDTree`),
so the search costs O(N log N) instead of O(N²).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from scipy.spatial import cKDTree

from .observation import ObservationBatch

__all__ = ["neighbour_indices", "observe"]

Array = NDArray[np.float64]
IntArray = NDArray[np.int_]


def _pad_pairs(i: IntArray, j: IntArray, n: int) -> IntArray:
    """Rows i of (i, j) pairs as a padded (n, K) index array (−1 padding), j ascending in each row."""
    order = np.lexsort((j, i))
    i, j = i[order], j[order]
    counts = np.bincount(i, minlength=n)
    out = np.full((n, int(counts.max(initial=0))), -1, dtype=int)
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
    out[i, np.arange(i.size) - starts[i]] = j
    return out


def neighbour_indices(
    x: Array, radius: Array, sensing_radius: float | None, centers: Array | None = None,
    center_radius: Array | None = None,
) -> IntArray:
    """Indices (N, K) of what each of the N agents at ``x`` senses, padded with −1 (ascending per row).

    Without ``centers`` the candidates are the agents themselves (an agent never senses itself); with
    ``centers`` (M, d) and their radii they are those points (e.g. static obstacles).
    """
    n = x.shape[0]
    self_search = centers is None
    pts = x if centers is None else centers
    prad = radius if center_radius is None else center_radius
    m = pts.shape[0]
    if m == 0 or n == 0:
        return np.full((n, 0), -1, dtype=int)
    if sensing_radius is None:
        if self_search:
            if n == 1:
                return np.full((1, 0), -1, dtype=int)
            idx = np.broadcast_to(np.arange(n - 1), (n, n - 1))
            return idx + (idx >= np.arange(n)[:, None])
        return np.broadcast_to(np.arange(m), (n, m)).copy()
    reach = sensing_radius + float(prad.max())
    if n * m <= 40_000:
        dist = np.linalg.norm(x[:, None, :] - pts[None, :, :], axis=-1)
        if self_search:
            np.fill_diagonal(dist, np.inf)
        i, j = np.nonzero(dist - prad[None, :] <= sensing_radius)
        return _pad_pairs(i, j, n)
    if self_search:
        pairs = cKDTree(x).query_pairs(reach, output_type="ndarray")
        i = np.concatenate([pairs[:, 0], pairs[:, 1]])
        j = np.concatenate([pairs[:, 1], pairs[:, 0]])
    else:
        rec = cKDTree(x).sparse_distance_matrix(cKDTree(pts), reach, output_type="ndarray")
        i, j = rec["i"].astype(int), rec["j"].astype(int)
    keep = np.linalg.norm(x[i] - pts[j], axis=-1) - prad[j] <= sensing_radius
    return _pad_pairs(i[keep], j[keep], n)


def observe(
    x: Array,
    goal: Array,
    radius: Array,
    Q: Array,
    u_last: Array,
    obstacle_x: Array | None = None,
    obstacle_radius: Array | None = None,
    sensing_radius: float | None = None,
    risk: Array | None = None,
) -> ObservationBatch:
    """Every agent's observation of the world (agent axis first).

    Args:
        x, goal: (N, d) positions and goals.  radius: (N,).  Q: (N, d, d).  u_last: (N, d) last velocities.
        obstacle_x, obstacle_radius: static obstacles (M, d), (M,).
        sensing_radius: r_s, or None to sense everything.
        risk: (N,) the risks the agents broadcast (for ``responsibility="risk"``), or None.
    """
    n, d = x.shape
    ox = np.zeros((0, d)) if obstacle_x is None else obstacle_x
    orad = np.zeros(0) if obstacle_radius is None else obstacle_radius
    nb = neighbour_indices(x, radius, sensing_radius)
    ob = neighbour_indices(x, radius, sensing_radius, ox, orad)
    nmask, omask = nb >= 0, ob >= 0
    nbc, obc = np.where(nmask, nb, 0), np.where(omask, ob, 0)
    risk_arr = np.full(n, np.nan) if risk is None else risk
    if ox.shape[0] == 0:
        ox, orad = np.zeros((1, d)), np.ones(1)
    return ObservationBatch(
        x=x, goal=goal, radius=radius, Q=Q, u_last=u_last,
        other_x=np.concatenate([x[nbc], ox[obc]], axis=1),
        other_radius=np.concatenate([np.where(nmask, radius[nbc], 1.0), np.where(omask, orad[obc], 1.0)], axis=1),
        other_u=np.concatenate([np.where(nmask[..., None], u_last[nbc], 0.0), np.zeros(obc.shape + (d,))], axis=1),
        other_risk=np.concatenate([np.where(nmask, risk_arr[nbc], np.nan), np.full(obc.shape, np.nan)], axis=1),
        other_static=np.concatenate([np.zeros_like(nmask), omask], axis=1),
        mask=np.concatenate([nmask, omask], axis=1),
    )
