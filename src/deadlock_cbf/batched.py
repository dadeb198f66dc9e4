"""A batched QP kernel compiled with numba: every agent's QP of a :class:`~deadlock_cbf.qp.QPBatch` in one call.

Each QP  min ½ zᵀ diag(H) z + fᵀz  s.t.  A z ≤ b  is brought to a least-distance problem with
y = H^{1/2} z + H^{-1/2} f:

    min ½‖y‖²  s.t.  M y ≤ c,   M = A H^{-1/2},  c = b + A H^{-1} f        (rows scaled to unit norm)

and solved exactly by the dual active-set method of Goldfarb & Idnani (Math. Programming 27, 1983) specialised
to an identity Hessian: start at the unconstrained minimum y = 0, add the most violated row, and step along the
part of its normal orthogonal to the active normals (kept as an orthonormal basis Q and triangle R with
N_A = Q R), dropping an active row whenever its multiplier would turn negative.  Every iterate keeps y = −M_Aᵀλ_A
with λ_A ≥ 0, so the method ends at the KKT point after about as many iterations as there are active rows; a
row whose normal is a non-positive combination of the active ones proves the QP infeasible.

Each thread owns one workspace for all the QPs it solves, so the kernel allocates nothing per QP.  The QPs are
independent (decentralized): the batch only shares the call, split over threads with ``prange``.
"""

from __future__ import annotations

import numba
import numpy as np
from numba import njit, prange
from numpy.typing import NDArray

from . import _numba_cache  # noqa: F401 - before any compiled function: the cache's locators

__all__ = ["solve_qp_batch", "active_rows", "active_one", "workspace", "solve_one", "PARALLEL_MIN", "chunks"]

_OPT, _INFEAS, _FAIL = 0, 1, 2

#: violation tolerance of a unit-norm row, relative to 1 + |c_j|
_FEAS_TOL = 1e-11
#: ‖z‖² below this: the entering normal depends linearly on the active ones (unit-norm rows)
_DEP_TOL = 1e-20

#: below this many QPs the threads cost more than they save
PARALLEL_MIN = 256


def chunks(n_qp: int) -> int:
    """How many pieces to split n_qp QPs into for the threads (each piece gets one workspace)."""
    return max(1, min(n_qp, 4 * numba.get_num_threads()))


@njit(cache=True)
def workspace(m: int, n: int) -> tuple:
    """Scratch arrays for :func:`solve_one` on QPs with at most m rows and n variables (two allocations, views)."""
    f = np.empty(m * (n + 2) + n * n + (n + 1) * (n + 1) + 5 * n + 3)
    ints = np.empty(m + n + 2, dtype=np.int64)  # rows, active set (n + 1) and, last, the iteration count
    o = m * (n + 2)
    M = f[:m * n].reshape((m, n))
    c, scale = f[m * n:m * (n + 1)], f[m * (n + 1):o]
    Qb = f[o:o + n * n].reshape((n, n))
    o += n * n
    R = f[o:o + (n + 1) * (n + 1)].reshape((n + 1, n + 1))
    o += (n + 1) * (n + 1)
    lam, y, zd, w, r = f[o:o + n + 1], f[o + n + 1:o + 2 * n + 1], f[o + 2 * n + 1:o + 3 * n + 1], \
        f[o + 3 * n + 1:o + 4 * n + 2], f[o + 4 * n + 2:o + 5 * n + 3]
    return M, c, scale, ints[:m], Qb, R, lam, ints[m:], y, zd, w, r


@njit(cache=True)
def _basis(M: np.ndarray, act: np.ndarray, k: int, n: int, Qb: np.ndarray, R: np.ndarray) -> None:
    """Q R of the active normals −M[act[:k]] (columns) by modified Gram–Schmidt, reorthogonalised once."""
    for a in range(k):
        for q in range(n):
            Qb[q, a] = -M[act[a], q]
        for b in range(a):
            R[b, a] = 0.0
        for _twice in range(2):
            for b in range(a):
                s = 0.0
                for q in range(n):
                    s += Qb[q, b] * Qb[q, a]
                R[b, a] += s
                for q in range(n):
                    Qb[q, a] -= s * Qb[q, b]
        nrm = 0.0
        for q in range(n):
            nrm += Qb[q, a] * Qb[q, a]
        nrm = np.sqrt(nrm)
        R[a, a] = nrm
        for q in range(n):
            Qb[q, a] /= nrm


