"""From QP solutions to commands, with the fallback of Remark 3, compiled (one agent or a batch).

Where an agent's QP has no solution (infeasible, or a numerical failure no backend recovered) or the Remark 3
pre-check found D ≈ 0 on a present auxiliary row, the agent applies the fallback u = 0, ω = ω_c (about the last
axis in 2D, about z in 3D; ω = 0 for ``clf-cbf``, which has no rotation) and reports δ = NaN.  A scalar rotation
rate about a per-agent axis (the roundabout formulation in 3D) becomes the vector rate · axis.
"""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["commands_from"]

_OPT = 0


@njit(cache=True)
def finish_one(z: np.ndarray, status: int, degenerate: bool, axis: np.ndarray, use_axis: bool, rotates: bool,
               omega_c: float, u: np.ndarray, omega: np.ndarray) -> tuple[float, bool]:
    """One agent: u (d,) and ω (k,) into the outputs; returns (δ, fallback).  z = [u, ω, δ]."""
    d, k = u.shape[0], omega.shape[0]
    fallback = status != _OPT or degenerate
    for a in range(d):
        u[a] = 0.0 if fallback else z[a]
    for a in range(k):
        omega[a] = 0.0 if (fallback or not rotates) else z[d + a]
    if fallback and rotates:
        omega[k - 1 if d == 2 else 2] = omega_c
    if use_axis:
        rate = (omega_c if rotates else 0.0) if fallback else omega[0]
        for a in range(k):
            omega[a] = rate * axis[a]
    return (np.nan if fallback else z[z.shape[0] - 1]), fallback


@njit(cache=True)
def commands_from(z: np.ndarray, status: np.ndarray, degenerate: np.ndarray, axis: np.ndarray, use_axis: bool,
                  rotates: bool, omega_c: float, d: int, k: int
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """N agents: (u (N, d), ω (N, k), δ (N,), fallback (N,)) from solutions z (N, d + k + 1)."""
    n = z.shape[0]
    u, omega = np.empty((n, d)), np.empty((n, k))
    delta, fallback = np.empty(n), np.empty(n, dtype=np.bool_)
    for i in range(n):
        delta[i], fallback[i] = finish_one(z[i], status[i], degenerate[i], axis[i], use_axis, rotates, omega_c,
                                           u[i], omega[i])
    return u, omega, delta, fallback
