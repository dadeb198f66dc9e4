"""ORCA (optimal reciprocal collision avoidance, the RVO2 library) as a peer, run on the library's own scenarios.

``pip install -e ".[peers]"`` installs ``pyrvo`` (RVO2's C++ core with Python bindings).  :func:`simulate_orca` runs a
2-D single-integrator :class:`~deadlock_cbf.scenarios.Scenario` with ORCA and returns a
:class:`~deadlock_cbf.trajectory.Trajectory`, so :func:`deadlock_cbf.compute_metrics` measures both the same way.

The comparison is like for like: ORCA's preferred velocity is the nominal rule of the library's CLF,
u_ref = −(γ/2)(x − g) (what the CLF-QP commands in free flight), its speed is capped at ``speed_factor``·‖u_ref‖
(1.5 by default), time horizon 2 s, obstacle time horizon 1 s, neighbour distance 8 radii, 12 neighbours, and disc
obstacles become circumscribed 12-gons (so ORCA's obstacles contain ours); ``radius_margin`` m (0 by default) gives
ORCA each agent's radius as r(1 + m) — a buffer against its overlaps, measured by ``benchmarks/orca_margin.py`` —
while the metrics keep the true radii; with ``route="geodesic"`` (the
library's default) g is the same routed goal the library's agents steer to (:mod:`deadlock_cbf.routing`).
ORCA lets discs overlap (it avoids
collisions only up to its linear-program relaxation); the metrics count it.  RVO2 computes in single precision
(positions to ≈ 1e-7 relative).
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .errors import DeadlockCBFError
from .routing import Router
from .scenarios import Scenario
from .trajectory import Trajectory

__all__ = ["simulate_orca", "available", "ORCA_DEFAULTS"]

Array = NDArray[np.float64]

#: the ORCA settings of the comparison (module docstring)
ORCA_DEFAULTS: dict[str, float] = {"gamma": 1.0, "speed_factor": 1.5, "time_horizon": 2.0, "time_horizon_obst": 1.0,
                                   "neighbor_radii": 8.0, "max_neighbors": 12, "polygon_sides": 12,
                                   "radius_margin": 0.0}


def available() -> bool:
    """Whether ``pyrvo`` is installed."""
    try:
        import pyrvo  # noqa: F401
    except ImportError:
        return False
    return True


def _polygon(centre: Array, r: float, sides: int) -> list[tuple[float, float]]:
    """A counter-clockwise regular polygon circumscribing the disc (centre, r)."""
    rv = r / np.cos(np.pi / sides)
    ang = 2.0 * np.pi * np.arange(sides) / sides
    return [(float(centre[0] + rv * np.cos(a)), float(centre[1] + rv * np.sin(a))) for a in ang]


def simulate_orca(scenario: Scenario, steps: int | None = None, route: str = "geodesic",
                  **settings: Any) -> Trajectory:
    """Run ``scenario`` (2-D single integrators) with ORCA for ``steps`` (default the scenario's); ``route``:
    "geodesic" (preferred velocities towards the routed goals) or "none"; ``settings`` override
    :data:`ORCA_DEFAULTS`."""
    try:
        import pyrvo
    except ImportError:
        raise DeadlockCBFError('ORCA needs pyrvo: pip install "deadlock-cbf[peers]"') from None
    unknown = sorted(set(settings) - set(ORCA_DEFAULTS))
    if unknown:
        raise DeadlockCBFError(f"unknown ORCA setting(s) {unknown}; known: {sorted(ORCA_DEFAULTS)}")
    if route not in ("none", "geodesic"):
        raise DeadlockCBFError(f"route must be 'none' or 'geodesic'. Got {route!r}")
    cfg = {**ORCA_DEFAULTS, **settings}
    margin = cfg["radius_margin"]
    if isinstance(margin, bool) or not isinstance(margin, (int, float)) or not 0 <= margin < np.inf:
        raise DeadlockCBFError(f"ORCA radius_margin must be a finite number >= 0 (a fraction of each radius). "
                               f"Got {margin!r}")
    if scenario.dim != 2 or scenario.dynamics != "single_integrator":
        raise DeadlockCBFError(f"{scenario.name}: ORCA runs 2-D single integrators only "
                               f"(got d={scenario.dim}, {scenario.dynamics})")
    if scenario.movers:
        raise DeadlockCBFError(f"{scenario.name}: the ORCA peer does not model movers")
    k = scenario.steps if steps is None else int(steps)
    n, dt, r = scenario.n_agents, scenario.dt, scenario.radii
    sim = pyrvo.RVOSimulator()
    sim.set_time_step(dt)
    for i in range(n):
        sim.add_agent([float(v) for v in scenario.starts[i]], float(cfg["neighbor_radii"] * r[i]),
                      int(cfg["max_neighbors"]), float(cfg["time_horizon"]), float(cfg["time_horizon_obst"]),
                      float(r[i] * (1.0 + margin)), 1.0)
    for c, rad in zip(scenario.obstacles_x, scenario.obstacles_r):
        sim.add_obstacle([list(v) for v in _polygon(c, float(rad), int(cfg["polygon_sides"]))])
    if len(scenario.obstacles_r):
        sim.process_obstacles()
    xs = np.empty((k + 1, n, 2))
    us = np.empty((k, n, 2))
    xs[0] = scenario.starts
    router = None
    if route == "geodesic" and len(scenario.obstacles_r):
        router = Router(scenario.goals, r, scenario.obstacles_x, scenario.obstacles_r, scenario.starts)
    start = time.perf_counter()
    for step in range(k):
        goals = scenario.goals if router is None else router.goals(xs[step])
        ref = -0.5 * cfg["gamma"] * (xs[step] - goals)
        speed = cfg["speed_factor"] * np.linalg.norm(ref, axis=1)
        for i in range(n):
            sim.set_agent_pref_velocity(i, [float(ref[i, 0]), float(ref[i, 1])])
            sim.set_agent_max_speed(i, float(speed[i]))
        sim.do_step()
        for i in range(n):
            p, v = sim.get_agent_position(i), sim.get_agent_velocity(i)
            xs[step + 1, i] = (p.x, p.y)
            us[step, i] = (v.x, v.y)
    wall = time.perf_counter() - start
    zeros = np.zeros((k, n))
    return Trajectory(
        scenario=scenario, method="orca",
        params={**{f"orca_{key}": value for key, value in cfg.items()}, "orca_route": route},
        t=dt * np.arange(k + 1, dtype=float), x=xs, u=us, u_broadcast=us.copy(),
        Q=np.broadcast_to(np.eye(2), (k + 1, n, 2, 2)).copy(), theta=None, omega=np.zeros((k, n, 1)),
        delta=zeros.copy(), zeta=zeros.copy(), risk=zeros.copy(), fallback=np.zeros((k, n), dtype=bool), pose=None,
        vw=None, wall_time_s=wall)
