"""Giving way in the default formulation: the ``waiting`` signal every agent broadcasts, and the order of the yield
rule (docs/formulation.md, rows *give way* and *yield*; the roundabout kernel composes them).

    gate_i(κ) = 1 − exp(−‖x_i − g_i‖²/(κ r_i)²)                   (0 at the goal, → 1 away from it; κ_g for ζ)
    waiting_i = exp(−(max(ū_iᵀe_i, 0)/(ν γ ρ_i))²) · gate_i(κ_w)   (no progress towards the goal, away from it)
    ρ_i = max(r_i, κ_p min(‖x_i − g_i‖, 2 u_max/γ))   in the open,   ρ_i = r_i   where confined
    π(x) = cᵀx                                                     (the common order of the yield rule)

The waiting signal reads the agent's progress against its pace: in the open against a fraction 2νκ_p of the
nominal speed (γ/2)‖x_i − g_i‖ (capped at u_max) — an agent squeezing between parked neighbours at the stall speed
waits, and they make room, instead of the squeeze settling at the stall speed νγr_i (docs/liveness.md, *the creep
at the stall speed*); where it is confined (a sensed obstacle at rest within CONFINED radii: module ``sense``) and
in the yield's own factor, against the stall speed νγr_i — queues at a gap advance one agent at a time, and an
agent backs away only when it is frozen.

Shapes: agent axis first (x (N, d)), lengths in the scenario's unit, velocities in length/s.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .. import _numba_cache  # noqa: F401 - before any compiled function: the cache's locators

__all__ = ["PRIORITY", "YIELD", "ROOM"]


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
def _stall(speed, scale, gate, gamma, stall_speed):
    """exp(−(v/(ν γ ℓ))²) · gate_i: s_i with v = ‖ū_i‖, ℓ = r_i (stalled away from the goal), waiting_i with v the
    speed towards the goal, ℓ = ρ_i (no progress away from it)."""
    return np.exp(-(speed / (stall_speed * gamma * scale)) ** 2) * gate


@njit(cache=True, inline="always")
def _pace(x, goal, ri, kappa_p, u_max, gamma):
    """ρ_i = max(r_i, κ_p min(‖x_i − g_i‖, 2 u_max/γ)) [length] of an agent in the open (u_max ≤ 0: unbounded)."""
    dist2 = 0.0
    for a in range(x.shape[0]):
        dist2 += (x[a] - goal[a]) ** 2
    reach = np.sqrt(dist2) if u_max <= 0.0 else min(np.sqrt(dist2), 2.0 * u_max / gamma)
    return max(ri, kappa_p * reach)


@njit(cache=True, inline="always")
def _waits(x, goal, u, ri, pace, gamma, wait_gate, stall_speed):
    """waiting_i of one agent at x (d,) with its goal (d,), broadcast velocity ū (d,), radius r_i and pace ρ_i
    (module docstring; ρ_i = r_i: progress read against the stall speed)."""
    dist2, toward = 0.0, 0.0
    for a in range(x.shape[0]):
        dist2 += (x[a] - goal[a]) ** 2
        toward += u[a] * (goal[a] - x[a])
    progress = max(toward, 0.0) / np.sqrt(dist2) if dist2 > 0.0 else 0.0  # max(ūᵀe, 0)
    return _stall(progress, pace, _gate(dist2, ri, wait_gate), gamma, stall_speed)
