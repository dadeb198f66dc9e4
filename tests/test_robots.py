"""Robot profiles: limit rows that guarantee the limits (property-based), runs that never exceed them, clear errors,
and the per-robot Agent with a profile reproducing simulate."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.optimize import linprog

from conftest import random_params
from deadlock_cbf import Controller, builtin, simulate
from deadlock_cbf.agent import Agent
from deadlock_cbf.errors import InvalidInputError, InvalidParameterError, ScenarioError
from deadlock_cbf.limits import Limits, ball_facets, limit_rows
from deadlock_cbf.metrics import compute_metrics
from deadlock_cbf.robots import PROFILES, RobotProfile, profile
from deadlock_cbf.scenario_file import from_mapping
from deadlock_cbf.simulator import unicycle_commands


def _vertices(A: np.ndarray, b: np.ndarray, rng: np.random.Generator, d: int = 2) -> np.ndarray:
    """Extreme points of {A u ≤ b} in 24 directions, and random convex combinations of them (all feasible)."""
    pts = []
    for ang in np.linspace(0.0, 2 * np.pi, 24, endpoint=False):
        c = np.zeros(d)
        c[0], c[1] = np.cos(ang), np.sin(ang)
        if d == 3:
            c[2] = np.sin(3 * ang)
        res = linprog(-c, A_ub=A, b_ub=b, bounds=[(None, None)] * d, method="highs")
        assert res.status == 0, "the limit rows must always be feasible"
        pts.append(res.x)
    pts = np.array(pts)
    return np.vstack([pts, rng.dirichlet(np.full(len(pts), 0.3), size=100) @ pts])


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), mapping=st.sampled_from(["exact", "paper"]), accel=st.booleans(),
       forward=st.booleans())
def test_unicycle_rows_guarantee_the_limits(seed, mapping, accel, forward):
    rng = np.random.default_rng(seed)
    dt, l_ = rng.uniform(0.01, 0.1), rng.uniform(0.03, 0.6)
    v_max = rng.uniform(0.2, 1.0) * (2 * l_ / dt)  # within what the exact map represents
    prof = RobotProfile("r", v_max=v_max, omega_max=rng.uniform(0.5, 1.0) / dt,
                        a_max=rng.uniform(0.5, 3.0) * v_max if accel else None,
                        alpha_max=rng.uniform(0.5, 3.0) / dt if accel else None, forward_only=forward)
    n = 6
    lim = Limits.of([prof] * n)
    floor = 0.0 if forward else -v_max
    if mapping == "exact":
        floor = max(floor, -0.9 * 2 * l_ / dt * np.cos(prof.omega_max * dt / 2))
    vw_prev = np.c_[rng.uniform(floor, v_max, n), rng.uniform(-1, 1, n) * prof.omega_max]
    pose = np.c_[rng.normal(size=(n, 2)), rng.uniform(-np.pi, np.pi, n)]
    A, b = limit_rows(lim, "unicycle", dt, pose=pose, vw_prev=vw_prev, projection_distance=l_, mapping=mapping)
    a_dt = np.inf if prof.a_max is None else prof.a_max * dt
    al_dt = np.inf if prof.alpha_max is None else prof.alpha_max * dt
    for i in range(n):
        u = _vertices(A[i], b[i], rng)
        vw = unicycle_commands(np.repeat(pose[i:i + 1], len(u), 0), u, l_, dt if mapping == "exact" else None)
        tol = 1e-9 * (1 + v_max)
        assert vw[:, 0].max() <= min(v_max, vw_prev[i, 0] + a_dt) + tol
        assert vw[:, 0].min() >= max(floor, vw_prev[i, 0] - a_dt) - tol
        assert np.abs(vw[:, 1]).max() <= prof.omega_max * (1 + 1e-9)
        assert vw[:, 1].max() <= vw_prev[i, 1] + al_dt + 1e-9 and vw[:, 1].min() >= vw_prev[i, 1] - al_dt - 1e-9


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), d=st.sampled_from([2, 3]))
def test_ball_rows_guarantee_speed_and_acceleration(seed, d):
    rng = np.random.default_rng(seed)
    v_max, a_max, dt = rng.uniform(0.5, 3.0), rng.uniform(0.5, 5.0), rng.uniform(0.01, 0.2)
    lim = Limits.of([RobotProfile("r", v_max=v_max, a_max=a_max)] * 3)
    u_prev = rng.normal(size=(3, d))
    u_prev *= rng.uniform(0, v_max * ball_facets(d)[1], (3, 1)) / np.linalg.norm(u_prev, axis=1, keepdims=True)
    A, b = limit_rows(lim, "single_integrator", dt, u_prev=u_prev)
    for i in range(3):
        u = _vertices(A[i], b[i], rng, d)
        assert np.linalg.norm(u, axis=1).max() <= v_max * (1 + 1e-9)
        assert np.linalg.norm(u - u_prev[i], axis=1).max() <= a_max * dt * (1 + 1e-9)


def test_robot_run_keeps_every_limit_and_arrives():
    """The paper's robot scenario with the ROSbot profile: every goal, no collision, no limit ever exceeded."""
    sc = dataclasses.replace(builtin("obstacle-swap"), robot="rosbot2-pro")
    m = compute_metrics(simulate(sc, Controller("adaptive")))
    sm = m["smoothness"]
    assert m["all_reached"] and m["collisions"] == 0
    assert sm["limit_violations"] == 0
    assert max(sm["omega_max"]) <= 3.14 * (1 + 1e-9) and max(sm["v_max"]) <= 10.0 * (1 + 1e-9)


