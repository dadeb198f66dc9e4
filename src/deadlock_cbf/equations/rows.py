"""The row families and the cost of an agent's QP over z = [u (d), ω (k), δ (1)] (Eq. 7 and Eq. 20).

    min  ‖u‖² + q s (‖ω − ω_nom‖²) + pδ²  = ½ zᵀ diag(H) z + fᵀz + const     (Eq. 20; s a formulation's scale)
    (1−ζ)(∇Vᵀu + γV) + ζ(∇ₓV_qᵀu + (∂V_q/∂ω)ᵀω + γV_q) ≤ δ                  (Eq. 20a; Eq. 7 with ζ = 0)
    −∇_{x_i}h_ijᵀ u ≤ W_i α h_ij  (− ∇h_ijᵀu_j for a moving obstacle, W_i = 1)    (Eq. 20b)
    −∇ₓh_Dᵀ u − (∂h_D/∂ω)ᵀ ω ≤ β h_D                                          (Eq. 20c, ζ divided out)

A row is written as A[r] z ≤ b[r]; ``present[r]`` says whether it is in the QP (absent rows are masked, never
deleted, so all agents' QPs share one shape).  The factor ζ of Eq. 20c is divided out: ζ(ḣ_D + βh_D) ≥ 0 is the
same constraint for every ζ > 0, so the adaptive switch drops the row when ζ < ζ_min (reference.md pitfall 2).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .. import _numba_cache  # noqa: F401 - before any compiled function: the cache's locators

__all__ = ["cleared", "clf_row", "cbf_row", "aux_row", "box_rows", "limit_rows", "cost"]


@njit(cache=True, inline="always")
def cleared(qp, i):  # noqa: ANN001, ANN201 - a kernel.QPArrays record
    """Agent i's rows of ``qp`` (A (m, n), b (m,), present (m,)), zeroed and all absent."""
    A, b, present = qp.A[i], qp.b[i], qp.present[i]
    for r in range(A.shape[0]):  # explicit loops: cheaper than slice assignment on these small arrays
        b[r] = 0.0
        present[r] = False
        for c in range(A.shape[1]):
            A[r, c] = 0.0
    return A, b, present


@njit(cache=True, inline="always")
def clf_row(A: np.ndarray, x: np.ndarray, goal: np.ndarray, V: float, a: np.ndarray,
            dvq: np.ndarray, Vq: float, zeta: float, gamma: float, scale: float) -> float:
    """Eq. 20a into row A (n,), returns its bound; ``scale`` multiplies V and V_q (a formulation's units)."""
    d, k = x.shape[0], dvq.shape[0]
    for c in range(d):
        A[c] = ((1.0 - zeta) * 2.0 * (x[c] - goal[c]) + zeta * a[c]) * scale
    for lc in range(k):
        A[d + lc] = zeta * dvq[lc] * scale
    A[d + k] = -1.0
    return -gamma * ((1.0 - zeta) * V + zeta * Vq) * scale


@njit(cache=True, inline="always")
def cbf_row(A: np.ndarray, grad_h: np.ndarray, h: float, weight: float, alpha: float, rate: float) -> float:
    """Eq. 20b into row A (n,) (−∇hᵀu ≤ W α h − ∇hᵀu_j, the last term only for a moving obstacle, see
    :func:`deadlock_cbf.equations.barrier.other_rate`); returns the bound."""
    for c in range(grad_h.shape[0]):
        A[c] = -grad_h[c]
    return weight * alpha * h - rate


@njit(cache=True, inline="always")
def aux_row(A: np.ndarray, gx: np.ndarray, gw: np.ndarray, h_d: float, beta: float) -> float:
    """Eq. 20c into row A (n,) (−∇ₓh_Dᵀu − (∂h_D/∂ω)ᵀω ≤ β h_D); returns the bound."""
    d = gx.shape[0]
    for c in range(d):
        A[c] = -gx[c]
    for lc in range(gw.shape[0]):
        A[d + lc] = -gw[lc]
    return beta * h_d


@njit(cache=True, inline="always")
def box_rows(A: np.ndarray, b: np.ndarray, present: np.ndarray, r0: int, col0: int, count: int,
             upper: float, lower: float) -> int:
    """Rows z_c ≤ upper (count rows), then −z_c ≤ lower, for c = col0 … col0 + count − 1; returns the next row."""
    for c in range(count):
        A[r0 + c, col0 + c] = 1.0
        A[r0 + count + c, col0 + c] = -1.0
        b[r0 + c] = upper
        b[r0 + count + c] = lower
        present[r0 + c] = True
        present[r0 + count + c] = True
    return r0 + 2 * count


@njit(cache=True, inline="always")
def limit_rows(A: np.ndarray, b: np.ndarray, present: np.ndarray, r0: int, la: np.ndarray, lb: np.ndarray) -> None:
    """A robot profile's rows la[l]·u ≤ lb[l] (:mod:`deadlock_cbf.limits`) into rows r0 … r0 + L − 1."""
    for r in range(lb.shape[0]):
        for c in range(la.shape[1]):
            A[r0 + r, c] = la[r, c]
        for c in range(la.shape[1], A.shape[1]):
            A[r0 + r, c] = 0.0
        b[r0 + r] = lb[r]
        present[r0 + r] = True


@njit(cache=True, inline="always")
def track_clf(A0: np.ndarray, b0: float, H: np.ndarray, f: np.ndarray, nu: int) -> None:
    """Make the cost track the optimum z* of the CLF row alone: f[:nu] = −H z*, f[δ] = 0.

    z* minimises ½zᵀdiag(H)z + fᵀz subject to the CLF row A0 z ≤ b0 only (one inequality, closed form); the first
    ``nu`` variables (u, ω) then track it and the CLF row leaves the QP.
    """
    n = f.shape[0]
    viol = -b0
    den = 0.0
    for c in range(n):
        viol += A0[c] * (-f[c] / H[c])
        den += A0[c] * A0[c] / H[c]
    lam = viol / den if viol > 0.0 and den > 0.0 else 0.0
    for c in range(nu):
        z = (-f[c] - lam * A0[c]) / H[c]
        f[c] = -H[c] * z
    for c in range(nu, n):
        f[c] = 0.0


@njit(cache=True, inline="always")
def cost(H: np.ndarray, f: np.ndarray, d: int, k: int, p: float, q: float, omega_nominal: float) -> None:
    """diag(H) = 2·[1…1, q…q, p] and f = −2q ω_nom on the first rate (0 elsewhere): the cost of Eq. 20."""
    for c in range(d + k + 1):
        f[c] = 0.0
    for c in range(d):
        H[c] = 2.0
    for lc in range(k):
        H[d + lc] = 2.0 * q
    H[d + k] = 2.0 * p
    f[d] = -2.0 * q * omega_nominal
