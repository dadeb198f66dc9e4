"""What every agent senses of the world: neighbour search and the construction of all observations at once.

An agent j (or a static obstacle) is sensed by agent i when the nearest point of its disc is within the sensing
radius r_s of x_i: ‖x_i − x_j‖ − r_j ≤ r_s.  With ``sensing_radius=None`` every other agent and every obstacle is
sensed, as in the paper.  With a sensing radius, neighbours come from a compiled uniform-grid search
(:mod:`deadlock_cbf.spatial`), so the search costs O(N) for a bounded density instead of O(N²).
"""

from __future__ import annotations

import dataclasses

import numpy as np
from numba import njit
from numpy.typing import NDArray

from . import _numba_cache  # noqa: F401 - before any compiled function: the cache's locators
from .observation import ObservationBatch
from .spatial import within_reach

__all__ = ["neighbor_indices", "observe", "sensed", "gather", "pressed_neighbours"]

Array = NDArray[np.float64]
IntArray = NDArray[np.int_]


def neighbor_indices(
    x: Array, radius: Array, sensing_radius: float | None, centers: Array | None = None,
    center_radius: Array | None = None, groups: IntArray | None = None, center_groups: IntArray | None = None,
) -> IntArray:
    """Indices (N, K) of what each of the N agents at ``x`` senses, padded with −1 (ascending per row).

    Without ``centers`` the candidates are the agents themselves (an agent never senses itself); with
    ``centers`` (M, d) and their radii they are those points (e.g. static obstacles).  With ``groups`` (N,) (and
    ``center_groups`` (M,) for centres) an agent senses only candidates of its own group: independent worlds
    simulated in one batch.
    """
    n = x.shape[0]
    self_search = centers is None
    pts = x if centers is None else centers
    prad = radius if center_radius is None else center_radius
    pgroups = groups if centers is None else center_groups
    if groups is None and sensing_radius is None:  # everything, without a search
        m = pts.shape[0]
        key = (n, m, self_search)
        if key not in _ALL:
            idx = np.broadcast_to(np.arange(m), (n, m))
            if self_search:
                idx = idx[:, : max(m - 1, 0)] + (idx[:, : max(m - 1, 0)] >= np.arange(n)[:, None])
            _ALL[key] = np.ascontiguousarray(idx, dtype=np.int64)
            _ALL[key].flags.writeable = False
        return _ALL[key]
    return within_reach(x, pts, prad, sensing_radius, self_search, groups, pgroups)


#: the index arrays of "sense everything" by (N, M, self): they depend on the sizes only
_ALL: dict[tuple[int, int, bool], IntArray] = {}


@njit(cache=True)
def _gather(x, radius, u_last, risk, nb, ox, orad, ou, ob):
    """The padded arrays of the others each agent senses (agents first, then obstacles); see :func:`gather`."""
    n, d = x.shape
    kn, ko = nb.shape[1], ob.shape[1]
    k = kn + ko
    other_x = np.empty((n, k, d))
    other_radius = np.ones((n, k))
    other_u = np.zeros((n, k, d))
    other_risk = np.full((n, k), np.nan)
    other_static = np.zeros((n, k), dtype=np.bool_)
    mask = np.zeros((n, k), dtype=np.bool_)
    for i in range(n):
        for s in range(kn):
            j = nb[i, s]
            present = j >= 0
            jj = j if present else 0  # padding repeats entry 0, masked out
            for a in range(d):
                other_x[i, s, a] = x[jj, a]
            if present:
                other_radius[i, s] = radius[j]
                for a in range(d):
                    other_u[i, s, a] = u_last[j, a]
                other_risk[i, s] = risk[j]
                mask[i, s] = True
        for s in range(ko):
            j = ob[i, s]
            present = j >= 0
            jj = j if present else 0
            for a in range(d):
                other_x[i, kn + s, a] = ox[jj, a]
            if present:
                other_radius[i, kn + s] = orad[j]
                for a in range(d):
                    other_u[i, kn + s, a] = ou[j, a]
                other_static[i, kn + s] = True
                mask[i, kn + s] = True
    return other_x, other_radius, other_u, other_risk, other_static, mask


