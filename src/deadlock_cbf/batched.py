"""A batched QP kernel compiled with numba: every agent's QP of a :class:`~deadlock_cbf.qp.QPBatch` in one call.

Each QP  min ½ zᵀ diag(H) z + fᵀz  s.t.  A z ≤ b  is brought to a least-distance problem with
y = H^{1/2} z + H^{-1/2} f:

    min ½‖y‖²  s.t.  M y ≤ c,   M = A H^{-1/2},  c = b + A H^{-1} f        (rows scaled to unit norm)

and solved exactly by Lawson & Hanson's reduction of least-distance programming to non-negative least squares
(Solving Least Squares Problems, 1974, ch. 23): with E = [−Mᵀ; −cᵀ] and e = (0, …, 0, 1), the NNLS solution
u ≥ 0 of min ‖E u − e‖ gives the residual r = E u − e, y = −r₁..ₙ / rₙ₊₁ and the multipliers λ = u / (−rₙ₊₁);
‖r‖ = 0 means infeasible.  A final Newton step on the identified active set polishes y and λ to round-off.
The QPs are independent (decentralized): the batch only shares the call, split over threads with ``prange``.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange
from numpy.typing import NDArray

__all__ = ["solve_qp_batch"]

_OPT, _INFEAS, _FAIL = 0, 1, 2


@njit(cache=True, fastmath=False)
def _lstsq_cols(E: np.ndarray, cols: np.ndarray, k: int, rhs: np.ndarray, out: np.ndarray,
                Qb: np.ndarray, R: np.ndarray) -> bool:
    """Least squares min ‖E[:, cols[:k]] z − rhs‖ by modified Gram–Schmidt; z into out[:k]."""
    p = E.shape[0]
    for a in range(k):
        for r in range(p):
            Qb[r, a] = E[r, cols[a]]
    for a in range(k):
        for b in range(a):
            s = 0.0
            for r in range(p):
                s += Qb[r, b] * Qb[r, a]
            R[b, a] = s
            for r in range(p):
                Qb[r, a] -= s * Qb[r, b]
        nrm = 0.0
        for r in range(p):
            nrm += Qb[r, a] * Qb[r, a]
        nrm = np.sqrt(nrm)
        if nrm < 1e-13:
            return False
        R[a, a] = nrm
        for r in range(p):
            Qb[r, a] /= nrm
    for a in range(k - 1, -1, -1):
        s = 0.0
        for r in range(p):
            s += Qb[r, a] * rhs[r]
        for b in range(a + 1, k):
            s -= R[a, b] * out[b]
        out[a] = s / R[a, a]
    return True


@njit(cache=True, fastmath=False)
def _solve_small(G: np.ndarray, rhs: np.ndarray, k: int) -> bool:
    """Solve G[:k,:k] x = rhs[:k] in place (Gaussian elimination with partial pivoting); x into rhs."""
    for col in range(k):
        piv = col
        for r in range(col + 1, k):
            if abs(G[r, col]) > abs(G[piv, col]):
                piv = r
        if abs(G[piv, col]) < 1e-14:
            return False
        if piv != col:
            for c in range(k):
                G[col, c], G[piv, c] = G[piv, c], G[col, c]
            rhs[col], rhs[piv] = rhs[piv], rhs[col]
        for r in range(col + 1, k):
            fac = G[r, col] / G[col, col]
            for c in range(col, k):
                G[r, c] -= fac * G[col, c]
            rhs[r] -= fac * rhs[col]
    for r in range(k - 1, -1, -1):
        s = rhs[r]
        for c in range(r + 1, k):
            s -= G[r, c] * rhs[c]
        rhs[r] = s / G[r, r]
    return True


@njit(cache=True, fastmath=False)
def _one(H: np.ndarray, f: np.ndarray, A: np.ndarray, b: np.ndarray, mask: np.ndarray,
         z_out: np.ndarray, lam_out: np.ndarray) -> int:
    m, n = A.shape
    p = n + 1
    rows = np.empty(m, dtype=np.int64)
    M = np.empty((m, n))
    c = np.empty(m)
    scale = np.empty(m)
    sq = np.sqrt(H)
    cnt = 0
    any_violated = False
    for j in range(m):
        lam_out[j] = 0.0
        if not mask[j]:
            continue
        nrm = 0.0
        cj = b[j]
        for a in range(n):
            g = A[j, a] / sq[a]
            M[cnt, a] = g
            nrm += g * g
            cj += A[j, a] * f[a] / H[a]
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
        if c[cnt] < 0.0:
            any_violated = True
        cnt += 1
    y = np.zeros(n)
    lam = np.zeros(cnt)
    if any_violated:
        # NNLS on E = [−Mᵀ; −cᵀ] with unit-norm columns
        E = np.empty((p, cnt))
        cs = np.empty(cnt)
        for j in range(cnt):
            cs[j] = 1.0 / np.sqrt(1.0 + c[j] * c[j])
            for a in range(n):
                E[a, j] = -M[j, a] * cs[j]
            E[n, j] = -c[j] * cs[j]
        e = np.zeros(p)
        e[n] = 1.0
        u = np.zeros(cnt)
        passive = np.zeros(cnt, dtype=np.bool_)
        cols = np.empty(p + 1, dtype=np.int64)
        zP = np.empty(p + 1)
        Qb = np.empty((p, p + 1))
        R = np.empty((p + 1, p + 1))
        resid = -e  # r = E u − e at u = 0
        blocked = np.zeros(cnt, dtype=np.bool_)
        tol = 1e-12
        for _outer in range(3 * cnt + 10):
            t = -1
            best = 0.0
            rho = -resid[n]  # w_j = cs_j ρ (M_j y − c_j): test the violation in y-space, not w itself
            for j in range(cnt):
                if passive[j] or blocked[j]:
                    continue
                w = 0.0
                for r in range(p):
                    w -= E[r, j] * resid[r]
                viol = w / (cs[j] * rho) if rho > 1e-300 else w
                if viol > 1e-11 * (1.0 + abs(c[j])) and w > best:
                    best = w
                    t = j
            if t < 0:
                break
            passive[t] = True
            first = True
            ok = True
            for _inner in range(3 * cnt + 10):
                k = 0
                for j in range(cnt):
                    if passive[j]:
                        if k >= p:
                            ok = False
                            break
                        cols[k] = j
                        k += 1
                if not ok or not _lstsq_cols(E, cols, k, e, zP, Qb, R):
                    ok = False
                    break
                allpos = True
                for a in range(k):
                    if zP[a] <= 0.0:
                        allpos = False
                if allpos:
                    for a in range(k):
                        u[cols[a]] = zP[a]
                    break
                if first:
                    # the entering column must get a positive weight; if round-off denies it, skip it
                    tpos = True
                    for a in range(k):
                        if cols[a] == t and zP[a] <= 0.0:
                            tpos = False
                    if tpos is False:
                        passive[t] = False
                        blocked[t] = True
                        break
                first = False
                alpha = 2.0
                for a in range(k):
                    j = cols[a]
                    if zP[a] <= 0.0:
                        den = u[j] - zP[a]
                        if den > 0.0:
                            ratio = u[j] / den
                            if ratio < alpha:
                                alpha = ratio
                if alpha > 1.0:
                    alpha = 0.0
                for a in range(k):
                    j = cols[a]
                    u[j] += alpha * (zP[a] - u[j])
                    if u[j] <= tol:
                        u[j] = 0.0
                        passive[j] = False
            if not ok:
                break
            for r in range(p):
                s = -e[r]
                for j in range(cnt):
                    if passive[j]:
                        s += E[r, j] * u[j]
                resid[r] = s
            for j in range(cnt):
                blocked[j] = False
        rn = 0.0
        for r in range(p):
            rn += resid[r] * resid[r]
        if rn < 1e-20 or -resid[n] <= 1e-14:
            for a in range(n):
                z_out[a] = np.nan
            return _INFEAS
        rho = -resid[n]
        for a in range(n):
            y[a] = resid[a] / rho
        for j in range(cnt):
            lam[j] = u[j] * cs[j] / rho
        # Newton polish on the active set: M_A y = c_A, y = −M_Aᵀ λ_A
        act = np.empty(cnt, dtype=np.int64)
        na = 0
        for j in range(cnt):
            if lam[j] > 0.0:
                act[na] = j
                na += 1
        if 0 < na <= n:
            G = np.empty((na, na))
            rhs = np.empty(na)
            for a in range(na):
                rhs[a] = -c[act[a]]
                for bb in range(na):
                    s = 0.0
                    for q in range(n):
                        s += M[act[a], q] * M[act[bb], q]
                    G[a, bb] = s
            if _solve_small(G, rhs, na):
                good = True
                for a in range(na):
                    if rhs[a] < 0.0:
                        good = False
                if good:
                    for q in range(n):
                        s = 0.0
                        for a in range(na):
                            s -= M[act[a], q] * rhs[a]
                        y[q] = s
                    for a in range(na):
                        lam[act[a]] = rhs[a]
        # verify primal feasibility
        for j in range(cnt):
            s = 0.0
            for q in range(n):
                s += M[j, q] * y[q]
            if s - c[j] > 1e-7 * (1.0 + abs(c[j])):
                for a in range(n):
                    z_out[a] = np.nan
                return _FAIL
    for a in range(n):
        z_out[a] = y[a] / sq[a] - f[a] / H[a]
    for j in range(cnt):
        lam_out[rows[j]] = lam[j] * scale[j]
    return _OPT


@njit(cache=True, parallel=True)
def _batch_parallel(H: np.ndarray, f: np.ndarray, A: np.ndarray, b: np.ndarray, mask: np.ndarray,
                    z: np.ndarray, lam: np.ndarray, status: np.ndarray) -> None:
    for i in prange(A.shape[0]):
        status[i] = _one(H[i], f[i], A[i], b[i], mask[i], z[i], lam[i])


@njit(cache=True)
def _batch_serial(H: np.ndarray, f: np.ndarray, A: np.ndarray, b: np.ndarray, mask: np.ndarray,
                  z: np.ndarray, lam: np.ndarray, status: np.ndarray) -> None:
    for i in range(A.shape[0]):
        status[i] = _one(H[i], f[i], A[i], b[i], mask[i], z[i], lam[i])


#: below this many QPs the threads cost more than they save
PARALLEL_MIN = 256


@njit(cache=True)
def active_rows(A: np.ndarray, b: np.ndarray, mask: np.ndarray, z: np.ndarray, ok: np.ndarray, tol: float
                ) -> np.ndarray:
    """Present, nonzero rows that hold with equality: (b − a·z)/‖a‖ ≤ tol (1 + |b|/‖a‖), for QPs where ``ok``."""
    n_qp, m, n = A.shape
    out = np.zeros((n_qp, m), dtype=np.bool_)
    for i in range(n_qp):
        if not ok[i]:
            continue
        for j in range(m):
            if not mask[i, j]:
                continue
            nrm = 0.0
            s = 0.0
            for a in range(n):
                nrm += A[i, j, a] * A[i, j, a]
                s += A[i, j, a] * z[i, a]
            if nrm <= 0.0:
                continue
            nrm = np.sqrt(nrm)
            out[i, j] = (b[i, j] - s) / nrm <= tol * (1.0 + abs(b[i, j]) / nrm)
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
    kernel = _batch_parallel if n_qp >= PARALLEL_MIN else _batch_serial
    kernel(np.ascontiguousarray(H), np.ascontiguousarray(f), np.ascontiguousarray(A), np.ascontiguousarray(b),
           np.ascontiguousarray(mask), z, lam, status)
    return z, lam, status
