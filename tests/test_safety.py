"""Safety as a property: no collision and no NaN over random scenarios (2D/3D, unicycles, obstacles, unequal radii,
input bounds, sensing radius, both presets, every method); and the step checks that make it hold."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from deadlock_cbf import METHODS, Controller, Scenario, ScenarioError, compute_metrics, preset, simulate
from deadlock_cbf.builtins import builtin, random_crossing


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 10**6), n=st.integers(2, 6), d=st.sampled_from([2, 3]), unicycle=st.booleans(),
       obstacle=st.booleans(), preset_name=st.sampled_from(["paper", "roundabout"]),
       method=st.sampled_from(METHODS), bounded=st.booleans(), sensing=st.booleans())
def test_no_collision_no_nan(seed, n, d, unicycle, obstacle, preset_name, method, bounded, sensing):
    rng = np.random.default_rng(seed)
    sc = random_crossing(rng, n, d, unicycle, obstacle)
    p = preset(preset_name)
    if preset_name == "paper":
        p = p.replace(psi_width=30.0)
    change: dict = {}
    if sensing:
        rs = float(sc.control_radii.max()) + 4.0
        change.update(sensing_radius=rs, u_max=0.99 * (rs - float(sc.control_radii.max())) / (2 * np.sqrt(d) * sc.dt))
    if bounded:
        change["u_max"] = min(change.get("u_max", np.inf), 3.0)
    traj = simulate(sc, Controller(method, p.replace(**change)))
    assert np.all(np.isfinite(traj.x)) and np.all(np.isfinite(traj.u))
    m = compute_metrics(traj)
    assert m["collisions"] == 0, (m["min_separation"], sc.control_radii)


def test_dt_and_sensing_are_checked_against_the_rates():
    sc = builtin("head-on")
    slow = Scenario(name="slow", starts=sc.starts, goals=sc.goals, radii=sc.radii, dt=5.0)
    with pytest.raises(ScenarioError, match="alpha·dt <= 1"):
        simulate(slow, Controller("adaptive"))
    with pytest.raises(ScenarioError, match="set u_max <="):
        simulate(sc, Controller("adaptive", preset("paper").replace(sensing_radius=6.0)))
    with pytest.raises(ScenarioError, match="kappa_theta"):
        simulate(Scenario(name="s", starts=sc.starts, goals=sc.goals, radii=sc.radii, dt=0.2), Controller())
    from deadlock_cbf.robots import RobotProfile

    robot = dataclasses.replace(sc, robot=RobotProfile("holonomic", v_max=1.0, a_max=1.0), dt=0.05)
    with pytest.raises(ScenarioError, match="alpha_robot = 30 1/s"):  # the rate of the agents with a profile
        simulate(robot, Controller("adaptive", preset("roundabout").replace(alpha_robot=30.0)))
    simulate(dataclasses.replace(robot, robot=None), Controller("adaptive", preset("roundabout").replace(
        alpha_robot=30.0)), steps=2)  # without a profile α_r is not read
    with pytest.raises(ScenarioError, match="heading of agent 0 must be finite"):
        Scenario(name="u", starts=sc.starts, goals=sc.goals, radii=sc.radii, dynamics="unicycle",
                 headings=np.array([np.nan, 0.0]))
