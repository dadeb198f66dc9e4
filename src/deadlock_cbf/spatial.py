"""Fixed-radius neighbour search on a uniform grid of cells, compiled with numba.

Who is within reach of whom: for query points x (N, d) and discs (centres p (M, d), radii ρ (M,)), every j with
‖x_i − p_j‖ − ρ_j ≤ r_s.  The discs are binned (a counting sort) into cubic cells at least r_s + max ρ wide, so
every disc within reach of x_i lies in the 3^d cells around x_i's cell, and each query visits only those: O(N + M)
work for a bounded density, against O(N M) for all pairs.  When the discs are spread so thinly that the grid would
have far more cells than discs, the cells are widened (the result is the same, only the candidate lists grow).
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange
from numpy.typing import NDArray

from . import _numba_cache  # noqa: F401 - before any compiled function: the cache's locators
from .batched import PARALLEL_MIN, chunks

__all__ = ["within_reach"]

_NO_GROUPS = np.zeros(0, dtype=np.int64)

#: the grid gets at most this many cells per disc (then the cells are widened)
_CELLS_PER_POINT = 4
#: room for this many neighbours per row in the first pass (a second pass makes room for more)
_FIRST_GUESS = 32


@njit(cache=True)
def _bin(p: np.ndarray, cell: float, lo: np.ndarray, dims: np.ndarray
         ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Disc indices sorted by cell (ascending within a cell), each cell's start in that order, and the strides."""
    m, d = p.shape
    strides = np.empty(d, dtype=np.int64)
    s = 1
    for a in range(d - 1, -1, -1):
        strides[a] = s
        s *= dims[a]
    key = np.empty(m, dtype=np.int64)
    start = np.zeros(s + 1, dtype=np.int64)
    for j in range(m):
        k = 0
        for a in range(d):
            k += min(int((p[j, a] - lo[a]) / cell), dims[a] - 1) * strides[a]
        key[j] = k
        start[k + 1] += 1
    for c in range(s):
        start[c + 1] += start[c]
    fill = start[:-1].copy()
    order = np.empty(m, dtype=np.int64)
    for j in range(m):
        order[fill[key[j]]] = j
        fill[key[j]] += 1
    return order, start, strides


