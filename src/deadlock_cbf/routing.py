"""Geodesic routing on the static obstacles: the goal an agent steers to while its own goal is out of sight.

The CLF V_i = ‖x_i − g_i‖² (Eq. 7) is a navigation function only in open space: where a wall stands between an
agent and its goal (a corridor's bend, the far side of a wall with a door, an arm of an intersection it was pushed
into) its minimum over the free space is a local one at the wall, and no rotation of the goal by a bounded angle
leads round a corner.  With ``route: geodesic`` every agent steers instead to its *routed goal*

    g̃_i = λ_i g_i + (1 − λ_i) (x_i − d_i(x_i) ∇d_i(x_i) / ‖∇d_i(x_i)‖),   λ_i = clip((c_i/r_i − ρ_b)/(ρ_v − ρ_b), 0, 1),

with the geodesic distance d_i(x) to g_i (the second term is the goal the length of the route ahead) and c_i the
clearance of the segment x_i → g_i from the static obstacles: the goal itself where the segment clears them by
ρ_v r_i, the route where it clears them by less than ρ_b r_i, continuous in between.  Every equation of the
formulation then reads g̃_i for g_i: the CLF pulls along the route with the speed of the remaining route length,
and where the goal is in sight (every scenario without obstacles in the way) nothing changes at all.

The distance d_i is the geodesic distance to g_i over the free space of an agent of radius r_i — the cells of a grid
(cell CELL·r_i) whose centre clears every obstacle by ρ_g r_i — computed by the fast marching method (scikit-fmm,
second order) once per agent at the start; g̃_i follows the descent direction −∇d_i, interpolated multilinearly
between cell centres, so it turns smoothly round corners (ρ_g < ρ_v < 1: the grid keeps a one-agent gap open; the
routed goal is a direction, the CBF rows keep the agent safe).  Each agent plans alone, on the static map it is
given — routing is decentralized like the rest of the controller; movers and other agents are not on the map.
The map holds the walls (:func:`walls`), and it closes every gap between two of them narrower than the agent
(surfaces closer than 2r_i) with a filler disc (:func:`closed_map`): the grid's clearance ρ_g < 1 keeps a one-agent
gap open, and without the fillers it also kept open gaps the agent cannot pass (a post beside a wall's end), into
which the route then led.  An agent can still stand in the mouth of such a gap with its centre inside the filler's
clearance, where no cell about it is reached: there it steers by the way out — the field extended into the cells the
route does not reach by their nearest reached cell (its value plus the distance to it, a Euclidean distance
transform), in the direction straight out of the filler, −(x − c)/‖x − c‖ from its centre c — and not at its goal
through the gap (measured: plain CLF-CBF from the mouth stayed there; with the way out it is home in 8.6 s, as the
resolving methods, which had got out by turning, in 9.3 s).  The direction is the filler's, not the nearest reached
cell's: an agent that has slid into a gap a little narrower than itself stands just off its narrowest point (the
filler's centre), on the side it came in by, where the nearest reached cell lies on either side by the grid's
roundoff — and on the far side it led the agent on into the gap (an obstacle field: stuck there for 100 s).
Within the field's zero sphere about the goal (one cell) g̃_i = g_i, and there the field's gradient is the exact one,
(c − g)/‖c − g‖: differences across the distance's apex point anywhere, and one-sided beside a blocked cell they
pointed away from the goal (an obstacle field: an agent 0.34 radii short of its goal, the cells between it and the
goal within ρ_g r of a filler, was routed away from it and stood there 95 s).
Shapes: agent axis first, x (N, d) with d = 2 or 3, lengths in the scenario's unit.
"""

from __future__ import annotations

import functools
from typing import NamedTuple

import numpy as np
import skfmm
from numba import njit
from numpy.typing import NDArray
from scipy.ndimage import distance_transform_edt
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from . import _numba_cache  # noqa: F401 - before any compiled function: the cache's locators
from .reachability import blocked_cells

__all__ = ["Router", "segment_clearance", "walls", "closed_map", "warm_up"]

Array = NDArray[np.float64]

