"""The fault model: no faults changes nothing; under each fault within its stated bound the default formulation
keeps every disc apart; bad fault specifications are clear errors."""

from __future__ import annotations

import copy
import dataclasses

import numpy as np
import pytest

from deadlock_cbf import Controller, Params, ScenarioError, builtin, compute_metrics, simulate
from deadlock_cbf.cli import main
from deadlock_cbf.faults import Faults


def _run(faults: Faults | None, n: int = 6, seed: int = 1, steps: int = 700):
    margin = 0.0 if faults is None else 2.0 * faults.sensing_noise
    return simulate(builtin("circle-swap", n).perturbed(seed), Controller("adaptive", Params(margin=margin)),
                    steps=steps, stop_when_settled=True, faults=faults)


def test_no_faults_changes_nothing():
    a, b = _run(None, steps=200), _run(Faults(seed=5), steps=200)
    np.testing.assert_array_equal(a.x, b.x)
    assert b.faults is not None and compute_metrics(b)["faults"]["seed"] == 5


def test_a_faulted_step_senses_once_and_evolves_as_sensing_anew():
    """Under faults a step senses what every agent sees at t + dt (for the waiting it sends); the next step reuses
    that observation. It must be exactly the one sensed anew — and a state the step did not make is sensed anew."""
    from deadlock_cbf.faults import Channel
    from deadlock_cbf.simulator import World, advance, initial_state

    sc = builtin("dense-crowd", 12, seed=2)
    controller = Controller("adaptive", Params(margin=0.04, sensing_radius=5.0, u_max=6.0,
                                               formulation="roundabout"))
    faults = Faults(sensing_noise=0.02, delay=2, loss=0.2, noncooperative={3: "straight"}, seed=7)
    world = World.of([sc], controller.params.route)
    runs = []
    for reuse in (True, False):
        state, channel = initial_state(sc, controller), Channel(faults, sc.n_agents, sc.dim)
        xs = []
        for i in range(60):
            if not reuse:
                channel.sensed = None
            state, _ = advance(world, state, controller, channel, i)
            xs.append(state.x)
        runs.append(np.array(xs))
        if reuse:  # another state than the one the last step made: its own observation, not the cached one
            assert channel.sensed is not None and channel.sensed[0] is state.x
            moved = dataclasses.replace(state, x=state.x + np.linspace(-0.2, 0.2, sc.n_agents)[:, None])
            fresh = copy.deepcopy(channel)
            fresh.sensed = None
            np.testing.assert_array_equal(advance(world, moved, controller, channel, 60)[1].u,
                                          advance(world, moved, controller, fresh, 60)[1].u)
    np.testing.assert_array_equal(runs[0], runs[1])
    np.testing.assert_array_equal(runs[0], simulate(sc, controller, steps=60, faults=faults).x[1:])


def test_a_silent_sender_is_sensed_as_an_obstacle_at_rest():
    """A robot that dies goes silent; after ``stale_after`` steps without a broadcast the others sense it as an
    obstacle at rest (static, velocity 0), as the runtime's neighbour table does — and not before; a robot that
    does not cooperate is a moving obstacle throughout. The waiting each agent sends reads the same view."""
    from deadlock_cbf.faults import Channel
    from deadlock_cbf.simulator import World, _sense, advance, initial_state

    sc = builtin("circle-swap", 6).perturbed(2)
    controller = Controller("adaptive", Params(formulation="roundabout", sensing_radius=30.0, u_max=6.0))
    stale, dies = 7, 20
    faults = Faults(dropout={2: dies}, noncooperative={4: "straight"}, stale_after=stale, seed=1)
    world = World.of([sc], controller.params.route)
    state, channel = initial_state(sc, controller), Channel(faults, sc.n_agents, sc.dim)
    for i in range(dies + stale + 2):
        state, _ = advance(world, state, controller, channel, i)
        obs, nb, _ = _sense(world, controller.params.sensing_radius, state.t, state.x, state.Q, state.u_last)
        seen = channel.senders(obs, nb, channel.applied)
        for observer in range(sc.n_agents):
            for slot in np.flatnonzero(nb[observer] >= 0):
                j = nb[observer, slot]
                silent = j == 2 and i >= dies + stale
                assert seen.other_static[observer, slot] == (silent or j == 4), (i, observer, j)
                if silent:
                    assert not seen.other_u[observer, slot].any()
                if j == 4:
                    np.testing.assert_array_equal(seen.other_u[observer, slot], channel.applied[4])