@njit(cache=True)
def _ldp(M: np.ndarray, c: np.ndarray, cnt: int, n: int, ws: tuple) -> tuple[int, int]:
    """min ½‖y‖² s.t. M[:cnt] y ≤ c[:cnt] (unit rows); y into ws[8], active rows / λ into ws[7] / ws[6], the
    number of iterations into the last slot of ws[7] (:func:`iterations`)."""
    Qb, R, lam, act, y, zd, w, r = ws[4], ws[5], ws[6], ws[7], ws[8], ws[9], ws[10], ws[11]
    act[act.shape[0] - 1] = 0
    for q in range(n):
        y[q] = 0.0
    k = 0
    it = 0
    max_it = 4 * (cnt + n) + 20
    while True:
        p = -1
        worst = 0.0
        for j in range(cnt):
            s = -c[j]
            for q in range(n):
                s += M[j, q] * y[q]
            if s > _FEAS_TOL * (1.0 + abs(c[j])) and s > worst:
                worst = s
                p = j
        if p < 0:
            return _OPT, k
        sp = -worst  # slack of the entering row in the ≥ form −M_p y ≥ −c_p  (negative)
        lp = 0.0
        while True:
            it += 1
            act[act.shape[0] - 1] = it
            if it > max_it:
                return _FAIL, k
            # w = Qᵀ n_p, z = n_p − Q w (twice, for orthogonality), r = R⁻¹ w
            for q in range(n):
                zd[q] = -M[p, q]
            for a in range(k):
                w[a] = 0.0
            for _twice in range(2):
                for a in range(k):
                    s = 0.0
                    for q in range(n):
                        s += Qb[q, a] * zd[q]
                    w[a] += s
                    for q in range(n):
                        zd[q] -= s * Qb[q, a]
            zz = 0.0
            for q in range(n):
                zz += zd[q] * zd[q]
            for a in range(k - 1, -1, -1):
                s = w[a]
                for b in range(a + 1, k):
                    s -= R[a, b] * r[b]
                r[a] = s / R[a, a]
            t1 = np.inf
            drop = -1
            for a in range(k):
                if r[a] > 0.0 and lam[a] / r[a] < t1:
                    t1 = lam[a] / r[a]
                    drop = a
            full = zz > _DEP_TOL
            t2 = -sp / zz if full else np.inf
            t = min(t1, t2)
            if t == np.inf:
                return _INFEAS, k
            if full:
                for q in range(n):
                    y[q] += t * zd[q]
                sp += t * zz
            for a in range(k):
                lam[a] -= t * r[a]
            lp += t
            if full and t2 <= t1:  # full step: the entering row becomes active
                nrm = np.sqrt(zz)
                for a in range(k):
                    R[a, k] = w[a]
                R[k, k] = nrm
                for q in range(n):
                    Qb[q, k] = zd[q] / nrm
                act[k] = p
                lam[k] = lp
                k += 1
                break
            # partial step: the row `drop` leaves the active set
            for a in range(drop, k - 1):
                act[a] = act[a + 1]
                lam[a] = lam[a + 1]
            k -= 1
            _basis(M, act, k, n, Qb, R)


@njit(cache=True)
def solve_one(H: np.ndarray, f: np.ndarray, A: np.ndarray, b: np.ndarray, mask: np.ndarray,
              z_out: np.ndarray, lam_out: np.ndarray, ws: tuple) -> int:
    """One QP: z into z_out (n,), multipliers of the original rows into lam_out (m,); returns the status."""
    m, n = A.shape
    M, c, scale, rows, isq, fh = ws[0], ws[1], ws[2], ws[3], ws[10], ws[11]
    for a in range(n):  # ws[10], ws[11] are free until the solve starts
        isq[a] = 1.0 / np.sqrt(H[a])
        fh[a] = f[a] / H[a]
    cnt = 0
    for j in range(m):
        lam_out[j] = 0.0
        if not mask[j]:
            continue
        nrm = 0.0
        cj = b[j]
        for a in range(n):
            g = A[j, a] * isq[a]
            M[cnt, a] = g
            nrm += g * g
            cj += A[j, a] * fh[a]
        nrm = np.sqrt(nrm)
        if nrm <= 1e-300:
            if cj < 0.0:
                for a in range(n):
                    z_out[a] = np.nan
                return _INFEAS
            continue
        for a in range(n):
            M[cnt, a] /= nrm
        c[cnt] = cj / nrm
        scale[cnt] = 1.0 / nrm
        rows[cnt] = j
        cnt += 1
    status, k = _ldp(M, c, cnt, n, ws)
    if status != _OPT:
        for a in range(n):
            z_out[a] = np.nan
        return status
    lam, act, y = ws[6], ws[7], ws[8]
    for j in range(cnt):  # primal feasibility, as a guard against round-off
        s = 0.0
        for q in range(n):
            s += M[j, q] * y[q]
        if s - c[j] > 1e-7 * (1.0 + abs(c[j])):
            for a in range(n):
                z_out[a] = np.nan
            return _FAIL
    for a in range(n):
        z_out[a] = y[a] / np.sqrt(H[a]) - f[a] / H[a]
    for a in range(k):
        lam_out[rows[act[a]]] = max(lam[a], 0.0) * scale[act[a]]
    return _OPT