CELL = 0.25  #: grid cell [radii]
GRID_CLEARANCE = 0.5  #: ρ_g: a cell is free where its centre clears every obstacle by ρ_g r
SIGHT_CLEARANCE = 0.9  #: ρ_v: the goal is in sight where the straight segment clears every obstacle by ρ_v r
BLEND_CLEARANCE = 0.6  #: ρ_b: below this clearance of the segment [radii] the route alone, the goal not at all
WALL = 4.0  #: obstacles on the route's map: clusters whose extent exceeds WALL radii (walls, not posts)
MAX_CELLS = 250_000  #: the grid's cell count bound; a larger map gets coarser cells


@njit(cache=True, inline="always")
def _clearance(a, b, ox, orad):
    """Smallest distance from the segment a → b (d,) to the surfaces of the discs (ox (M, d), orad (M,))."""
    d = a.shape[0]
    ab2 = 0.0
    for k in range(d):
        ab2 += (b[k] - a[k]) ** 2
    clear = np.inf
    for m in range(ox.shape[0]):
        t = 0.0
        for k in range(d):
            t += (ox[m, k] - a[k]) * (b[k] - a[k])
        t = min(max(t / max(ab2, 1e-300), 0.0), 1.0)
        dist2 = 0.0
        for k in range(d):
            dist2 += (ox[m, k] - a[k] - t * (b[k] - a[k])) ** 2
        clear = min(clear, np.sqrt(dist2) - orad[m])
    return clear


@njit(cache=True)
def _clearances(a, b, ox, orad, out):
    for i in range(a.shape[0]):
        out[i] = _clearance(a[i], b[i], ox, orad)


def segment_clearance(a: Array, b: Array, centres: Array, radii: Array) -> Array:
    """Smallest distance (N,) from the segments a → b (N, d) to the surfaces of the discs (centres (M, d), radii
    (M,)); +inf without discs."""
    out = np.empty(len(a))
    c_ = np.ascontiguousarray
    _clearances(c_(a, dtype=float), c_(b, dtype=float), c_(centres, dtype=float).reshape(-1, a.shape[1]),
                c_(radii, dtype=float), out)
    return out


class _Field:
    """Geodesic distance fields to K goals on one grid: values (K, C) and gradients (K, C, d) at the C cell centres
    (row-major over ``shape``; the first centre at ``lo``, side ``cell``)."""

    def __init__(self, ox: Array, orad: Array, radius: float, goals: Array, points: Array, sealed: bool = False
                 ) -> None:
        d = goals.shape[1]
        pad = 4.0 * radius
        lo = np.minimum(points.min(axis=0), (ox - orad[:, None]).min(axis=0)) - pad
        hi = np.maximum(points.max(axis=0), (ox + orad[:, None]).max(axis=0)) + pad
        self.cell = max(CELL * radius, float(np.prod(hi - lo) / MAX_CELLS) ** (1.0 / d))
        self.shape = tuple(int(v) for v in np.maximum(np.ceil((hi - lo) / self.cell), 2))
        self.lo = lo + 0.5 * self.cell  # the first cell's centre
        axes = [self.lo[k] + self.cell * np.arange(self.shape[k]) for k in range(d)]
        blocked = blocked_cells(axes, self.lo, self.cell, ox, orad + GRID_CLEARANCE * radius)  # within ρ_g r
        centres = np.meshgrid(*axes, indexing="ij")
        self.value = np.empty((len(goals), *self.shape))
        self.grad = np.empty((len(goals), *self.shape, d))
        self.free = np.empty((len(goals), *self.shape), dtype=bool)
        for k, g in enumerate(goals):  # zero level set: a sphere of one cell about the goal
            phi = np.sqrt(sum((c - gk) ** 2 for c, gk in zip(centres, g))) - self.cell
            try:
                field = skfmm.distance(np.ma.MaskedArray(phi, blocked & (phi > 0)), dx=self.cell, order=2)
            except ValueError:  # no free cell borders the goal's sphere: the goal lies within ρ_g r of a wall or a
                # filler (a goal the disc fits at, in the mouth of a corner the map closes); its own neighbourhood,
                # ρ_g r beyond the sphere, is freed — the agent reaches its goal from there; where nothing else
                # reaches that neighbourhood the goal is sealed, as any goal the map cuts off
                if sealed:
                    raise
                near = phi <= GRID_CLEARANCE * radius
                field = skfmm.distance(np.ma.MaskedArray(phi, blocked & ~near), dx=self.cell, order=2)
            value = np.ma.filled(field.astype(float), np.inf) + self.cell  # the distance from the sphere, + its radius
            value[phi <= 0] = np.maximum(phi[phi <= 0] + self.cell, 0.0)  # inside the sphere: the distance itself
            self.free[k] = free = np.isfinite(value)
            self.grad[k] = np.stack(_gradient(value, self.cell), axis=-1)
            # inside the sphere the value is the distance itself: its gradient exactly, (c − g)/‖c − g‖ — the
            # differences straddle the cone's apex there, and one-sided next to a blocked cell they point away from
            # the goal (measured: an agent 0.34 r below its goal, the cells between within ρ_g r of a filler, was
            # routed away from it and stood there 95 s)
            inside = phi <= 0
            offset = np.stack([c[inside] - gk for c, gk in zip(centres, g)], axis=-1)
            norm = np.linalg.norm(offset, axis=-1, keepdims=True)
            self.grad[k][inside] = np.divide(offset, norm, out=np.zeros_like(offset), where=norm > 0)
            if free.any() and not free.all():  # the way out of the cells the route does not reach
                gap, nearest = distance_transform_edt(~free, return_indices=True)
                value = value[tuple(nearest)] + self.cell * gap
                self.grad[k][~free] = np.stack(_gradient(value, self.cell), axis=-1)[~free]
            self.value[k] = value
        # as the compiled query reads them: values (K, C), gradients (K, C, d), reached (K, C), C cells row-major
        self.value, self.grad = self.value.reshape(len(goals), -1), self.grad.reshape(len(goals), -1, d)
        self.free = self.free.reshape(len(goals), -1)
        self.cells = np.asarray(self.shape, dtype=np.int64)


