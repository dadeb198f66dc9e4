"""Giving way in the default formulation: the ``waiting`` signal every agent broadcasts, and the order of the yield
rule (docs/formulation.md, rows *give way* and *yield*; the roundabout kernel composes them).

    gate_i(κ) = 1 − exp(−‖x_i − g_i‖²/(κ r_i)²)                   (0 at the goal, → 1 away from it; κ_g for ζ)
    waiting_i = exp(−(max(ū_iᵀe_i, 0)/(ν γ r_i))²) · gate_i(κ_w)   (no progress towards the goal, away from it)
    π(x) = cᵀx                                                     (the common order of the yield rule)

Shapes: agent axis first (x (N, d)), lengths in the scenario's unit, velocities in length/s.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from numba import njit

from .. import _numba_cache  # noqa: F401 - before any compiled function: the cache's locators
from .base import Array

if TYPE_CHECKING:
    from ..params import Params

__all__ = ["waiting", "PRIORITY", "YIELD", "ROOM"]


@njit(cache=True, inline="always")
def _priority(x):
    """π(x) = cᵀx, the common order of the yield rule (c: PRIORITY, by dimension)."""
    s = 0.0
    for a in range(x.shape[0]):
        s += PRIORITY[x.shape[0] - 2, a] * x[a]
    return s


#: the unit vector c of the common order π(x) = cᵀx (row 0: 2D, row 1: 3D) — any fixed direction serves, one not
#: along an axis keeps axis-aligned corridors from ties
PRIORITY = np.array([[0.6, 0.8, 0.0], [0.48, 0.64, 0.6]])
#: sharpness of the yield rule: Y = (waiting_i · max_{j ahead} w_ij waiting_j)^YIELD — only a frozen pair in
#: contact yields fully
YIELD = 4.0
#: how far [radii] an agent at its goal moves the goal it steers to, away from waiting neighbours (make room),
#: and how far behind itself a yielding agent steers (yield) — one diameter of an equal neighbour; 1.5 before
#: (chosen on the screening instances 201–235: docs/formulation.md, *Defaults and tuning rule*)
ROOM = 2.0


@njit(cache=True, inline="always")
def _gate(dist2, ri, kappa):
    """gate_i(κ) = 1 − exp(−‖x_i − g_i‖² / (κ r_i)²): 0 at the goal, → 1 away from it (κ_g or κ_w)."""
    return 1.0 - np.exp(-dist2 / (kappa * ri) ** 2)


@njit(cache=True, inline="always")
def _stall(speed, ri, gate, gamma, stall_speed):
    """exp(−(v/(ν γ r_i))²) · gate_i: s_i with v = ‖ū_i‖ (stalled away from the goal), waiting_i with v the speed
    towards the goal (no progress away from it)."""
    return np.exp(-(speed / (stall_speed * gamma * ri)) ** 2) * gate


@njit(cache=True, inline="always")
def _waits(x, goal, u, ri, gamma, wait_gate, stall_speed):
    """waiting_i of one agent at x (d,) with its goal (d,) and broadcast velocity ū (d,)."""
    dist2, toward = 0.0, 0.0
    for a in range(x.shape[0]):
        dist2 += (x[a] - goal[a]) ** 2
        toward += u[a] * (goal[a] - x[a])
    progress = max(toward, 0.0) / np.sqrt(dist2) if dist2 > 0.0 else 0.0  # max(ūᵀe, 0)
    return _stall(progress, ri, _gate(dist2, ri, wait_gate), gamma, stall_speed)


@njit(cache=True)
def _waiting_all(x, goal, radius, u, gamma, wait_gate, stall_speed, out):
    for i in range(x.shape[0]):
        out[i] = _waits(x[i], goal[i], u[i], radius[i], gamma, wait_gate, stall_speed)


def waiting(p: Params, x: Array, goal: Array, radius: Array, u: Array) -> Array:
    """waiting_i (N,) ∈ [0, 1] of agents at ``x`` (N, d) with goals (N, d), radii (N,) and broadcast velocities ū
    (N, d) [length/s]: how much each makes no progress towards its goal while away from it (module docstring, give
    way)."""
    out = np.empty(x.shape[0])
    c_ = np.ascontiguousarray
    _waiting_all(c_(x, dtype=float), c_(goal, dtype=float), c_(radius, dtype=float), c_(u, dtype=float), p.gamma,
                 p.wait_gate, p.stall_speed, out)
    return out