def sensed(x: Array, radius: Array, sensing_radius: float | None, obstacle_x: Array | None = None,
           obstacle_radius: Array | None = None, groups: IntArray | None = None,
           obstacle_groups: IntArray | None = None) -> tuple[IntArray, IntArray]:
    """Which agents (N, K) and which obstacles (N, M') each agent senses: indices ascending, padded with −1.

    ``groups`` / ``obstacle_groups``: see :func:`neighbor_indices`."""
    n, d = x.shape
    ox = np.zeros((0, d)) if obstacle_x is None else obstacle_x
    orad = np.zeros(0) if obstacle_radius is None else obstacle_radius
    return (neighbor_indices(x, radius, sensing_radius, groups=groups),
            neighbor_indices(x, radius, sensing_radius, ox, orad, groups, obstacle_groups))


def gather(x: Array, goal: Array, radius: Array, Q: Array, u_last: Array, agents: IntArray, obstacles: IntArray,
           obstacle_x: Array | None = None, obstacle_radius: Array | None = None, risk: Array | None = None,
           obstacle_u: Array | None = None, waiting: Array | None = None) -> ObservationBatch:
    """The observations of N agents that sense the ``agents`` and ``obstacles`` indices of :func:`sensed`
    (``obstacle_u``: the obstacles' velocities (M, d), zero if None; ``risk``, ``waiting``: what each agent
    broadcasts (N,), or None)."""
    n, d = x.shape
    empty = obstacle_x is None or len(obstacle_x) == 0
    ox = np.zeros((1, d)) if empty else obstacle_x
    orad = np.ones(1) if obstacle_radius is None or len(obstacle_radius) == 0 else obstacle_radius
    ou = np.zeros_like(ox) if empty or obstacle_u is None else obstacle_u
    risk_arr = np.full(n, np.nan) if risk is None else np.ascontiguousarray(risk, dtype=float)
    c_ = np.ascontiguousarray
    others = _gather(c_(x), c_(radius, dtype=float), c_(u_last), risk_arr, c_(agents, dtype=np.int64), c_(ox),
                     c_(orad, dtype=float), c_(ou, dtype=float), c_(obstacles, dtype=np.int64))
    obs = ObservationBatch(x, goal, radius, Q, u_last, *others)
    if waiting is not None:
        received_waiting(obs, agents, waiting)
    return obs


def received_waiting(obs: ObservationBatch, agents: IntArray, waiting: Array) -> ObservationBatch:
    """``obs`` (in place) with each sensed neighbour's broadcast ``waiting`` (N,) in ``other_waiting``; ``agents``
    the neighbour indices of :func:`sensed`."""
    obs.other_waiting = np.zeros(obs.mask.shape)
    obs.other_waiting[:, :agents.shape[1]] = np.where(agents >= 0, np.asarray(waiting)[np.maximum(agents, 0)], 0.0)
    return obs


def pressed_neighbours(obs: ObservationBatch, agents: IntArray, pressed: NDArray[np.bool_],
                       u_applied: Array) -> ObservationBatch:
    """``obs`` with every neighbour that broadcast "pressed" (its last command was a fallback: its QP had no
    solution, it could not keep its half of the pair's barrier) sensed as a moving obstacle — full
    responsibility (W = 1) with its last applied velocity ``u_applied`` (N, d) in the barrier row.

    The decentralized split W = ½ assumes both agents of a pair keep their half; an agent squeezed between an
    obstacle or a non-cooperative robot and its neighbours cannot, and its least-violation command pushes into
    them.  Its neighbours then take the whole pair's barrier: they make room at the speed it approaches.
    """
    if not pressed.any():
        return obs
    kn = agents.shape[1]
    slot = (agents >= 0) & pressed[np.maximum(agents, 0)]
    if not slot.any():
        return obs
    other_u, static = obs.other_u.copy(), obs.other_static.copy()
    other_u[:, :kn][slot] = u_applied[agents[slot]]
    static[:, :kn][slot] = True
    return dataclasses.replace(obs, other_u=other_u, other_static=static)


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
    waiting: Array | None = None,
) -> ObservationBatch:
    """Every agent's observation of the world (agent axis first).

    Args:
        x, goal: (N, d) positions and goals.  radius: (N,).  Q: (N, d, d).  u_last: (N, d) last velocities.
        obstacle_x, obstacle_radius: static obstacles (M, d), (M,).
        sensing_radius: r_s, or None to sense everything.
        risk: (N,) the risks the agents broadcast (for ``responsibility="risk"``), or None.
        waiting: (N,) what the agents broadcast as ``waiting`` (:meth:`Controller.waiting`), or None (zero).
    """
    nb, ob = sensed(x, radius, sensing_radius, obstacle_x, obstacle_radius)
    return gather(x, goal, radius, Q, u_last, nb, ob, obstacle_x, obstacle_radius, risk, waiting=waiting)