def test_single_integrator_profile_with_random_parameters():
    rng = np.random.default_rng(11)
    sc = dataclasses.replace(builtin("circle-swap", 6, seed=3),
                             robot=RobotProfile("slow", v_max=1.3, a_max=2.1), steps=900)
    m = compute_metrics(simulate(sc, Controller("adaptive", random_params(rng, "roundabout"))))
    assert m["collisions"] == 0 and m["smoothness"]["limit_violations"] == 0
    assert max(m["smoothness"]["v_max"]) <= 1.3 * (1 + 1e-9)


def test_profiles_per_agent_and_yaml():
    doc = {"dt": 0.05, "steps": 10, "dynamics": "unicycle", "projection_distance": 0.5, "length_unit": 0.1,
           "robot": "rosbot2-pro",
           "agents": [{"start": [-10, 0], "goal": [10, 0], "radius": 1.5},
                      {"start": [10, 0], "goal": [-10, 0], "radius": 1.5,
                       "robot": {"base": "rosbot2-pro", "v_max": 0.5}}]}
    sc = from_mapping(doc)
    assert sc.robot[0] is PROFILES["rosbot2-pro"] and sc.robot[1].v_max == 0.5
    lim = sc.limits()
    np.testing.assert_allclose(lim.v_max, [10.0, 5.0])  # metres/s → units/s at 0.1 m per unit
    again = from_mapping(sc.to_mapping())
    assert again.robot == sc.robot


@pytest.mark.parametrize("spec, match", [
    ({"v_max": -1}, "v_max must be a positive"), ({"v_max": 1, "omega_max": True}, "omega_max must be"),
    ({"omega_max": 1.0}, "v_max is required"), ({"v_max": 1, "speed": 2}, "unknown key 'speed'"),
    ({"base": "nosuch", "v_max": 1}, "unknown robot profile"),
])
def test_bad_profiles(spec, match):
    with pytest.raises(InvalidParameterError, match=match):
        RobotProfile.from_mapping(spec)