@njit(cache=True, parallel=True)
def _query(x: np.ndarray, p: np.ndarray, rad: np.ndarray, rs: float, self_search: bool, gx: np.ndarray,
           gp: np.ndarray, cell: float, lo: np.ndarray, dims: np.ndarray, order: np.ndarray, start: np.ndarray,
           strides: np.ndarray, out: np.ndarray, count: np.ndarray, chunks: int) -> None:
    """Count the discs within reach of each query point and store the first ``out.shape[1]`` of them, ascending.

    Only discs of the query's own group count (gx (N,), gp (M,); empty arrays: one group)."""
    n, d = x.shape
    cap = out.shape[1]
    grouped = gx.shape[0] > 0
    for ch in prange(chunks):
        lo_c = np.empty(d, dtype=np.int64)
        hi_c = np.empty(d, dtype=np.int64)
        cur = np.empty(d, dtype=np.int64)
        for i in range(ch * n // chunks, (ch + 1) * n // chunks):
            empty = False
            for a in range(d):
                c = int(min(max(np.floor((x[i, a] - lo[a]) / cell), -2.0), dims[a] + 1.0))
                lo_c[a] = max(c - 1, 0)
                hi_c[a] = min(c + 1, dims[a] - 1)
                if lo_c[a] > hi_c[a]:
                    empty = True
            cnt = 0
            if not empty:
                for a in range(d):
                    cur[a] = lo_c[a]
                while True:
                    k = 0
                    for a in range(d):
                        k += cur[a] * strides[a]
                    for t in range(start[k], start[k + 1]):
                        j = order[t]
                        if (self_search and j == i) or (grouped and gp[j] != gx[i]):
                            continue
                        s = 0.0
                        for a in range(d):
                            e = x[i, a] - p[j, a]
                            s += e * e
                        if np.sqrt(s) - rad[j] <= rs:
                            if cnt < cap:
                                pos = cnt  # insertion into the ascending row
                                while pos > 0 and out[i, pos - 1] > j:
                                    out[i, pos] = out[i, pos - 1]
                                    pos -= 1
                                out[i, pos] = j
                            cnt += 1
                    a = d - 1  # next cell of the 3^d block (odometer)
                    while a >= 0 and cur[a] == hi_c[a]:
                        cur[a] = lo_c[a]
                        a -= 1
                    if a < 0:
                        break
                    cur[a] += 1
            count[i] = cnt


@njit(cache=True)
def _same_group(gx: np.ndarray, gp: np.ndarray, self_search: bool) -> np.ndarray:
    """Every disc of the query's own group, ascending, padded with −1 (N, K)."""
    n, m = gx.shape[0], gp.shape[0]
    count = np.zeros(n, dtype=np.int64)
    for i in range(n):
        for j in range(m):
            if gp[j] == gx[i] and not (self_search and j == i):
                count[i] += 1
    out = np.full((n, count.max() if n else 0), -1, dtype=np.int64)
    for i in range(n):
        c = 0
        for j in range(m):
            if gp[j] == gx[i] and not (self_search and j == i):
                out[i, c] = j
                c += 1
    return out


def within_reach(x: NDArray[np.float64], p: NDArray[np.float64], rad: NDArray[np.float64], rs: float | None,
                 self_search: bool, groups: NDArray[np.int_] | None = None,
                 p_groups: NDArray[np.int_] | None = None) -> NDArray[np.int_]:
    """Indices (N, K) of the discs within reach of each query point, ascending per row, padded with −1.

    Args:
        x: query points (N, d).  p, rad: disc centres (M, d) and radii (M,).
        rs: reach r_s ≥ 0 beyond the disc, or None for every disc (of the group).
        self_search: the discs are the query points themselves (``p is x``): a point never finds itself.
        groups, p_groups: group labels (N,), (M,) of separate worlds (independent runs batched together): a
            query finds only discs of its own group.  None: one world.
    """
    n, d = x.shape
    m = p.shape[0]
    if n == 0 or m == 0:
        return np.full((n, 0), -1, dtype=np.int64)
    gx = _NO_GROUPS if groups is None else np.ascontiguousarray(groups, dtype=np.int64)
    gp = _NO_GROUPS if p_groups is None else np.ascontiguousarray(p_groups, dtype=np.int64)
    if rs is None:
        return _same_group(gx if groups is not None else np.zeros(n, np.int64),
                           gp if p_groups is not None else np.zeros(m, np.int64), self_search)
    lo = p.min(axis=0)
    extent = p.max(axis=0) - lo
    if not (np.isfinite(extent).all() and np.isfinite(x).all()):  # a NaN would index out of the grid
        raise ValueError("within_reach: positions must be finite (a NaN or infinite coordinate was given)")
    cell = max(float(rs + rad.max()), 1e-12 * (1.0 + float(extent.max())))
    while np.prod(np.floor(extent / cell) + 1.0) > _CELLS_PER_POINT * m + 64:
        cell *= 2.0
    dims = (np.floor(extent / cell) + 1).astype(np.int64)
    order, start, strides = _bin(np.ascontiguousarray(p), cell, lo, dims)
    count = np.empty(n, dtype=np.int64)
    args = (np.ascontiguousarray(x), np.ascontiguousarray(p), np.ascontiguousarray(rad, dtype=float), float(rs),
            self_search, gx, gp, cell, lo, dims, order, start, strides)
    workers = chunks(n) if n >= PARALLEL_MIN else 1
    out = np.empty((n, _FIRST_GUESS), dtype=np.int64)
    _query(*args, out, count, workers)
    k = int(count.max())
    if k > _FIRST_GUESS:  # rare: more neighbours than guessed, search again with room for all
        out = np.empty((n, k), dtype=np.int64)
        _query(*args, out, count, workers)
    out = out[:, :k].copy()
    out[np.arange(k)[None, :] >= count[:, None]] = -1
    return out