@njit(cache=True)
def _routed(x, goal, radius, ox, orad, fx, fclear, lo, cell, shape, value, grad, free, out):  # noqa: C901
    """The routed goals (module docstring) of n agents into ``out`` (n, d): x, goal (n, d), radius (n,), the map
    (M, d), (M,), its fillers' centres (F, d) and clearances (F,), and fields k = 0 … n−1 on the grid (first centre
    lo (d,), side cell, shape (d,) cells)."""
    n, d = x.shape
    stride = np.ones(d, dtype=np.int64)
    for a in range(d - 2, -1, -1):
        stride[a] = stride[a + 1] * shape[a + 1]
    g = np.empty(d)
    frac = np.empty(d)
    base = np.empty(d, dtype=np.int64)
    for i in range(n):
        near = 0.0
        for a in range(d):
            near += (x[i, a] - goal[i, a]) ** 2
        if near <= cell * cell:  # within the field's zero sphere (one cell): the goal itself, the route's end
            for a in range(d):
                out[i, a] = goal[i, a]
            continue
        clear = _clearance(x[i], goal[i], ox, orad)  # the clearance of the segment x → goal from the walls
        sight = min(max((clear / radius[i] - BLEND_CLEARANCE) / (SIGHT_CLEARANCE - BLEND_CLEARANCE), 0.0), 1.0)
        for a in range(d):
            out[i, a] = goal[i, a]
        if sight >= 1.0:
            continue
        for a in range(d):  # multilinear interpolation over the reachable corners of x's cell
            s = min(max((x[i, a] - lo[a]) / cell, 0.0), shape[a] - 1.000001)
            base[a] = int(np.floor(s))
            frac[a] = s - base[a]
        mouth = False
        for reached in (True, False):  # the corners the route reaches; where it reaches none, the way out
            mouth = not reached
            dist, weight = 0.0, 0.0
            g[:] = 0.0
            for corner in range(2 ** d):
                w, flat = 1.0, 0
                for a in range(d):
                    bit = (corner >> (d - 1 - a)) & 1
                    w *= frac[a] if bit else 1.0 - frac[a]
                    flat += (base[a] + bit) * stride[a]
                v = value[i, flat]
                if (reached and not free[i, flat]) or not np.isfinite(v):
                    continue
                dist += w * v
                weight += w
                for a in range(d):
                    g[a] += w * grad[i, flat, a]
            if weight > 1e-12:
                break
        if mouth and weight > 1e-12:  # in a closed gap's mouth: out of it on the side where the agent stands
            _out_of_mouth(x[i], fx, fclear, weight, g)
        norm = 0.0
        for a in range(d):
            norm += g[a] * g[a]
        norm = np.sqrt(norm) / max(weight, 1e-12)
        if weight <= 1e-12 or norm <= 1e-9:
            continue  # unreachable or on a ridge: the goal itself
        dist /= weight
        for a in range(d):  # x − d ∇d/‖∇d‖, blended into the goal by the sight
            routed = x[i, a] - dist * g[a] / (weight * norm)
            out[i, a] = sight * goal[i, a] + (1.0 - sight) * routed


