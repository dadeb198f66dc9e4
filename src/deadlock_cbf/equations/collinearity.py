"""Reis et al.'s deadlock measure and auxiliary CBF (Eq. 14–16) for single integrators (f = 0, g = G = I).

With a = ∇ₓV_q, b = ∇_{x_i}h_ij and the scaled projector P_v = ‖v‖² I − v vᵀ:

    D     = ½ aᵀ P_b a = ½(‖a‖²‖b‖² − (aᵀb)²)                      (Eq. 14; D = 0 exactly when a ∥ b)
    h_D   = ψ(h)(D − ε),   ψ(h) = exp(−(h/σ)²)                      (Eq. 15; ψ > 0, ψ'(0) = 0, ψ → 0 as h → ∞)
    ∇ₓh_D = ψ(h) ∇ₓD + ψ'(h)(D − ε) ∇ₓh,  ∇ₓD = H_{V_q} P_b a + H_h P_a b = 2(P_b a + P_a b)
    ∂h_D/∂ω = ψ(h) (∂a/∂ω)ᵀ P_b a                                   (Eq. 16; the paper's σ'(h) means ψ'(h))
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .. import _numba_cache  # noqa: F401 - before any compiled function: the cache's locators

__all__ = ["collinearity", "psi", "aux_gradient", "DEGENERATE_SIN2"]

#: Remark 3: a present auxiliary row with D ≤ DEGENERATE_SIN2 · ½‖a‖²‖b‖² (sin² of the angle) triggers the fallback
DEGENERATE_SIN2 = 1e-10


@njit(cache=True, inline="always")
def collinearity(a: np.ndarray, b: np.ndarray) -> tuple[float, float, float, float]:
    """(D, ‖a‖², ‖b‖², aᵀb) of Eq. 14."""
    aa = 0.0
    bb = 0.0
    ab = 0.0
    for c in range(a.shape[0]):
        aa += a[c] * a[c]
        bb += b[c] * b[c]
        ab += a[c] * b[c]
    return 0.5 * (aa * bb - ab * ab), aa, bb, ab


@njit(cache=True, inline="always")
def psi(h: float, width: float) -> tuple[float, float]:
    """ψ(h) = exp(−(h/σ)²) and ψ'(h) = −2h/σ² ψ(h) (Eq. 15)."""
    s = h / width
    value = np.exp(-s * s)
    return value, -2.0 * s / width * value


@njit(cache=True, inline="always")
def aux_gradient(a: np.ndarray, b: np.ndarray, dga: np.ndarray, aa: float, bb: float, ab: float, ps: float,
                 dps: float, gap: float, gx: np.ndarray, gw: np.ndarray) -> None:
    """∇ₓh_D (d,) into gx and ∂h_D/∂ω (k,) into gw (Eq. 16), with gap = D − ε."""
    d = a.shape[0]
    for c in range(d):
        pba = bb * a[c] - ab * b[c]
        pab = aa * b[c] - ab * a[c]
        gx[c] = ps * (2.0 * pba + 2.0 * pab) + dps * gap * b[c]
    for lc in range(gw.shape[0]):
        s = 0.0
        for c in range(d):
            s += dga[c, lc] * (bb * a[c] - ab * b[c])
        gw[lc] = ps * s