@pytest.mark.parametrize("faults", [
    Faults(sensing_noise=0.1, seed=3),  # 5 % of the radius
    Faults(delay=5, loss=0.3, seed=4),
    Faults(dropout={2: 60}),
], ids=["noise", "delay+loss", "dropout"])
def test_default_formulation_stays_safe_under_faults(faults):
    traj = _run(faults)
    m = compute_metrics(traj)
    assert m["collisions"] == 0, m["min_separation"]
    assert np.all(np.isfinite(traj.x))


@pytest.mark.parametrize("how", ["straight", "runaway"])
@pytest.mark.parametrize("seed", [1, 2, 3])
def test_noncooperative_robot_is_avoided(how, seed):
    """Against a non-cooperative robot the CBF row carries its true velocity (W = 1); where an agent's QP becomes
    infeasible (trapped between the intruder and others) the roundabout's least-violation fallback moves it away
    as far as the others allow instead of stopping it in the intruder's path."""
    traj = _run(Faults(noncooperative={3: how}), seed=seed)
    m = compute_metrics(traj)
    assert m["collisions"] == 0, (m["min_separation"], m["fallbacks"])


def test_least_violation_fallback_moves_away_from_an_intruder():
    """An agent pinned against an obstacle by a robot heading straight at it: no feasible command exists; the
    fallback is the command of least violation (away from the intruder, sideways), not u = 0."""
    from deadlock_cbf import preset
    from deadlock_cbf.sensing import observe

    x = np.array([[0.0, 0.0], [2.05, 0.0]])
    obs = observe(x, np.array([[0.0, 10.0], [-20.0, 0.0]]), np.ones(2), np.broadcast_to(np.eye(2), (2, 2, 2)).copy(),
                  np.array([[0.0, 0.0], [-3.0, 0.0]]), np.array([[-2.05, 0.0]]), np.array([1.0]))
    obs.other_static[0, 0] = True  # agent 0 knows agent 1 does not cooperate: a moving obstacle
    cmd = Controller("adaptive").command_batch(obs)[0]
    assert cmd.fallback and np.isnan(cmd.delta)
    assert -3.0 < cmd.u[0] < -0.1  # away from the intruder, into the obstacle's margin: the least violation
    paper = Controller("adaptive", preset("paper")).command_batch(obs)[0]
    assert paper.fallback and np.allclose(paper.u, 0.0)  # Remark 3, as the paper writes it


def test_dead_robot_stops_and_noncooperative_robot_goes_straight():
    traj = _run(Faults(dropout={2: 60}, noncooperative={3: "straight"}, noncooperative_speed=0.8), steps=120)
    np.testing.assert_array_equal(traj.u[60:, 2], 0.0)
    speed = np.linalg.norm(traj.u[:50, 3], axis=1)
    np.testing.assert_allclose(speed, 0.8)
    direction = traj.scenario.goals[3] - traj.x[:50, 3]
    cos = np.einsum("kd,kd->k", traj.u[:50, 3], direction) / (speed * np.linalg.norm(direction, axis=1))
    np.testing.assert_allclose(cos, 1.0, atol=1e-12)


@pytest.mark.parametrize("spec, words", [
    ({"loss": 1.5}, ["loss", "[0, 1)"]),
    ({"sensing_noise": -1}, ["sensing_noise"]),
    ({"delay": 2.5}, ["delay", "integer"]),
    ({"dropout": {"a": 3}}, ["dropout"]),
    ({"noncooperative": {0: "angry"}}, ["noncooperative", "straight"]),
    ({"latency": 3}, ["unknown key", "latency"]),
])
def test_bad_fault_specs(spec, words):
    with pytest.raises(ScenarioError) as err:
        Faults.from_mapping(spec)
    for w in words:
        assert w in str(err.value)


def test_faults_from_cli_and_yaml(tmp_path, capsys):
    import json

    out = tmp_path / "run"
    assert main(["run", "circle-swap", "--agents", "4", "--method", "adaptive", "--steps", "40", "--fault", "loss=0.2",
                 "--fault", "dropout={1: 10}", "--out", str(out)]) == 0
    m = json.loads((out / "metrics.json").read_text())
    assert m["faults"]["loss"] == 0.2 and m["faults"]["dropout"] == {"1": 10}
    yml = tmp_path / "f.yaml"
    yml.write_text("agents:\n  - {start: [0, 0], goal: [9, 0], radius: 1}\n"
                   "  - {start: [9, 0], goal: [0, 0], radius: 1}\nfaults: {noncooperative: {5: straight}}\n")
    assert main(["run", str(yml), "--method", "adaptive", "--out", str(tmp_path / "y")]) == 2
    assert "faults name agent 5" in capsys.readouterr().err