@njit(cache=True, inline="always")
def _out_of_mouth(x, fx, fclear, weight, g):
    """Where x (d,) lies within the clearance of a filler (the nearest such, fx (F, d), fclear (F,)), the direction
    g (d,) of the way out (a sum of corner gradients of total ``weight``) becomes −weight (x − c)/‖x − c‖, c that
    filler's centre: straight out of the gap's mouth on the side where the agent stands — it cannot be past the
    filler's centre, the gap's narrowest point (narrower than the agent), so that is the side it came in by.  The
    nearest reached cell, which the field's extension follows, can lie on either side there (measured: an agent at
    the narrowest point of a gap 0.05 % too narrow was steered on through it for 100 s).  Elsewhere (or at the
    centre itself) g is left as it is."""
    best, k = 0.0, -1
    for f in range(fx.shape[0]):
        s = 0.0
        for a in range(x.shape[0]):
            s += (x[a] - fx[f, a]) ** 2
        s = np.sqrt(s)
        if s < fclear[f] and (k < 0 or s - fclear[f] < best):
            best, k = s - fclear[f], f
    if k < 0:
        return
    s = best + fclear[k]
    if s <= 1e-9 * fclear[k]:
        return
    for a in range(x.shape[0]):
        g[a] = weight * (fx[k, a] - x[a]) / s


def _gradient(value: Array, cell: float) -> list[Array]:
    """∂value/∂x_k at every cell: central differences, one-sided next to unreachable cells (zero if isolated)."""
    out = []
    for axis in range(value.ndim):
        ahead, behind = np.full_like(value, np.inf), np.full_like(value, np.inf)
        body = [slice(None)] * value.ndim
        body[axis] = slice(0, -1)
        tail = list(body)
        tail[axis] = slice(1, None)
        ahead[tuple(body)] = value[tuple(tail)]
        behind[tuple(tail)] = value[tuple(body)]
        fa, fb, f0 = np.isfinite(ahead), np.isfinite(behind), np.isfinite(value)
        with np.errstate(invalid="ignore"):
            g = np.where(fa & fb, (ahead - behind) / (2 * cell),
                         np.where(fa, (ahead - value) / cell, np.where(fb, (value - behind) / cell, 0.0)))
        out.append(np.where(f0, g, 0.0))
    return out


def _closed_gaps(ox: Array, orad: Array, radius: float) -> tuple[NDArray[np.int_], Array]:
    """Pairs (P, 2) of obstacles whose surfaces are closer than 2r (an agent of ``radius`` cannot pass between
    them), and those gaps (P,) between their surfaces (≤ 0: they touch or overlap)."""
    if len(orad) < 2:
        return np.zeros((0, 2), dtype=int), np.zeros(0)
    pairs = cKDTree(ox).query_pairs(2.0 * orad.max() + 2.0 * radius, output_type="ndarray").reshape(-1, 2)
    gap = np.linalg.norm(ox[pairs[:, 0]] - ox[pairs[:, 1]], axis=1) - orad[pairs[:, 0]] - orad[pairs[:, 1]]
    close = gap < 2.0 * radius
    return pairs[close], gap[close]


