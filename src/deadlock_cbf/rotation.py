"""Rotations of SO(d) and their Lie algebra so(d), batched over a leading agent axis.

The rotation state of each agent evolves as Q̇ = Q ω̂ (Section IV-B) with ω ∈ ℝ^k, k = d(d−1)/2.
The operator O_d is defined by ω̂ v = O_d(v) ω.  In 2D, ω̂ = ω S with S = [[0, −1], [1, 0]] and O₂(v) = S v;
in 3D, ω̂ is the cross-product matrix [ω]× and O₃(v) = −[v]×.  For d > 3 the basis of so(d) is E_ab
(a < b) with (E_ab)_ba = 1, (E_ab)_ab = −1.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
from numpy.typing import NDArray

__all__ = [
    "n_rot",
    "so_basis",
    "hat",
    "o_operator",
    "rot2",
    "initial_rotation",
    "integrate_rotation",
]

Array = NDArray[np.float64]


def n_rot(d: int) -> int:
    """Dimension k = d(d−1)/2 of the rotation rate ω for a d-dimensional state."""
    return d * (d - 1) // 2


@lru_cache(maxsize=8)
def so_basis(d: int) -> Array:
    """Basis (k, d, d) of so(d) such that ω̂ = Σ_l ω_l E_l (3D: ω̂ v = ω × v)."""
    if d == 3:
        e = np.zeros((3, 3, 3))
        e[0, 2, 1], e[0, 1, 2] = 1.0, -1.0
        e[1, 0, 2], e[1, 2, 0] = 1.0, -1.0
        e[2, 1, 0], e[2, 0, 1] = 1.0, -1.0
        return e
    pairs = [(a, b) for a in range(d) for b in range(a + 1, d)]
    e = np.zeros((len(pairs), d, d))
    for idx, (a, b) in enumerate(pairs):
        e[idx, b, a], e[idx, a, b] = 1.0, -1.0
    e.setflags(write=False)
    return e


def hat(omega: Array, d: int) -> Array:
    """Skew-symmetric matrices ω̂: (..., k) -> (..., d, d)."""
    return np.einsum("...l,lij->...ij", omega, so_basis(d))


def o_operator(v: Array) -> Array:
    """O_d(v): (..., d) -> (..., d, k), defined by ω̂ v = O_d(v) ω."""
    d = v.shape[-1]
    if d == 2:
        out = np.empty(v.shape + (1,))
        out[..., 0, 0] = -v[..., 1]
        out[..., 1, 0] = v[..., 0]
        return out
    return np.einsum("lij,...j->...il", so_basis(d), v)


def rot2(theta: Array | float) -> Array:
    """Planar rotation matrices R(θ): (...) -> (..., 2, 2)."""
    th = np.asarray(theta, dtype=float)
    c, s = np.cos(th), np.sin(th)
    out = np.empty(th.shape + (2, 2))
    out[..., 0, 0], out[..., 0, 1] = c, -s
    out[..., 1, 0], out[..., 1, 1] = s, c
    return out


def initial_rotation(theta0: float, d: int, n: int) -> Array:
    """Initial rotations (n, d, d): R(θ₀) in 2D, about the z axis (first two axes) in higher dimensions."""
    q = np.broadcast_to(np.eye(d), (n, d, d)).copy()
    q[:, :2, :2] = rot2(theta0)
    return q


def integrate_rotation(Q: Array, omega: Array, dt: float) -> Array:
    """Exact integration of Q̇ = Q ω̂ over one step with constant ω: Q⁺ = Q exp(dt ω̂).

    Args:
        Q: rotations (N, d, d).
        omega: rotation rates (N, k) in [rad/s].
        dt: step in [s].
    """
    d = Q.shape[-1]
    if d == 2:
        return Q @ rot2(dt * omega[:, 0])
    if d == 3:
        phi = dt * omega
        angle = np.linalg.norm(phi, axis=-1)
        k = hat(phi, 3)
        small = angle < 1e-8
        safe = np.where(small, 1.0, angle)
        a = np.where(small, 1.0 - angle**2 / 6.0, np.sin(safe) / safe)
        b = np.where(small, 0.5 - angle**2 / 24.0, (1.0 - np.cos(safe)) / safe**2)
        step = np.eye(3) + a[:, None, None] * k + b[:, None, None] * (k @ k)
        return Q @ step
    from scipy.linalg import expm  # late: only d > 3 needs it, and scipy.linalg costs 0.1 s to import

    return Q @ np.stack([expm(m) for m in hat(dt * omega, d)])