def test_moving_obstacle_in_the_per_robot_api():
    """Observation(obstacle_u=...): a person or a robot that does not cooperate, with its velocity; the one-robot
    path, the batch path and the oracle agree, and the CBF row carries −∇hᵀu_j with the rate α_r."""
    import oracle
    from deadlock_cbf import Observation, ObservationBatch

    o = Observation(x=[0.0, 0.0], goal=[10.0, 0.0], radius=1.0, Q=0.0, neighbor_x=[[0.0, 5.0]], neighbor_radius=[1.0],
                    obstacle_x=[[4.0, 0.5]], obstacle_radius=[1.0], obstacle_u=[[-2.0, 0.0]])
    ctl = Controller("adaptive")
    one, batch = ctl.command(o), ctl.command_batch(ObservationBatch.single(o))
    np.testing.assert_allclose(one.u, batch.u[0], atol=1e-12)
    u, *_ = oracle.commands(ctl.params, "adaptive", ObservationBatch.single(o))
    np.testing.assert_allclose(one.u, u[0], atol=1e-6)
    qp = ctl.build(ObservationBatch.single(o))
    row = qp.layout.cbf.start + 1  # the obstacle's slot, after the neighbour
    grad = 2.0 * (np.array([0.0, 0.0]) - np.array([4.0, 0.5]))
    h = 16.25 - 4.0
    # a moving obstacle's row has the conservative rate α_r (it makes no room), not the agents' α
    assert ctl.params.alpha_robot != ctl.params.alpha
    assert qp.b[0, row] == pytest.approx(ctl.params.alpha_robot * h - grad @ np.array([-2.0, 0.0]))
    static = Observation(x=[0.0, 0.0], goal=[10.0, 0.0], radius=1.0, Q=0.0, obstacle_x=[[4.0, 0.5]],
                         obstacle_radius=[1.0])
    assert not np.allclose(ctl.command(static).u, one.u)


def test_squeezed_agent_relaxes_the_neighbour_row_more_than_the_intruder_row():
    """Trapped between a non-cooperative robot (firm, W = 1) and a cooperative neighbour: the least-violation
    command violates the neighbour's row FIRM_RATIO times more than the intruder's (both in length/s)."""
    from deadlock_cbf.fallback import FIRM_RATIO
    from deadlock_cbf.sensing import observe

    p = Params(alpha=0.7, gamma=1.3, margin=0.0)
    x = np.array([[0.0, 0.0], [2.05, 0.0], [-2.1, 0.0]])
    obs = observe(x, np.array([[0.0, 10.0], [-20.0, 0.0], [-2.1, 0.0]]), np.ones(3),
                  np.broadcast_to(np.eye(2), (3, 2, 2)).copy(), np.array([[0.0, 0.0], [-3.0, 0.0], [0, 0]]))
    obs.other_static[0, 0] = True  # agent 0's first slot: the intruder (agent 1)
    ctl = Controller("adaptive", p)
    cmd, qp = ctl.command_batch(obs)[0], ctl.build(obs)
    assert cmd.fallback
    rows = qp.A[0, qp.layout.cbf, :2]
    viol = (rows @ cmd.u - qp.b[0, qp.layout.cbf]) / np.linalg.norm(rows, axis=1)
    assert viol[0] > 0 and viol[1] > 0
    assert viol[1] == pytest.approx(FIRM_RATIO * viol[0], rel=1e-4)


def test_pressed_neighbour_makes_room():
    """A neighbour that broadcast "pressed" (its last command was a fallback) is sensed with full responsibility
    and the velocity it applied: an agent at its goal moves out of the way at that speed, where with the equal
    split it would not move."""
    from deadlock_cbf.sensing import gather, pressed_neighbours, sensed

    p = Params(alpha=0.6, gamma=1.7)
    x = np.array([[0.0, 0.0], [2.3, 0.0]])
    goals, radii = x.copy(), np.ones(2)
    nb, ob = sensed(x, radii, None, None, None)
    obs = gather(x, goals, radii, np.broadcast_to(np.eye(2), (2, 2, 2)).copy(), np.zeros((2, 2)), nb, ob)
    applied = np.array([[0.0, 0.0], [-1.5, 0.0]])
    ctl = Controller("adaptive", p)
    calm = ctl.command_batch(obs).u[0]
    assert np.linalg.norm(calm) < 1e-6
    pressed = pressed_neighbours(obs, nb, np.array([False, True]), applied)
    assert pressed.other_static[0, 0] and not pressed.other_static[1, 0]
    u = ctl.command_batch(pressed).u[0]
    h = 2.3**2 - 4.0
    # the whole barrier with the pressed agent's velocity: 2 (x0 - x1)·(u0 - u1) >= -α h
    assert 2.0 * (x[0] - x[1]) @ (u - applied[1]) >= -p.alpha * h - 1e-7
    assert u[0] < -1.0