@njit(cache=True, parallel=True)
def _batch_parallel(H: np.ndarray, f: np.ndarray, A: np.ndarray, b: np.ndarray, mask: np.ndarray,
                    z: np.ndarray, lam: np.ndarray, status: np.ndarray, chunks: int) -> None:
    n_qp, m, n = A.shape
    for ch in prange(chunks):
        ws = workspace(m, n)
        for i in range(ch * n_qp // chunks, (ch + 1) * n_qp // chunks):
            status[i] = solve_one(H[i], f[i], A[i], b[i], mask[i], z[i], lam[i], ws)


@njit(cache=True)
def _batch_serial(H: np.ndarray, f: np.ndarray, A: np.ndarray, b: np.ndarray, mask: np.ndarray,
                  z: np.ndarray, lam: np.ndarray, status: np.ndarray) -> None:
    ws = workspace(A.shape[1], A.shape[2])
    for i in range(A.shape[0]):
        status[i] = solve_one(H[i], f[i], A[i], b[i], mask[i], z[i], lam[i], ws)


@njit(cache=True)
def active_one(A: np.ndarray, b: np.ndarray, mask: np.ndarray, z: np.ndarray, tol: float, out: np.ndarray) -> None:
    """Present, nonzero rows of one QP that hold with equality: (b − a·z)/‖a‖ ≤ tol (1 + |b|/‖a‖), into out (m,)."""
    m, n = A.shape
    for j in range(m):
        out[j] = False
        if not mask[j]:
            continue
        nrm = 0.0
        s = 0.0
        for a in range(n):
            nrm += A[j, a] * A[j, a]
            s += A[j, a] * z[a]
        if nrm <= 0.0:
            continue
        nrm = np.sqrt(nrm)
        out[j] = (b[j] - s) / nrm <= tol * (1.0 + abs(b[j]) / nrm)


@njit(cache=True)
def active_rows(A: np.ndarray, b: np.ndarray, mask: np.ndarray, z: np.ndarray, ok: np.ndarray, tol: float
                ) -> np.ndarray:
    """:func:`active_one` for every QP where ``ok`` (N, m); no row is active where not ``ok``."""
    out = np.zeros(mask.shape, dtype=np.bool_)
    for i in range(A.shape[0]):
        if ok[i]:
            active_one(A[i], b[i], mask[i], z[i], tol, out[i])
    return out


def solve_qp_batch(
    H: NDArray[np.float64], f: NDArray[np.float64], A: NDArray[np.float64], b: NDArray[np.float64],
    mask: NDArray[np.bool_],
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.int_]]:
    """Solve N QPs at once: H, f (N, n); A (N, m, n); b, mask (N, m).  Returns z (N, n), λ (N, m), status (N,)."""
    n_qp, m, n = A.shape
    z = np.empty((n_qp, n))
    lam = np.empty((n_qp, m))
    status = np.empty(n_qp, dtype=np.int64)
    args = (np.ascontiguousarray(H), np.ascontiguousarray(f), np.ascontiguousarray(A), np.ascontiguousarray(b),
            np.ascontiguousarray(mask), z, lam, status)
    if n_qp >= PARALLEL_MIN:
        _batch_parallel(*args, chunks(n_qp))
    else:
        _batch_serial(*args)
    return z, lam, status


@njit(cache=True)
def iterations(H: np.ndarray, f: np.ndarray, A: np.ndarray, b: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """The active-set iterations each of N QPs takes (N,) — solved again, for the bench's statistics."""
    n_qp, m, n = A.shape
    ws = workspace(m, n)
    z, lam = np.empty(n), np.empty(m)
    out = np.empty(n_qp, dtype=np.int64)
    for i in range(n_qp):
        solve_one(H[i], f[i], A[i], b[i], mask[i], z, lam, ws)
        out[i] = ws[7][ws[7].shape[0] - 1]
    return out
