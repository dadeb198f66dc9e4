"""The sides of the default formulation in 2D (formulations/sense.py; docs/formulation.md rows *turning sense* and
*keep right*): which way an agent turns its goal, and the side it keeps of oncoming agents where it is confined."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import oracle
from conftest import random_params, waits
from deadlock_cbf import Controller, preset
from deadlock_cbf.builtins import builtin
from deadlock_cbf.classes import WALL_R
from deadlock_cbf.formulations.sense import CONFINED
from deadlock_cbf.metrics import compute_metrics
from deadlock_cbf.sensing import gather, observe, sensed
from deadlock_cbf.simulator import simulate

RESOLVING = ("deadlock-resolution", "adaptive")


def _run(sc, method, steps=3000):
    ctl = Controller(method, preset("roundabout").replace(**sc.params))
    return compute_metrics(simulate(sc, ctl, steps=steps, stop_when_settled=True))


def _turn(p, rng, scale, case):
    """ω_0 of agent 0 (always-on resolution, rotation closed, at rest) heading along a random direction towards a
    goal 6 radii away, in one of the turning-sense cases of docs/formulation.md (lengths × ``scale``; the margin m
    is a length of its own, added to every radius sum)."""
    L, m = scale, p.margin
    r0 = L * rng.uniform(0.7, 1.3)
    x, g, r, u = [np.zeros(2)], [np.array([6.0 * r0, 0.0])], [r0], [np.zeros(2)]
    ox, orad = [], []
    if case == "lane":  # a wall on its right, its way ahead open; an oncoming neighbour beside it on the left
        ro = L * WALL_R
        for s in np.arange(-6.0, 6.01, 0.6):
            ox.append([L * s, -(r0 + ro + m + 0.05 * L)])
            orad.append(ro)
        x.append(np.array([2.5 * L, r0 + L + m + 0.4 * L]))
        g.append(np.array([-20.0 * L, 2.0 * L]))
        r.append(L)
        u.append(np.array([-p.gamma * L, 0.0]))
    elif case == "post":  # a post in its way, a little right of its line
        ro = L * rng.uniform(0.4, 1.0)
        ox.append([r0 + ro + m + 0.05 * L, -0.3 * r0])
        orad.append(ro)
    else:  # "parked" / "moving": a neighbour in its way, and a post closing the side the common sense takes round it
        rj, ro = L * rng.uniform(0.8, 1.2), L * rng.uniform(0.4, 0.8)
        xj = np.array([r0 + rj + m + 0.05 * L, 0.1 * r0])
        x.append(xj)
        g.append(xj.copy() if case == "parked" else np.array([40.0 * L, 0.0]))
        r.append(rj)
        u.append(np.zeros(2) if case == "parked" else np.array([3.0 * p.stall_speed * p.gamma * rj, 0.0]))
        ox.append([0.5 * r0, -(r0 + ro + m + 0.1 * L)])
        orad.append(ro)
    phi = rng.uniform(-np.pi, np.pi)
    rot = np.array([[np.cos(phi), -np.sin(phi)], [np.sin(phi), np.cos(phi)]])
    x, g, ox, u = (np.asarray(a, dtype=float) @ rot.T for a in (x, g, ox, u))
    r, orad = np.asarray(r), np.asarray(orad)
    ctl = Controller("deadlock-resolution", p)
    obs = observe(x, g, r, np.stack([np.eye(2)] * len(x)), u, ox, orad, waiting=waits(ctl, x, g, r, u, ox, orad))
    cmd = ctl.command_batch(obs)
    _, omega, _, _, _ = oracle.commands(p, "deadlock-resolution", obs)  # the independent NumPy implementation
    np.testing.assert_allclose(cmd.omega[0], omega[0], atol=1e-6 * p.omega_max)
    return float(cmd.omega[0, 0]), float(cmd.zeta[0])


@settings(max_examples=20, deadline=None)
@given(seed=st.integers(0, 10**6), scale=st.sampled_from([0.1, 1.0, 3.0]),
       case=st.sampled_from(["lane", "post", "parked", "moving"]))
def test_obstacles_lead_the_turning_sense_only_where_they_close_the_way(seed, scale, case):
    """Turning sense (docs/formulation.md): stalled with a wall on its right and its way ahead open — a corridor's
    lane — an agent keeps the common sense (ω > 0; turning away from the wall would steer it into the oncoming
    lane); a post in its way, or a post closing the common-sense side of a parked agent in its way, turns it the
    other way round (ω < 0); if that agent moves, the common sense holds (ω ≥ 0: far from its goal the CLF row may
    hold the rotation shut, but it never opens the other way). Any heading, scale and parameters."""
    rng = np.random.default_rng(seed)
    p = random_params(rng, "roundabout")
    omega, zeta = _turn(p, rng, scale, case)
    assert zeta > 0.0
    if case in ("post", "parked"):
        assert omega < 0.0, (case, omega)
    else:
        assert omega >= -1e-9 * p.omega_max, (case, omega)


@pytest.mark.parametrize("seed", [34, 38, 46, 47])
def test_two_way_corridor_keeps_its_lanes(seed):
    """The liveness campaign's corridor instances where stalled agents beside a wall turned away from it into the
    oncoming lane (6.4–8.4× plain CLF-CBF's time when any nearby wall led the turning sense): both resolution
    methods get every agent home safely within 1.10× the time plain `clf-cbf` takes, which gets home here too."""
    sc = builtin("corridor", 8, seed)
    times = {}
    for method in ("clf-cbf", *RESOLVING):
        m = _run(sc, method)
        assert m["all_reached"] and m["collisions"] == 0 and m["fallbacks"] == 0, (method, m["final_distance"])
        times[method] = max(m["time_to_goal"])
    for method in RESOLVING:
        assert times[method] <= 1.10 * times["clf-cbf"], (method, times)


def _keep_right(p, rng, scale, walls, oncoming):
    """cross(e, u_0)/‖u_0‖ of agent 0 (rotation closed, at its nominal pace along a random heading e towards a goal
    4 radii away) with a neighbour straight ahead on its line, 1.3–2 radius sums away, coming towards it
    (``oncoming``) or standing; walls of discs on both sides, mirrored about its line, ``walls`` = "near" (within
    CONFINED radii), "far" (beyond), "moving" (near, its discs drifting along it), or none: the scene is symmetric
    about the line, so only the keep-right rule can turn the command off it. For every method."""
    L, m = scale, p.margin
    r0, rj = L * rng.uniform(0.7, 1.3), L * rng.uniform(0.7, 1.3)
    D = (r0 + rj + m) * rng.uniform(1.3, 2.0)
    x = np.array([[0.0, 0.0], [D, 0.0]])
    g = np.array([[4.0 * r0, 0.0], [-20.0 * L, 0.0]])
    r = np.array([r0, rj])
    u = np.array([[0.5 * p.gamma * r0, 0.0], [-rng.uniform(0.3, 1.2) * p.gamma * rj if oncoming else 0.0, 0.0]])
    ox = np.zeros((0, 2))
    if walls:
        lateral = r0 + L * WALL_R + (CONFINED + rng.uniform(0.1, 1.0)) * r0 if walls == "far" else \
            max(r0, rj) + L * WALL_R + m + L * rng.uniform(0.6, 1.2)
        s = np.arange(-6.0, 12.01, 0.6) * L
        ox = np.concatenate([np.stack([s, np.full_like(s, lateral)], 1), np.stack([s, np.full_like(s, -lateral)], 1)])
    phi = rng.uniform(-np.pi, np.pi)
    rot = np.array([[np.cos(phi), -np.sin(phi)], [np.sin(phi), np.cos(phi)]])
    x, g, u, ox = (a @ rot.T for a in (x, g, u, ox))
    e = rot[:, 0]
    sides = {}
    for method in ("clf-cbf", *RESOLVING):
        ctl = Controller(method, p)
        orad, Q = np.full(len(ox), L * WALL_R), np.stack([np.eye(2)] * 2)
        if walls == "moving":  # the wall's discs drift along it: movers, which do not confine
            ou = np.tile(0.1 * p.gamma * L * e, (len(ox), 1))
            obs = gather(x, g, r, Q, u, *sensed(x, r, None, ox, orad), ox, orad, obstacle_u=ou,
                         waiting=waits(ctl, x, g, r, u, ox, orad, ou))
        else:
            obs = observe(x, g, r, Q, u, ox if walls else None, orad if walls else None,
                          waiting=waits(ctl, x, g, r, u, ox if walls else None, orad if walls else None))
        u0 = ctl.command_batch(obs).u[0]
        np.testing.assert_allclose(u0, oracle.commands(p, method, obs)[0][0], atol=1e-6 * L)
        sides[method] = float(e[0] * u0[1] - e[1] * u0[0]) / float(np.linalg.norm(u0))
    return sides


@settings(max_examples=15, deadline=None)
@given(seed=st.integers(0, 10**6), scale=st.sampled_from([0.1, 1.0, 3.0]))
def test_confined_agents_keep_right_of_oncoming_ones(seed, scale):
    """Keep right (docs/formulation.md): between walls, with a neighbour coming towards it, an agent of either
    resolution method turns its command to the right of its way (clockwise); plain `clf-cbf` does not, and with the
    walls beyond CONFINED radii, moving (movers do not confine), in the open, or with the neighbour standing, no
    method does — any heading, scale
    and parameters."""
    rng = np.random.default_rng(seed)
    p = random_params(rng, "roundabout", u_max=None)
    for walls, oncoming in (("near", True), ("near", False), ("far", True), ("moving", True), (None, True)):
        sides = _keep_right(p, rng, scale, walls, oncoming)
        for method, side in sides.items():
            if walls == "near" and oncoming and method != "clf-cbf":
                assert side < -1e-3, (method, sides)
            else:
                assert abs(side) < 1e-9, (walls, oncoming, method, sides)


@pytest.mark.parametrize("seed", [111, 113, 114])
def test_long_two_way_corridor_takes_its_lanes_before_the_streams_meet(seed):
    """Two streams of 8 in a corridor (instances 101–115 of the larger sizes in docs/liveness.md, never in the
    suite): without keeping right, neither resolution method got every agent home here in 3000 steps (the lanes
    not formed when the streams met, three agents abreast against eight); keeping right where confined, both do,
    safely."""
    sc = builtin("corridor", 16, seed)
    for method in RESOLVING:
        m = _run(sc, method)
        assert m["all_reached"] and m["collisions"] == 0 and m["fallbacks"] == 0, (method, m["final_distance"])


def _queue_qp(p, rng, scale, walls, leader):
    """Agent 0's QP (resolution methods) and command (every method), moving at its nominal pace along a random
    heading towards a goal 6 radii away, with an agent straight ahead on its line: ``leader`` = "away" (1.3–2
    radius sums ahead, going the same way: a queue), "coming" (in contact, coming towards it faster than ½γr: o = 1);
    walls of discs on both sides within CONFINED radii (``walls``) or none."""
    L, m = scale, p.margin
    r0, rj = L * rng.uniform(0.7, 1.3), L * rng.uniform(0.7, 1.3)
    D = (r0 + rj + m) * (rng.uniform(1.3, 2.0) if leader == "away" else 1.0)
    x = np.array([[0.0, 0.0], [D, 0.0]])
    g = np.array([[6.0 * r0, 0.0], [30.0 * L if leader == "away" else -30.0 * L, 0.0]])
    u = np.array([[0.5 * p.gamma * r0, 0.0],
                  [(1.0 if leader == "away" else -1.0) * rng.uniform(0.6, 1.2) * p.gamma * rj, 0.0]])
    r = np.array([r0, rj])
    ox = np.zeros((0, 2))
    if walls:
        lateral = max(r0, rj) + L * WALL_R + m + L * rng.uniform(0.6, 1.2)
        s = np.arange(-6.0, 12.01, 0.6) * L
        ox = np.concatenate([np.stack([s, np.full_like(s, lateral)], 1), np.stack([s, np.full_like(s, -lateral)], 1)])
    phi = rng.uniform(-np.pi, np.pi)
    rot = np.array([[np.cos(phi), -np.sin(phi)], [np.sin(phi), np.cos(phi)]])
    x, g, u, ox = (a @ rot.T for a in (x, g, u, ox))
    orad, Q = np.full(len(ox), L * WALL_R), np.stack([np.eye(2)] * 2)
    out = {}
    for method in ("clf-cbf", *RESOLVING):
        ctl = Controller(method, p)
        obs = observe(x, g, r, Q, u, ox if walls else None, orad if walls else None,
                      waiting=waits(ctl, x, g, r, u, ox if walls else None, orad if walls else None))
        qp = ctl.build(obs)
        out[method] = (ctl.command_batch(obs).u[0], np.where(qp.present[0], qp.b[0], 0.0), qp.f[0])
    return out


@settings(max_examples=15, deadline=None)
@given(seed=st.integers(0, 10**6), scale=st.sampled_from([0.1, 1.0, 3.0]))
def test_theta_queue_bounds_the_rotation_of_a_queue_in_a_passage_only(seed, scale):
    """``theta_queue`` (docs/formulation.md, *wedge escape*): between walls, behind an agent that goes its way,
    the resolution methods' rotation is bounded by θ_q instead of θ_max (its QP's rotation rows and nominal rate
    change); with the agent ahead coming towards it in contact (o = 1), or in the open, the QP is the one without
    it; plain `clf-cbf` commands the same either way — any heading, scale and parameters."""
    rng = np.random.default_rng(seed)
    p_on = random_params(rng, "roundabout", u_max=None)
    p_off = p_on.replace(theta_queue=None)
    for walls, leader in (("near", "away"), ("near", "coming"), (None, "away")):
        state = rng.bit_generator.state
        on = _queue_qp(p_on, rng, scale, walls, leader)
        rng.bit_generator.state = state  # the same scene without the rule
        off = _queue_qp(p_off, rng, scale, walls, leader)
        np.testing.assert_array_equal(on["clf-cbf"][0], off["clf-cbf"][0])
        for method in RESOLVING:
            same = np.array_equal(on[method][1], off[method][1]) and np.array_equal(on[method][2], off[method][2])
            assert same == (walls is None or leader == "coming"), (walls, leader, method)


@settings(max_examples=10, deadline=None)
@given(seed=st.integers(0, 10**6), above=st.floats(1.0, 3.0))
def test_theta_queue_at_or_above_theta_max_is_the_rule_off(seed, above):
    """θ_q ≥ θ_max bounds no rotation further (``theta_max`` can be set below the default θ_q without an error):
    the QP behind a leader between walls is the one with ``theta_queue=None``."""
    rng = np.random.default_rng(seed)
    p_off = random_params(rng, "roundabout", u_max=None).replace(theta_queue=None)
    p_high = p_off.replace(theta_queue=p_off.theta_max * above)
    state = rng.bit_generator.state
    high = _queue_qp(p_high, rng, 1.0, "near", "away")
    rng.bit_generator.state = state
    off = _queue_qp(p_off, rng, 1.0, "near", "away")
    for method in ("clf-cbf", *RESOLVING):
        for a, b in zip(high[method], off[method]):
            np.testing.assert_array_equal(a, b)


def test_theta_queue_not_positive_is_a_clear_error():
    from deadlock_cbf import InvalidParameterError

    with pytest.raises(InvalidParameterError, match="theta_queue must be > 0"):
        preset("roundabout").replace(theta_queue=0.0)
    with pytest.raises(InvalidParameterError, match="theta_queue must be > 0"):
        preset("roundabout").replace(theta_queue=-0.5)
