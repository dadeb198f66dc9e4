"""Unicycles (Section V-C) through the near-identity diffeomorphism: the controlled point l ahead of the body, the
single-integrator command's (v, ω_r), and the exact integration of the unicycle along its arc.

Shapes: poses (N, 3) = (p_x, p_y, φ) [length, length, rad], commands u (N, 2) [length/s], (v, ω_r) (N, 2).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

__all__ = ["controlled_points", "unicycle_commands", "unicycle_step"]

Array = NDArray[np.float64]


def controlled_points(pose: Array, l_: float) -> Array:
    """The controlled points (..., 2) of unicycle poses (..., 3) = (p_x, p_y, φ): l ahead of the body centre."""
    return pose[..., :2] + l_ * np.stack([np.cos(pose[..., 2]), np.sin(pose[..., 2])], axis=-1)


def unicycle_commands(pose: Array, u: Array, l_: float, dt: float | None = None) -> Array:
    """(v, ω_r) (N, 2) for single-integrator commands u (N, 2) of the controlled point l ahead of the body.

    With ``dt=None``: the paper's near-identity diffeomorphism (Eq. 21), exact in continuous time,
    (v, ω_r) = [[cos φ, sin φ], [−sin φ / l, cos φ / l]] u.
    With a step ``dt`` [s]: its exact discrete-time counterpart for commands held over dt — with w = R(φ)ᵀu,
    θ = 2 atan2(w₂, 2l/dt + w₁), ω_r = θ/dt, v = (θ/2)/sin(θ/2) · (cos(θ/2) w₁ + sin(θ/2) w₂) — under which the
    controlled point moves exactly by dt·u, so the single-integrator CBF guarantees carry over unchanged.
    Both agree to first order in dt.
    """
    c, s = np.cos(pose[:, 2]), np.sin(pose[:, 2])
    w1, w2 = c * u[:, 0] + s * u[:, 1], -s * u[:, 0] + c * u[:, 1]
    if dt is None:
        return np.stack([w1, w2 / l_], axis=1)
    theta = 2.0 * np.arctan2(w2, 2.0 * l_ / dt + w1)
    half = 0.5 * theta
    sinc = np.where(np.abs(half) < 1e-12, 1.0, half / np.where(np.abs(half) < 1e-12, 1.0, np.sin(half)))
    return np.stack([sinc * (np.cos(half) * w1 + np.sin(half) * w2), theta / dt], axis=1)


def unicycle_step(pose: Array, vw: Array, dt: float) -> Array:
    """Exact integration of the unicycle for (v, ω_r) held over dt."""
    v, w = vw[:, 0], vw[:, 1]
    half = 0.5 * w * dt
    sinc = np.sinc(half / np.pi)  # sin(half)/half, stable at 0
    mid = pose[:, 2] + half
    phi1 = pose[:, 2] + w * dt
    dx = v * dt * sinc * np.cos(mid)
    dy = v * dt * sinc * np.sin(mid)
    return np.stack([pose[:, 0] + dx, pose[:, 1] + dy, phi1], axis=1)