def walls(ox: Array, orad: Array, radius: float) -> NDArray[np.bool_]:
    """Which obstacles (M,) are on the route's map of an agent of ``radius``: those of a cluster — discs closer than
    2r, between which the agent cannot pass — whose bounding box has a diagonal over WALL·r.  Smaller clusters
    (posts, single discs of the agent's size) are left to the local controller, which turns round them."""
    if len(orad) == 0:
        return np.zeros(0, dtype=bool)
    pairs, _ = _closed_gaps(ox, orad, radius)
    m = len(orad)
    graph = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])) if len(pairs) else ([], ([], [])),
                       shape=(m, m))
    count, label = connected_components(graph, directed=False)
    keep = np.zeros(m, dtype=bool)
    for c in range(count):
        members = label == c
        lo = (ox[members] - orad[members, None]).min(axis=0)
        hi = (ox[members] + orad[members, None]).max(axis=0)
        keep[members] = np.linalg.norm(hi - lo) > WALL * radius
    return keep


def closed_map(ox: Array, orad: Array, radius: float) -> tuple[Array, Array]:
    """The route's map (centres (M', d), radii (M',)) of an agent of ``radius``: the walls (:func:`walls`) and,
    between two of them closer than 2r whose surfaces do not touch, a filler disc that closes the gap (centred
    between the surfaces, radius half the gap) — a gap the agent cannot pass is closed on its map, for the grid and
    the sight test alike.  A filler whose centre lies inside a wall disc closes nothing (two discs of one wall a few
    apart), nor one whose centre a wider filler covers: both are left out.  The fillers come last."""
    wx, wr, fx, fr = _map_parts(ox, orad, radius)
    return np.concatenate([wx, fx]), np.concatenate([wr, fr])


def _map_parts(ox: Array, orad: Array, radius: float, posts: bool = False) -> tuple[Array, Array, Array, Array]:
    """The walls (centres, radii) and the fillers (centres, radii) of :func:`closed_map` (``posts``: every
    obstacle counts as a wall)."""
    on_map = np.ones(len(orad), dtype=bool) if posts else walls(ox, orad, radius)
    wx, wr = ox[on_map], orad[on_map]
    pairs, gap = _closed_gaps(wx, wr, radius)
    a, b = wx[pairs[:, 0]], wx[pairs[:, 1]]
    dist = np.linalg.norm(b - a, axis=1)
    open_ = gap > 0.0
    a, b, dist, gap, ra = a[open_], b[open_], dist[open_], gap[open_], wr[pairs[open_, 0]]
    centre = a + (b - a) * ((ra + 0.5 * gap) / dist)[:, None]
    keep: list[int] = []
    if len(centre):
        walls_near = cKDTree(wx).query_ball_point(centre, wr.max())
        for k in np.argsort(-gap):  # the widest first; one whose centre another filler covers is left out too
            if np.any(np.linalg.norm(wx[walls_near[k]] - centre[k], axis=1) < wr[walls_near[k]]):
                continue
            if keep and np.any(np.linalg.norm(centre[keep] - centre[k], axis=1) < 0.5 * gap[keep]):
                continue
            keep.append(int(k))
    return wx, wr, centre[keep].reshape(-1, ox.shape[1]), 0.5 * gap[keep] + 1e-6 * radius


class _Plan(NamedTuple):
    """The agents of one (map group, radius), their goals (K, d) and radii (K,), their walls and fields."""

    agents: NDArray[np.int_]
    goals: Array
    radii: Array
    walls_x: Array
    walls_r: Array
    fillers_x: Array  #: (F, d) the fillers' centres
    fillers_clear: Array  #: (F,) their radii + ρ_g r: within, no cell of the route is reached
    field: _Field


