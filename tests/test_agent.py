"""The per-robot Agent: every agent of a scenario driven through its own object, with observations built from the
world and the previous cycle's broadcasts, reproduces simulate()."""

from __future__ import annotations

import numpy as np
import pytest

from conftest import random_params
from deadlock_cbf import Controller, InvalidInputError, builtin, simulate
from deadlock_cbf.agent import Agent


@pytest.mark.parametrize("name, n, formulation", [
    ("circle-swap", 6, "roundabout"), ("circle-swap", 5, "paper"), ("single-obstacle", None, "roundabout"),
    ("sphere-swap", 6, "roundabout"), ("sphere-swap", 6, "paper"),
])
def test_agents_reproduce_simulate(name, n, formulation):
    sc = builtin(name, n, seed=2)
    rng = np.random.default_rng(7)
    p = random_params(rng, formulation, **({"psi_width": 30.0} if formulation == "paper" else {}))
    if formulation == "paper":
        p = p.replace(c=2000.0, steepness=0.05)
    ctl = Controller("adaptive", p)
    steps = 120
    traj = simulate(sc, ctl, steps=steps)
    agents = [Agent(ctl, goal=g, radius=r) for g, r in zip(sc.goals, sc.control_radii)]
    x = sc.starts.astype(float).copy()
    for k in range(steps):
        sent = [a.broadcast(xi) for a, xi in zip(agents, x)]
        u = np.array([a.step(x[i], [s for j, s in enumerate(sent) if j != i], sc.dt, obstacle_x=sc.obstacles_x,
                             obstacle_radius=sc.obstacles_r).u for i, a in enumerate(agents)])
        x = x + sc.dt * u
        np.testing.assert_allclose(u, traj.u[k], atol=1e-12, err_msg=f"step {k}")
    np.testing.assert_allclose(x, traj.x[-1], atol=1e-12)
    np.testing.assert_allclose(np.stack([a.Q for a in agents]), traj.Q[-1], atol=1e-12)


def test_agent_errors():
    with pytest.raises(InvalidInputError, match="controller must be"):
        Agent("adaptive", goal=[1.0, 0.0], radius=1.0)  # type: ignore[arg-type]
    with pytest.raises(InvalidInputError, match="radius must be > 0"):
        Agent(Controller(), goal=[1.0, 0.0], radius=0.0)
    with pytest.raises(InvalidInputError, match="dt must be"):
        Agent(Controller(), goal=[1.0, 0.0], radius=1.0).step([0.0, 0.0], dt=0.0)
