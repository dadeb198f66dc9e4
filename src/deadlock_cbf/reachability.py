"""Can an agent get from its start to its goal at all?  Connectivity of the free space of a disc among static discs.

An agent of radius r can stand at p where every obstacle surface is at least r away, ‖p − o_k‖ ≥ r + ρ_k: the
free configuration space.  A goal in another connected component of it than the start — a pocket whose every way
in is a gap narrower than 2r — is out of reach of every controller that keeps the agent clear of the obstacles,
whatever its liveness; a scenario generator must not draw such an instance (an obstacle field once sealed an
agent's goal behind a post, 1.0 from a wall's end and 1.8 from the next post, and the run counted as a deadlock).

The space is a grid of cells of ``cell``·r (8-connected), free where the centre clears every obstacle by
(1 + margin + cell)·r — the cell's slack so that the band where two obstacles' reaches overlap, however thin, always
holds a cell centre: a gap narrower than 2r never counts as open, one wider than 2(1 + margin + cell)·r + √2 cell·r
(2.21 r; the free band then holds a chain of cells) always does, and "reachable" means reachable with that
margin.  2-D; other agents are not obstacles here.  Lengths in the scenario's unit, agent axis first.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from scipy import ndimage

__all__ = ["unreachable_goals", "blocked_cells", "MARGIN", "CELL", "MAX_CELLS"]

Array = NDArray[np.float64]

MARGIN = 0.02  #: a gap of 2(1 + MARGIN + CELL)·r + √2·CELL·r (2.21 r) counts as open for sure
CELL = 0.05  #: grid cell [radii]
MAX_CELLS = 4e6  #: the largest grid checked (a few MB, tens of ms)
_PAD = 3.0  #: the grid reaches this many radii beyond every start, goal and obstacle (the open space round them)


def blocked_cells(axes: list[Array], lo: Array, step: float, centres: Array, reach: Array) -> NDArray[np.bool_]:
    """The cells (a grid of d axes of cell centres ``axes``, the first at ``lo``, side ``step``) whose centre is
    closer than ``reach`` (M,) to one of the ``centres`` (M, d) — only the cells within each one's bounding box are
    visited (also the routing grid's, :mod:`deadlock_cbf.routing`)."""
    shape = tuple(len(a) for a in axes)
    blocked = np.zeros(shape, dtype=bool)
    for c, rc in zip(centres, reach):
        first = np.maximum(np.floor((c - rc - lo) / step).astype(int), 0)
        last = np.minimum(np.ceil((c + rc - lo) / step).astype(int) + 1, shape)
        if np.any(last <= first):
            continue
        box = np.meshgrid(*(axes[k][first[k]:last[k]] - c[k] for k in range(len(axes))), indexing="ij")
        blocked[tuple(slice(a, b) for a, b in zip(first, last))] |= sum(v**2 for v in box) < rc * rc
    return blocked


def _free_labels(axes: list[Array], lo: Array, step: float, ox: Array, reach: Array) -> NDArray[np.int32]:
    """Connected components (8-connected, so that the free cells in the cusp where two obstacles' reaches meet do
    not form islands of their own; 0: blocked) of the cells :func:`blocked_cells` leaves free."""
    return ndimage.label(~blocked_cells(axes, lo, step, ox, reach), structure=np.ones((3, 3), dtype=bool))[0]


def unreachable_goals(starts: Array, goals: Array, radii: Array, obstacles_x: Array | None,
                      obstacles_r: Array | None, margin: float = MARGIN, cell: float = CELL,
                      max_cells: float = MAX_CELLS) -> NDArray[np.int_] | None:
    """Indices (ascending) of the agents whose goal is not reachable from their start among the static discs.

    Args:
        starts, goals: (N, 2) [length].  radii: (N,) agent radii [length].
        obstacles_x: (M, 2) obstacle centres, obstacles_r: (M,) their radii [length]; None or empty: none.
        margin: the gap an agent passes is at least 2(1 + margin) r wide, and up to a cell more (module docstring).
        cell: the grid cell [radii].
        max_cells: the largest grid checked; where a map holds more cells of some agent's radius, nothing is
            checked (None is returned).

    Returns an empty array when every goal is reachable.  A start or goal closer than r to an obstacle surface
    counts as unreachable; one within the margin of a surface (in a gap a little narrower than the margin asks)
    counts as the nearest free cell it can get to.
    """
    starts, goals = np.asarray(starts, dtype=float), np.asarray(goals, dtype=float)
    radii = np.asarray(radii, dtype=float)
    if starts.ndim != 2 or starts.shape[1] != 2:
        raise ValueError(f"unreachable_goals is 2-D: starts must be (N, 2). Got shape {starts.shape}")
    if obstacles_x is None or len(obstacles_x) == 0:
        return np.zeros(0, dtype=np.int_)
    ox, orad = np.asarray(obstacles_x, dtype=float).reshape(-1, 2), np.asarray(obstacles_r, dtype=float)
    bad: list[int] = []
    for r in np.unique(radii):  # one grid and one labelling per distinct radius
        agents = np.flatnonzero(radii == r)
        step = cell * r
        points = np.concatenate([starts[agents], goals[agents]])
        lo = np.minimum(points.min(axis=0), (ox - orad[:, None]).min(axis=0)) - _PAD * r
        hi = np.maximum(points.max(axis=0), (ox + orad[:, None]).max(axis=0)) + _PAD * r
        if np.prod((hi - lo) / step) > max_cells:
            return None
        axes = [lo[k] + step * np.arange(int(np.ceil((hi[k] - lo[k]) / step)) + 1) for k in range(2)]
        # a cell's slack on the reach: a blocked band thinner than the cells' spacing could fall between centres
        label = _free_labels(axes, lo, step, ox, orad + (1.0 + margin + cell) * r)
        cells = np.clip(np.round((np.stack([starts[agents], goals[agents]]) - lo) / step).astype(int), 0,
                        np.array(label.shape) - 1)  # (2, n, 2): the cells of the starts and of the goals
        ends = label[cells[..., 0], cells[..., 1]]
        if np.any(ends == 0):  # a start or goal within the margin of a surface (e.g. in a gap a little too narrow)
            # takes its nearest free cell if it can get there: in the same component of the free space without the
            # margin (less a cell, for the rounding to cells)
            exact = _free_labels(axes, lo, step, ox, orad + (1.0 - cell) * r)
            nearest = ndimage.distance_transform_edt(label == 0, return_indices=True)[1]
            to = nearest[0][cells[..., 0], cells[..., 1]], nearest[1][cells[..., 0], cells[..., 1]]
            joined = (exact[cells[..., 0], cells[..., 1]] > 0) & (exact[to] == exact[cells[..., 0], cells[..., 1]])
            ends = np.where((ends == 0) & joined, label[to], ends)
        bad.extend(int(i) for i in agents[(ends[0] == 0) | (ends[0] != ends[1])])
    return np.array(sorted(bad), dtype=np.int_)
