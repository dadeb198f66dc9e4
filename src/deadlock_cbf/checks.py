"""Checks of a run before it starts: its size (the record, all-pairs sensing) and its step against the rates the
discrete-time guarantees need (α·dt ≤ 1, κ_θ·dt ≤ 1, a speed bound that keeps unsensed neighbours out of reach).
"""

from __future__ import annotations

import numpy as np

from .errors import ScenarioError
from .params import Params
from .scenarios import Scenario

__all__ = ["check_run_size", "check_step_safety", "MAX_RECORD_BYTES", "MAX_ALL_PAIRS"]


#: the largest record a simulation may allocate [bytes] (time first, agents second, every recorded array)
MAX_RECORD_BYTES = 8 * 1024**3
#: without a sensing radius every agent senses every other: refuse more sensed pairs than this
MAX_ALL_PAIRS = 2 * 10**6


def check_run_size(n: int, d: int, steps: object, sensing_radius: float | None) -> int:
    """``steps`` as a positive int, or :class:`ScenarioError` for a run that cannot be recorded or sensed."""
    if isinstance(steps, bool) or not isinstance(steps, (int, np.integer)) or steps < 1:
        raise ScenarioError(f"steps must be a positive integer. Got {steps!r}")
    per_step = n * 8 * (4 * d + d * d + d * (d - 1) // 2 + 8)
    if int(steps) * per_step > MAX_RECORD_BYTES:
        raise ScenarioError(
            f"{steps} steps of {n} agents need a {int(steps) * per_step / 1024**3:.0f} GiB record (limit "
            f"{MAX_RECORD_BYTES / 1024**3:.0f} GiB); use fewer steps or agents")
    if sensing_radius is None and n * (n - 1) > MAX_ALL_PAIRS:
        raise ScenarioError(
            f"{n} agents with no sensing radius: every agent would sense all {n - 1} others ({n * (n - 1):.2g} "
            f"pairs per step); set params sensing_radius (e.g. a few radii)")
    return int(steps)


def check_step_safety(scenario: Scenario, params: Params) -> None:
    """Refuse a step ``dt`` the discrete-time guarantees do not cover (:class:`ScenarioError` with the fix).

    * α·dt ≤ 1 (and α_r·dt ≤ 1 for agents with a robot profile): with h convex in x_i − x_j,
      h⁺ ≥ h + dt·ḣ ≥ (1 − α dt) h ≥ 0 (single integrators, and unicycles through the exact mapping, whose controlled
      point moves by exactly dt·u);
    * κ_θ·dt ≤ 1 (roundabout): the same for the CBF that keeps the rotation angle in [0, θ_cap];
    * with a sensing radius r_s, nothing an agent does not sense may reach it within one step: two agents may each
      move √d·u_max·dt, so √d·u_max·dt ≤ (r_s − r_max)/2 — which needs ``u_max``.
    """
    dt = scenario.dt
    rates = [("alpha", params.alpha)] + ([("alpha_robot", params.alpha_robot)]
                                         if params.formulation == "roundabout" and scenario.robot is not None else [])
    for name, rate in rates:
        if rate * dt > 1.0:
            raise ScenarioError(
                f"dt = {dt:g} s with {name} = {rate:g} 1/s: the discrete-time CBF guarantee needs {name}·dt <= 1; "
                f"use dt <= {1.0 / rate:.3g} s or {name} <= {1.0 / dt:.3g}")
    if params.formulation == "roundabout" and params.kappa_theta * dt > 1.0:
        raise ScenarioError(
            f"dt = {dt:g} s with kappa_theta = {params.kappa_theta:g} 1/s: the rotation-state CBF needs "
            f"kappa_theta·dt <= 1; use dt <= {1.0 / params.kappa_theta:.3g} s or kappa_theta <= {1.0 / dt:.3g}")
    rs = params.sensing_radius
    if rs is None:
        return
    r_max = float(scenario.control_radii.max())
    if rs <= r_max:
        raise ScenarioError(f"sensing_radius = {rs:g} must exceed the largest agent radius ({r_max:g})")
    v_max = (rs - r_max) / (2.0 * np.sqrt(scenario.dim) * dt)
    if params.u_max is None or params.u_max > v_max:
        got = "no u_max" if params.u_max is None else f"u_max = {params.u_max:g}"
        raise ScenarioError(
            f"sensing_radius = {rs:g} with dt = {dt:g} s and {got}: an agent could reach a neighbour it does not "
            f"sense within one step; set u_max <= {v_max:.4g} (length/s per axis)")