def test_noise_and_intruder_squeeze_stays_safe():
    """The fault campaign's worst cell before the pressed broadcast: circle swap of 8, sensing noise 1 % of r and a
    robot heading straight to its goal; an agent is squeezed between it and a neighbour for ~60 steps (with fault seed
    4 and the waiting signal of before, agent 2 overlapped the intruder by 0.086 when the fallback relaxed every row
    alike, agent 1 by 0.047 with firm rows alone; with the pace-read waiting signal that squeeze is on fault seed 2).
    It happens with the CBF rate of then, α = 1, and — since session 35's gate on the activation range, which turns
    the agents later — with the default α = 3 too: in both the squeezed agent falls back and nobody overlaps."""
    from deadlock_cbf import preset

    faults = Faults(sensing_noise=0.02, noncooperative={3: "straight"}, seed=2)
    for alpha in (1.0, preset("roundabout").alpha):
        traj = simulate(builtin("circle-swap", 8).perturbed(4), Controller("adaptive", preset("roundabout").replace(
            margin=0.04, alpha=alpha)), steps=800, stop_when_settled=True, faults=faults)
        m = compute_metrics(traj)
        assert m["fallbacks"] > 0, alpha  # the squeeze this test is about happened
        assert m["collisions"] == 0, (alpha, m["min_separation"])
        assert m["all_reached"]


@pytest.mark.parametrize("scale", [0.05, 1.0, 20.0])
@pytest.mark.parametrize("seed", [3, 4])
def test_a_wedge_infeasible_by_round_off_keeps_its_own_command(scale, seed):
    """An agent in contact with three neighbours whose barrier normals span the plane, each overlapping by a relative
    5e-11 (a QP infeasible by round-off, as agents wedged at gaps of ±1e-12 are): the command is its own QP's — no
    fallback, the wedge held (u ≈ 0), the rotation rows intact — on the batch and one-robot paths, at any scale;
    the same wedge overlapping by a relative 1e-3 is a real conflict and still gets the least-violation fallback.
    The QP itself is infeasible to the solver before the loosening (so the test can fail)."""
    import oracle
    from conftest import random_params
    from deadlock_cbf import Observation, ObservationBatch
    from deadlock_cbf.solvers import INFEASIBLE, solve_batch

    rng = np.random.default_rng(seed)
    p = random_params(rng, "roundabout")
    r = scale * rng.uniform(0.6, 1.4)
    rj = scale * rng.uniform(0.6, 1.4, 3)
    turn = rng.uniform(0, 2 * np.pi)
    ang = turn + np.array([0.0, 2.1, 4.2]) + rng.uniform(-0.1, 0.1, 3)  # positively spanning
    dirs = np.stack([np.cos(ang), np.sin(ang)], axis=1)
    goal = 30.0 * scale * np.array([np.cos(turn + 1.0), np.sin(turn + 1.0)])
    for overlap, wedged in ((5e-11, True), (1e-3, False)):
        rsum = r + rj + p.margin * scale
        o = Observation(x=[0.0, 0.0], goal=goal, radius=r, Q=0.0, neighbor_x=dirs * (rsum * (1.0 - overlap))[:, None],
                        neighbor_radius=rj)
        for method in ("adaptive", "deadlock-resolution", "clf-cbf"):
            ctl = Controller(method, p.replace(margin=p.margin * scale))
            qp = ctl.build(ObservationBatch.single(o))
            assert solve_batch(qp).status[0] == INFEASIBLE, (overlap, method)
            for cmd in (ctl.command(o), ctl.command_batch(ObservationBatch.single(o))[0]):
                assert cmd.fallback != wedged, (overlap, method)
                if wedged:
                    assert np.isfinite(cmd.delta)
                    assert np.linalg.norm(cmd.u) <= 1e-6 * scale * p.gamma
            u, _, _, _, fb = oracle.commands(ctl.params, method, ObservationBatch.single(o))
            assert fb[0] != wedged
            np.testing.assert_allclose(u[0], cmd.u, atol=1e-6 * scale)
