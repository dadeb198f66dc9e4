"""Shared helpers for the test suite."""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pytest
from hypothesis import settings

settings.register_profile("ci", max_examples=40, deadline=None, derandomize=True)
settings.register_profile("dev", max_examples=25, deadline=None)
settings.load_profile("ci" if os.environ.get("CI") else "dev")

SHARED = Path(__file__).resolve().parents[1].parent / "shared"
VECTORS = SHARED / "vectors" / "paper_preset_2d.json"


@pytest.fixture(scope="session")
def vectors() -> dict:
    if not VECTORS.exists():
        pytest.skip(f"test vectors not found at {VECTORS}")
    return json.loads(VECTORS.read_text())


def random_world(rng: np.random.Generator, n: int, d: int, near: bool = True):
    """Non-overlapping agents (radius 2) with random goals, rotations and last velocities."""
    from deadlock_cbf.rotation import initial_rotation, integrate_rotation

    pts: list[np.ndarray] = []
    half = 7.0 if near else 30.0
    for attempt in range(100_000):
        if len(pts) == n:
            break
        if attempt and attempt % 2000 == 0:
            half *= 1.2  # crowded: widen the box rather than loop forever
        p = rng.uniform(-half, half, d)
        if all(np.linalg.norm(p - q) > 4.05 for q in pts):
            pts.append(p)
    x = np.array(pts)
    goal = rng.uniform(-12, 12, (n, d))
    k = d * (d - 1) // 2
    Q = integrate_rotation(initial_rotation(0.0, d, n), rng.uniform(-3, 3, (n, k)), 1.0)
    u_last = rng.normal(0, 3, (n, d))
    return x, goal, np.full(n, 2.0), Q, u_last


def random_params(rng: np.random.Generator, formulation: str, **fixed):
    """Parameters with random, all-distinct values (γ ≠ α ≠ β, …), so that a mis-wired parameter fails a test."""
    from deadlock_cbf import Params, preset

    ch = dict(gamma=rng.uniform(0.6, 1.6), alpha=rng.uniform(1.7, 2.9), p=rng.uniform(1.1, 5.0),
              q=rng.uniform(5.5, 12.0), steepness=rng.uniform(0.3, 0.9) if formulation == "paper" else
              rng.uniform(3.0, 6.0), margin=rng.uniform(0.01, 0.15))
    if formulation == "paper":
        ch.update(omega_c=rng.uniform(0.05, 0.3), beta=rng.uniform(3.1, 4.5), epsilon=rng.uniform(0.01, 0.5),
                  psi_width=rng.uniform(20, 60),
                  phi=rng.uniform(1500, 2500), c=rng.uniform(1900, 2100), zeta_min=rng.uniform(1e-4, 1e-2),
                  psi_min=rng.uniform(1e-14, 1e-10), theta0=rng.uniform(0.5, 2.0))
        base = preset("paper")
    else:
        ch.update(c=rng.uniform(-2, -0.2), theta_max=rng.uniform(1.0, 1.7), omega_max=rng.uniform(1.2, 3),
                  k_theta=rng.uniform(3.5, 6), kappa_theta=rng.uniform(6.5, 15), goal_gate=rng.uniform(1, 3),
                  wait_gate=rng.uniform(1.1, 2.9), activation_range=rng.uniform(2, 4),
                  speed_factor=rng.uniform(0.8, 1.5), escape_angle=rng.uniform(2.0, 3.0),
                  stall_speed=rng.uniform(0.05, 0.2), risk_tau=rng.uniform(0.2, 0.9), alpha_robot=rng.uniform(0.3, 0.9),
                  wait_pace=rng.uniform(0.6, 2.4), detour_after=rng.uniform(4.0, 16.0))
        ch.update(theta_queue=ch["theta_max"] * rng.uniform(0.5, 0.9))
        base = preset("roundabout")
    ch.update(fixed)
    return Params.from_mapping(ch, base=base)


def observed(x, goal, radius, u, obstacle_x=None, obstacle_radius=None, obstacle_u=None):
    """The observations of agents at ``x`` (N, d) with goals, radii (N,) and broadcast velocities ``u`` (N, d),
    each sensing every other agent and every obstacle given (no broadcasts)."""
    from deadlock_cbf.sensing import gather, sensed

    x = np.asarray(x, dtype=float)
    Q = np.stack([np.eye(x.shape[1])] * len(x))
    nb, ob = sensed(x, radius, None, obstacle_x, obstacle_radius)
    return gather(x, goal, radius, Q, u, nb, ob, obstacle_x, obstacle_radius, obstacle_u=obstacle_u)


def waits(ctl, x, goal, radius, u, obstacle_x=None, obstacle_radius=None, obstacle_u=None):
    """What the agents of :func:`observed` broadcast as ``waiting`` (N,) (None: not a signal of the formulation)."""
    return ctl.waiting(observed(x, goal, radius, u, obstacle_x, obstacle_radius, obstacle_u))


def drive_agents(sc, ctl, steps: int, atol: float, reference, check=None):
    """Drive every agent of ``sc`` through its own Agent (with the scenario's static map) for ``steps`` cycles,
    each hearing the others' broadcasts of the previous cycle, and compare the commands with ``reference`` (a
    simulate() trajectory) to ``atol``; ``check(agents, x)`` runs before each cycle.  Returns the agents and x."""
    from deadlock_cbf.agent import Agent

    workspace = np.concatenate([sc.starts, sc.goals])
    agents = [Agent(ctl, goal=g, radius=r, static_map=(sc.obstacles_x, sc.obstacles_r), workspace=workspace)
              for g, r in zip(sc.goals, sc.control_radii)]
    x = sc.starts.astype(float).copy()
    for k in range(steps):
        if check is not None:
            check(agents, x)
        sent = [a.broadcast(xi) for a, xi in zip(agents, x)]
        u = np.array([a.step(x[i], [s for j, s in enumerate(sent) if j != i], sc.dt, obstacle_x=sc.obstacles_x,
                             obstacle_radius=sc.obstacles_r).u for i, a in enumerate(agents)])
        x = x + sc.dt * u
        np.testing.assert_allclose(u, reference.u[k], atol=atol, err_msg=f"step {k}")
    return agents, x
