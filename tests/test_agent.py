"""The per-robot Agent: every agent of a scenario driven through its own object, with observations built from the
world and the previous cycle's broadcasts, reproduces simulate()."""

from __future__ import annotations

import numpy as np
import pytest

from conftest import drive_agents, random_params, waits
from deadlock_cbf import Controller, InvalidInputError, Params, builtin, preset, simulate
from deadlock_cbf.agent import Agent, Broadcast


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
    agents, x = drive_agents(sc, ctl, steps, 1e-12, traj)
    np.testing.assert_allclose(x, traj.x[-1], atol=1e-12)
    np.testing.assert_allclose(np.stack([a.Q for a in agents]), traj.Q[-1], atol=1e-12)


def test_agent_turns_about_the_axis_its_qp_used():
    """In 3D the roundabout turns about n_i, the component of e_z normal to the direction to the goal the agent
    steers to — which, for an agent making room for a waiting neighbour, is its moved goal ĝ_i, not its goal. The
    one-robot path advances its rotation about the axis its QP used, as the batch path does: here ĝ_0 lies below
    agent 0 (axis e_x) while its goal lies beside it (axis e_z)."""
    from deadlock_cbf import Scenario

    rng = np.random.default_rng(11)
    p = random_params(rng, "roundabout")
    sc = Scenario(name="room", starts=np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 2.05]]),
                  goals=np.array([[0.3, 0.0, 0.0], [0.0, 0.0, 12.0]]), radii=np.ones(2), steps=3)
    ctl = Controller("adaptive", p)
    traj = simulate(sc, ctl, steps=3)
    assert np.abs(traj.Q[-1, 0] - np.eye(3)).max() > 1e-3  # agent 0 turns
    agents, _ = drive_agents(sc, ctl, 3, 1e-12, traj)
    np.testing.assert_allclose(agents[0].Q, traj.Q[-1, 0], atol=1e-12)


def test_agent_errors():
    with pytest.raises(InvalidInputError, match="controller must be"):
        Agent("adaptive", goal=[1.0, 0.0], radius=1.0)  # type: ignore[arg-type]
    with pytest.raises(InvalidInputError, match="radius must be > 0"):
        Agent(Controller(), goal=[1.0, 0.0], radius=0.0)
    with pytest.raises(InvalidInputError, match="dt must be"):
        Agent(Controller(), goal=[1.0, 0.0], radius=1.0).step([0.0, 0.0], dt=0.0)


def test_pressed_broadcast_is_a_moving_obstacle():
    """A neighbour that broadcast ``pressed`` (its last command a fallback, ``u`` the velocity it applied) is taken
    with the whole barrier: the one-robot command equals the batch path's with :func:`pressed_neighbours`."""
    from deadlock_cbf.sensing import gather, pressed_neighbours, sensed

    ctl = Controller("adaptive", Params(alpha=0.6, gamma=1.7))
    agent = Agent(ctl, goal=[0.0, 0.0], radius=1.0)
    b = Broadcast(x=np.array([2.3, 0.0]), u=np.array([-1.5, 0.0]), risk=0.4, radius=1.0, pressed=True)
    u = agent.step([0.0, 0.0], neighbors=[b], dt=0.05).u
    x = np.array([[0.0, 0.0], [2.3, 0.0]])
    nb, ob = sensed(x, np.ones(2), None)
    obs = gather(x, x.copy(), np.ones(2), np.broadcast_to(np.eye(2), (2, 2, 2)).copy(), np.zeros((2, 2)), nb, ob)
    ref = ctl.command_batch(pressed_neighbours(obs, nb, np.array([False, True]), np.array([[0, 0], [-1.5, 0.0]])))
    np.testing.assert_allclose(u, ref.u[0], atol=1e-9)
    assert u[0] < -1.0
    assert not agent.broadcast([0.0, 0.0]).pressed


def test_waiting_travels_from_one_robot_to_the_next():
    """A robot broadcasts ``waiting`` (no progress towards its goal: ≈ 1 at rest far from it, 0 at it, 0 for the
    paper's formulation); its neighbour at its goal then gives way as the batch path does with the same value."""
    from deadlock_cbf.sensing import observe

    p = Params(alpha=0.7, gamma=1.3, goal_gate=1.7, stall_speed=0.12)
    ctl = Controller("deadlock-resolution", p)
    stuck = Agent(ctl, goal=[-20.0, 0.0], radius=1.0)
    home = Agent(ctl, goal=[0.0, 0.0], radius=0.8)
    b = stuck.broadcast([1.85, 0.0])
    assert b.waiting == pytest.approx(float(waits(ctl, np.array([[1.85, 0.0]]), np.array([[-20.0, 0.0]]),
                                                  np.ones(1), np.zeros((1, 2)))[0]), rel=1e-12)
    assert b.waiting > 0.99 and home.broadcast([0.0, 0.0]).waiting == 0.0
    assert Agent(Controller("adaptive", preset("paper")), goal=[-20.0, 0.0], radius=1.0).broadcast(
        [1.85, 0.0]).waiting == 0.0
    cmd = home.step([0.0, 0.0], neighbors=[b], dt=0.05)
    x = np.array([[0.0, 0.0], [1.85, 0.0]])
    ref = ctl.command_batch(observe(x, np.array([[0.0, 0.0], [-20.0, 0.0]]), np.array([0.8, 1.0]),
                                    np.broadcast_to(np.eye(2), (2, 2, 2)).copy(), np.zeros((2, 2)),
                                    waiting=np.array([0.0, b.waiting])))
    assert cmd.zeta == pytest.approx(ref.zeta[0], rel=1e-12) and cmd.zeta > 0.5
    np.testing.assert_allclose(cmd.omega, ref.omega[0], atol=1e-12)


@pytest.mark.parametrize("d, unicycle", [(2, False), (3, False), (2, True)])
def test_warm_up_leaves_the_agent_as_it_was(d, unicycle):
    """Agent.warm_up runs throwaway cycles on copies: afterwards the agent's state and its next commands are those
    of an agent never warmed up, in 2-D, 3-D and as a unicycle (which needs its heading there too)."""
    import copy

    rng = np.random.default_rng(5 + d)
    ctl = Controller("adaptive", random_params(rng, "roundabout"))
    goal = rng.uniform(5.0, 9.0, d)
    kw = {"projection_distance": 0.3} if unicycle else {}
    agent = Agent(ctl, goal=goal, radius=1.1, static_map=(rng.uniform(2.0, 4.0, (1, d)), np.array([0.7])), **kw)
    twin = copy.deepcopy(agent)
    heading = 0.4 if unicycle else None
    if unicycle:
        with pytest.raises(InvalidInputError, match="heading"):
            agent.warm_up(np.zeros(d))
    agent.warm_up(np.zeros(d), 0.05, heading=heading)
    for k in ("Q", "u_broadcast", "u_applied", "_clock"):
        np.testing.assert_array_equal(getattr(agent, k), getattr(twin, k))
    assert agent.last is None and agent._detours == twin._detours
    x = np.zeros(d)
    other = Broadcast(x=np.full(d, 2.5), u=np.zeros(d), risk=0.0, radius=1.0)
    for _ in range(3):
        a, b = (z.step(x, neighbors=[other], dt=0.05, heading=heading) for z in (agent, twin))
        np.testing.assert_array_equal(a.u, b.u)
        x = x + 0.05 * a.u