def test_bad_profile_in_scenarios():
    sc = builtin("obstacle-swap")
    with pytest.raises(ScenarioError, match="needs omega_max for unicycle"):
        dataclasses.replace(sc, robot=RobotProfile("x", v_max=1.0))
    with pytest.raises(ScenarioError, match="more than 1 rad per step"):
        dataclasses.replace(sc, robot=RobotProfile("x", v_max=1.0, omega_max=30.0))
    with pytest.raises(ScenarioError, match="one per agent"):
        dataclasses.replace(sc, robot=["rosbot2-pro"])
    with pytest.raises(ScenarioError, match="length_unit"):
        dataclasses.replace(sc, length_unit=0.0)
    with pytest.raises(InvalidParameterError, match="built-in profiles"):
        profile("nosuch")


def test_agents_with_profile_reproduce_simulate():
    """Unicycles with the ROSbot profile, every robot through its own Agent (heading and last (v, ω) kept by it)."""
    from deadlock_cbf.simulator import _unicycle_step, initial_state

    sc = dataclasses.replace(builtin("obstacle-swap"), robot="rosbot2-pro")
    ctl = Controller("adaptive")
    steps = 150
    traj = simulate(sc, ctl, steps=steps)
    agents = [Agent(ctl, goal=g, radius=r, robot="rosbot2-pro", length_unit=0.1, projection_distance=0.5,
                    static_map=(sc.obstacles_x, sc.obstacles_r), workspace=np.concatenate([sc.starts, sc.goals]))
              for g, r in zip(sc.goals, sc.control_radii)]
    pose = initial_state(sc, ctl).pose
    for k in range(steps):
        x = pose[:, :2] + 0.5 * np.stack([np.cos(pose[:, 2]), np.sin(pose[:, 2])], axis=1)
        sent = [a.broadcast(xi) for a, xi in zip(agents, x)]
        u = np.array([a.step(x[i], [s for j, s in enumerate(sent) if j != i], sc.dt, obstacle_x=sc.obstacles_x,
                             obstacle_radius=sc.obstacles_r, heading=pose[i, 2]).u for i, a in enumerate(agents)])
        np.testing.assert_allclose(u, traj.u[k], atol=1e-12, err_msg=f"step {k}")
        pose = _unicycle_step(pose, np.stack([a.vw for a in agents]), sc.dt)
    np.testing.assert_allclose(pose, traj.pose[-1], atol=1e-12)


def test_agent_profile_errors():
    ctl = Controller("adaptive")
    a = Agent(ctl, goal=[1.0, 0.0], radius=1.0, robot="rosbot2-pro", projection_distance=0.05)
    with pytest.raises(InvalidInputError, match="needs its heading"):
        a.step([0.0, 0.0], dt=0.05)
    with pytest.raises(InvalidInputError, match="more than 1 rad per cycle"):
        a.step([0.0, 0.0], dt=1.0, heading=0.0)
    with pytest.raises(InvalidInputError, match="planar"):
        Agent(ctl, goal=[1.0, 0.0, 0.0], radius=1.0, projection_distance=0.05)
    with pytest.raises(InvalidInputError, match="unknown robot profile"):
        Agent(ctl, goal=[1.0, 0.0], radius=1.0, robot="nosuch")


def test_the_documented_scenario_file_is_valid():
    """The YAML example of deadlock_cbf.scenarios' docstring (every key of the format) parses and runs."""
    import textwrap

    import yaml

    import deadlock_cbf.scenarios as module

    text = textwrap.dedent(module.__doc__.split("::")[1].split("\n\n")[1])
    sc = from_mapping(yaml.safe_load(text))
    assert sc.robot is not None and len(sc.movers) == 2 and sc.nominal is not None and sc.length_unit == 0.1
    assert compute_metrics(simulate(sc, Controller("adaptive"), steps=20))["collisions"] == 0