class Router:
    """The routed goals g̃ (module docstring) of N agents on their static maps.

    Args:
        goals: (N, d) goals.  radii: (N,) agent radii.  obstacles_x: (M, d), obstacles_r: (M,) the static map.
        points: (P, d) points the grid must also cover (e.g. the starts): it spans them, the goals and the map,
            padded by 4 radii (outside it an agent steers by the nearest cell).
        groups: (N,) the map group of each agent, obstacle_groups (M,) of each obstacle and point_groups (P,) of
            each point (several scenarios batched: an agent routes on its own scenario's map); None: one map.
        posts: put every obstacle on the map, posts too (:func:`walls` keeps only the clusters larger than WALL
            radii); a detour's map (:mod:`deadlock_cbf.detour`).
        sealed: a goal that no free cell of the grid borders (the map within ρ_g r of it all round) raises
            ValueError — a detour's plan, whose map of agents at rest crowds the goal, counts it sealed; by default
            the goal's own neighbourhood is freed instead, so that a route always leads to its goal.
    """

    def __init__(self, goals: Array, radii: Array, obstacles_x: Array, obstacles_r: Array, points: Array | None = None,
                 groups: NDArray[np.int_] | None = None, obstacle_groups: NDArray[np.int_] | None = None,
                 point_groups: NDArray[np.int_] | None = None, *, posts: bool = False, sealed: bool = False) -> None:
        self.goals_ = np.asarray(goals, dtype=float)
        self.radii = np.asarray(radii, dtype=float)
        d = self.goals_.shape[1]
        self.groups = np.zeros(len(self.radii), dtype=int) if groups is None else np.asarray(groups)
        ogroups = np.zeros(len(obstacles_r), dtype=int) if obstacle_groups is None else np.asarray(obstacle_groups)
        pts = np.zeros((0, d)) if points is None else np.asarray(points, dtype=float).reshape(-1, d)
        pgroups = np.zeros(len(pts), dtype=int) if point_groups is None else np.asarray(point_groups)
        self._plans: list[_Plan] = []  # per (map group, radius)
        for g in np.unique(self.groups):
            ox, orad = obstacles_x[ogroups == g], obstacles_r[ogroups == g]
            if len(orad) == 0:
                continue
            cover = np.concatenate([self.goals_[self.groups == g], pts[pgroups == g]])
            for radius in np.unique(self.radii[self.groups == g]):
                agents = np.flatnonzero((self.groups == g) & (self.radii == radius))
                wx, wr, fx, fr = _map_parts(ox, orad, float(radius), posts)
                wx, wr = np.concatenate([wx, fx]), np.concatenate([wr, fr])  # closed_map
                if len(wr):
                    field = _Field(wx, wr, float(radius), self.goals_[agents], cover, sealed)
                    self._plans.append(_Plan(agents, self.goals_[agents], self.radii[agents], wx, wr, fx,
                                             fr + GRID_CLEARANCE * radius, field))

    @property
    def active(self) -> bool:
        """Whether any agent has obstacles on its map (otherwise g̃ = g always)."""
        return bool(self._plans)

    def reaches(self, x: Array, within: float = 0.0) -> bool:
        """Whether the route of the first agent reaches its position ``x`` (d,): a cell reached from its goal lies
        within ``within`` [length] of x's cell (an agent in the mouth of a closed gap stands in a filler's
        clearance, where no cell is reached, and steers out by the nearest reached one); True without a map."""
        for plan in self._plans:
            if plan.agents[0] == 0:
                f = plan.field
                free = f.free[0].reshape(f.shape)
                at = np.round((np.asarray(x, dtype=float) - f.lo) / f.cell).astype(int)
                k = int(np.ceil(within / f.cell))
                lo, hi = np.clip(at - k, 0, f.cells), np.clip(at + k + 1, 0, f.cells)
                box = tuple(slice(a, b) for a, b in zip(lo, hi))
                near = np.meshgrid(*(np.arange(a, b) for a, b in zip(lo, hi)), indexing="ij")
                dist2 = sum((n - c) ** 2 for n, c in zip(near, at)) * f.cell ** 2
                return bool(np.any(free[box] & (dist2 <= within ** 2 + 1e-12)))
        return True

    def goals(self, x: Array) -> Array:
        """The routed goals g̃ (N, d) at the agents' positions ``x`` (N, d)."""
        out = self.goals_.copy()
        for plan in self._plans:
            f = plan.field
            routed = np.empty((len(plan.agents), x.shape[1]))
            _routed(np.ascontiguousarray(x[plan.agents], dtype=float), plan.goals, plan.radii, plan.walls_x,
                    plan.walls_r, plan.fillers_x, plan.fillers_clear, f.lo, f.cell, f.cells, f.value, f.grad, f.free,
                    routed)
            out[plan.agents] = routed
        return out


@functools.cache  # once per process
def warm_up() -> None:
    """Compile (or load from numba's cache) the route's query: an agent's first detour (:mod:`deadlock_cbf.detour`)
    would otherwise compile it mid-run, a second here and several on a loaded machine, in a robot's control cycle."""
    Router(np.zeros((1, 2)), np.ones(1), np.array([[3.0, 0.0]]), np.ones(1), posts=True).goals(np.array([[-3.0, 0.0]]))
