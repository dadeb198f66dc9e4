"""Rotations for d ∈ {2, 3}, compiled: O_d(v), the angle and the turning axis, Rodrigues' formula.

O_d is defined by ω̂ v = O_d(v) ω for the basis of :func:`deadlock_cbf.rotation.so_basis` (2D: O₂(v) = S v with
S = [[0, −1], [1, 0]]; 3D: column l of O₃(v) is e_l × v); a test checks the two against each other.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .. import _numba_cache  # noqa: F401 - before any compiled function: the cache's locators

__all__ = ["o_column", "rotation_angle", "turn_axis", "axis_rotation", "VERTICAL_COS"]

#: 3D turning axis: e_z made normal to the goal direction, or e_x when |cos(goal direction, e_z)| exceeds this
VERTICAL_COS = 0.95


@njit(cache=True, inline="always")
def o_column(v: np.ndarray, lc: int, out: np.ndarray) -> None:
    """out (d,) = column ``lc`` of O_d(v): the velocity of v under a unit rate about basis element lc."""
    if v.shape[0] == 2:
        out[0], out[1] = -v[1], v[0]
    elif lc == 0:  # e_x × v
        out[0], out[1], out[2] = 0.0, -v[2], v[1]
    elif lc == 1:
        out[0], out[1], out[2] = v[2], 0.0, -v[0]
    else:
        out[0], out[1], out[2] = -v[1], v[0], 0.0


@njit(cache=True, inline="always")
def rotation_angle(Q: np.ndarray) -> float:
    """The angle of a rotation Q (d, d): signed atan2 in 2D, in [0, π] from the trace in 3D."""
    if Q.shape[0] == 2:
        return np.arctan2(Q[1, 0], Q[0, 0])
    tr = (Q[0, 0] + Q[1, 1] + Q[2, 2] - 1.0) / 2.0
    return np.arccos(min(max(tr, -1.0), 1.0))


@njit(cache=True, inline="always")
def turn_axis(x: np.ndarray, goal: np.ndarray, out: np.ndarray) -> None:
    """The 3D turning axis n (3,): e_z made normal to the goal direction (e_x near vertical), unit length."""
    nrm = 0.0
    for a in range(3):
        nrm += (goal[a] - x[a]) ** 2
    nrm = np.sqrt(nrm)
    h0, h1, h2 = 1.0, 0.0, 0.0
    if nrm > 1e-12:
        h0, h1, h2 = (goal[0] - x[0]) / nrm, (goal[1] - x[1]) / nrm, (goal[2] - x[2]) / nrm
    r0, r2 = (1.0, 0.0) if abs(h2) > VERTICAL_COS else (0.0, 1.0)
    dot = r0 * h0 + r2 * h2
    out[0], out[1], out[2] = r0 - dot * h0, -dot * h1, r2 - dot * h2
    nn = np.sqrt(out[0] ** 2 + out[1] ** 2 + out[2] ** 2)
    for a in range(3):
        out[a] /= nn


@njit(cache=True, inline="always")
def axis_rotation(theta: float, axis: np.ndarray, Q: np.ndarray) -> None:
    """Q (d, d) = the rotation by θ: R(θ) in 2D, exp(θ n̂) = I + sin θ K + (1 − cos θ) K² about ``axis`` in 3D."""
    sn, cs = np.sin(theta), np.cos(theta)
    if Q.shape[0] == 2:
        Q[0, 0], Q[0, 1], Q[1, 0], Q[1, 1] = cs, -sn, sn, cs
        return
    K = np.zeros((3, 3))
    K[0, 1], K[0, 2], K[1, 0], K[1, 2], K[2, 0], K[2, 1] = -axis[2], axis[1], axis[2], -axis[0], -axis[1], axis[0]
    for a in range(3):
        for b in range(3):
            k2 = 0.0
            for c in range(3):
                k2 += K[a, c] * K[c, b]
            Q[a, b] = (1.0 if a == b else 0.0) + sn * K[a, b] + (1.0 - cs) * k2