def test_trajectory_plot_shows_headings_and_movers():
    from matplotlib.quiver import Quiver

    from deadlock_cbf.movers import Mover

    uni = simulate(builtin("obstacle-swap"), Controller("adaptive"), steps=40)
    ax = uni.plot()
    assert sum(isinstance(c, Quiver) for c in ax.collections) == 4  # one heading series per robot
    assert ax.get_xlabel() == "x [length; 1 = 0.1 m]" and ax.get_ylabel() == "y [length; 1 = 0.1 m]"
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert labels == ["start", "goal", "disc now", "obstacle", "heading"]
    walker = Mover(start=[-15.0, 0.5], radius=1.0, velocity=[1.0, 0.0])
    run = simulate(dataclasses.replace(builtin("circle-swap", 4), movers=(walker,)), Controller("adaptive"), steps=30)
    ax = run.plot()
    dashed = [ln for ln in ax.lines if ln.get_linestyle() == "--"]
    assert len(dashed) == 1 and dashed[0].get_xdata()[-1] == run.movers_x[-1, 0, 0]


@pytest.mark.parametrize("name, robot", [("paper-swap", None), ("obstacle-swap", "rosbot2-pro")])
def test_tracking_clf_mode_is_smooth(name, robot):
    """clf_mode "track": no step-scale zig-zag (≤ 1 %), every goal, no collision, limits kept."""
    from deadlock_cbf import preset

    sc = dataclasses.replace(builtin(name), robot=robot)
    m = compute_metrics(simulate(sc, Controller("adaptive", preset("roundabout").replace(clf_mode="track"))))
    sm = m["smoothness"]
    assert m["all_reached"] and m["collisions"] == 0 and m["fallbacks"] == 0
    assert max(sm["zigzag_share"]) <= 0.01
    assert sm["limit_violations"] in (None, 0)


def test_tracking_mode_tracks_the_clf_optimum_in_free_space():
    """Alone, the tracking mode commands exactly what the CLF-with-slack QP commands (the CLF row's optimum)."""
    from deadlock_cbf import Observation, preset

    obs = Observation(x=[-7.0, 1.0], goal=[5.0, -2.0], radius=1.3, Q=0.4)
    slack = Controller("adaptive").command(obs)
    track = Controller("adaptive", preset("roundabout").replace(clf_mode="track")).command(obs)
    np.testing.assert_allclose(track.u, slack.u, atol=1e-9)
    np.testing.assert_allclose(track.omega, slack.omega, atol=1e-9)


def test_plots_of_3d_runs_and_many_agents(tmp_path):
    """A 3-D run is drawn in 3-D axes with three labelled axes; 16 agents get 16 distinct colours; time axes are in
    seconds and the distance plot shows the spread over agents."""
    from deadlock_cbf.plotting import agent_colors, save_run_plots

    run3 = simulate(builtin("sphere-swap", 6), Controller("adaptive"), steps=20)
    ax = run3.plot()
    assert ax.name == "3d" and ax.get_zlabel() == "z [length]"
    assert len({tuple(c) for c in agent_colors(16)}) == 16
    run = simulate(builtin("circle-swap", 4), Controller("adaptive"), steps=30)
    ax = run.plot(kind="distance")
    assert ax.get_xlabel() == "time t [s]"
    assert ax.get_lines()[0].get_xdata()[-1] == pytest.approx(run.t[-1])
    assert run.plot(kind="zeta").get_xlabel() == "time t [s]"
    assert [p.name for p in save_run_plots(run3, tmp_path)] == ["trajectories.png", "distance.png", "zeta.png"]


def test_animation_draws_every_frame_with_moving_artists(tmp_path):
    """The animation blits: the world is drawn once, each frame moves the discs, paths and headings; a GIF
    without an ffmpeg, every frame written."""
    from PIL import Image

    from deadlock_cbf.plotting import _frames, animate, plt

    run = simulate(builtin("obstacle-swap"), Controller("adaptive"), steps=40)
    fig, ax = plt.subplots()
    frame = _frames(run, ax)
    artists = frame(40)
    discs = [a for a in artists if hasattr(a, "get_center")]
    assert len(discs) == 4
    np.testing.assert_allclose(discs[0].get_center(), run.x[40, 0])
    assert artists[-1].get_text() == f"adaptive, t = {run.t[40]:.2f} s"
    plt.close(fig)
    out = animate(run, tmp_path / "a.gif", stride=5)
    with Image.open(out) as im:
        assert im.n_frames == 9
