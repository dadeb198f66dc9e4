"""The default (roundabout) formulation: deadlock-free in fact, scale-free, and plain CLF when far apart."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from deadlock_cbf import METHODS, Controller, preset
from deadlock_cbf.builtins import builtin
from deadlock_cbf.metrics import compute_metrics
from deadlock_cbf.scenarios import Scenario, ScenarioError
from deadlock_cbf.simulator import simulate

RESOLVING = ("deadlock-resolution", "adaptive")


def _run(sc, method, steps=1500, **kw):
    traj = simulate(sc, Controller(method, preset("roundabout").replace(**kw)), steps=steps, stop_when_settled=True)
    return traj, compute_metrics(traj)


@pytest.mark.parametrize("method", RESOLVING)
@pytest.mark.parametrize(
    "name, n", [("paper-swap", None), ("circle-swap", 2), ("circle-swap", 3), ("circle-swap", 6),
                ("circle-swap", 8), ("obstacle-swap", None), ("single-obstacle", None), ("head-on", None),
                ("sphere-swap", 6)],
)
def test_exactly_symmetric_cases_are_resolved(name, n, method):
    _, m = _run(builtin(name, n), method)
    assert m["all_reached"], m["final_distance"]
    assert m["collisions"] == 0 and m["fallbacks"] == 0


@pytest.mark.parametrize("method", RESOLVING)
@pytest.mark.parametrize("n, seed", [(4, 1), (5, 2), (7, 3), (10, 4), (12, 5)])
def test_seeded_circle_swaps_are_resolved(n, seed, method):
    _, m = _run(builtin("circle-swap", n).perturbed(seed), method)
    assert m["all_reached"] and m["collisions"] == 0


def test_far_apart_agents_move_as_plain_clf():
    sc = builtin("far-lanes", 3)
    ta, ma = _run(sc, "adaptive")
    tc, mc = _run(sc, "clf-cbf")
    assert np.max(ta.zeta) < 1e-3
    np.testing.assert_allclose(ta.x, tc.x, atol=1e-6)
    assert max(ma["path_ratio"]) < 1.001 and ma["time_to_goal"] == mc["time_to_goal"]


def test_scale_free_metres_match_authors_units():
    """Lengths × 0.1 (metres) give the same motion × 0.1 with the same default parameters.

    The closed loop is chaotic in crowds (round-off differences grow ~10× per 10 steps here), so the trajectories
    are compared exactly over the first 60 steps and by outcome over the whole run.
    """
    sc = builtin("circle-swap", 5).perturbed(7)
    big = simulate(sc, Controller("adaptive"), steps=60)
    small = simulate(sc.scaled(0.1), Controller("adaptive"), steps=60)
    np.testing.assert_allclose(small.x, 0.1 * big.x, atol=1e-6)
    np.testing.assert_allclose(small.zeta, big.zeta, atol=1e-6)
    for scale in (1.0, 0.1, 10.0):
        _, m = _run(sc.scaled(scale), "adaptive")
        assert m["all_reached"] and m["collisions"] == 0, scale


def test_rotation_state_stays_bounded():
    """Among agents only (no obstacles) every agent turns the common sense: 0 ≤ θ ≤ θ_esc; beside walls the
    obstacle-side sense may make θ negative in 2D, still |θ| ≤ θ_esc."""
    p = preset("roundabout")
    traj = simulate(builtin("circle-swap", 8).perturbed(2), Controller("adaptive"), steps=400)
    assert traj.theta is not None
    assert traj.theta.min() >= -1e-9 and traj.theta.max() <= p.escape_angle + 1e-9
    sc = builtin("gap", 3, 2)
    traj = simulate(sc, Controller("adaptive", p.replace(**sc.params)), steps=400)
    assert np.abs(traj.theta).max() <= p.escape_angle + 1e-9


def _crossing_heights(traj) -> np.ndarray:
    """y of each agent where its path crosses x = 0 (the wall of the gap scenarios), NaN if it never does."""
    x = traj.x
    out = np.full(x.shape[1], np.nan)
    for i in range(x.shape[1]):
        k = np.nonzero(np.diff(np.sign(x[:, i, 0])) != 0)[0]
        if len(k):
            out[i] = x[k[0], i, 1]
    return out


@settings(max_examples=8, deadline=None)
@given(x0=st.floats(-6.0, -2.5), y0=st.floats(2.5, 9.0), gy=st.floats(-0.5, 0.5), side=st.sampled_from([-1, 1]),
       scale=st.sampled_from([0.1, 1.0, 3.0]))
def test_alone_beside_a_wall_it_goes_through_the_gap(x0, y0, gy, side, scale):
    """One agent whose straight line to the goal ends on a wall beside a one-agent gap: plain CLF-CBF stops at the
    gap's edge disc (a convex corner, the goal straight behind it); both resolution methods turn the goal to the
    side away from the wall and pass through the gap, either side, at any scale."""
    from deadlock_cbf.classes import PARAMS, WALL_R, wall

    half = 1.3 + WALL_R
    ox = np.concatenate([wall([0.0, half], [0.0, 40.0]), wall([0.0, -half], [0.0, -40.0])])
    sc = Scenario(name="wall", starts=np.array([[x0, side * y0]]), goals=np.array([[6.0, gy]]), radii=np.ones(1),
                  obstacles_x=ox, obstacles_r=np.full(len(ox), WALL_R), steps=1500, params=dict(PARAMS))
    sc = sc.scaled(scale)
    for method in RESOLVING:
        traj, m = _run(sc, method, **sc.params)
        assert m["all_reached"] and m["collisions"] == 0 and m["fallbacks"] == 0, (method, m["final_distance"])
        assert abs(_crossing_heights(traj)[0]) < 0.3 * scale + 1e-9, method


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_head_on_through_a_one_agent_gap(seed):
    """Two agents from both sides of a one-agent gap (the issue's case where `adaptive` deadlocked): both
    resolution methods bring both through the gap itself (not round the wall's end), safely, without fallbacks."""
    sc = builtin("gap", 2, seed)
    for method in RESOLVING:
        traj, m = _run(sc, method, steps=1200, **sc.params)
        assert m["all_reached"] and m["collisions"] == 0 and m["fallbacks"] == 0, (method, m["final_distance"])
        assert np.all(np.abs(_crossing_heights(traj)) < 0.3), method


def _random_scenario(seed: int, n: int, n_obs: int) -> Scenario:
    rng = np.random.default_rng(seed)
    r = rng.uniform(0.5, 2.0, n)
    side = 12.0 * np.sqrt(n) * r.max()

    def spread(k: int, rad: np.ndarray, taken: list[tuple[np.ndarray, float]]) -> np.ndarray:
        pts = []
        for _ in range(10_000):
            if len(pts) == k:
                break
            p_ = rng.uniform(-side / 2, side / 2, 2)
            ri = rad[len(pts)]
            if all(np.linalg.norm(p_ - q) > 3.0 * (ri + rq) for q, rq in taken):
                pts.append(p_)
                taken.append((p_, ri))
        if len(pts) < k:
            raise ScenarioError("could not place the discs")
        return np.array(pts)

    obs_r = rng.uniform(0.5, 3.0, n_obs)
    obstacles = spread(n_obs, obs_r, []) if n_obs else np.zeros((0, 2))
    starts = spread(n, r, [(o, ro) for o, ro in zip(obstacles, obs_r)])
    goals = spread(n, r, [(o, ro) for o, ro in zip(obstacles, obs_r)])
    return Scenario(name="random", starts=starts, goals=goals, radii=r, obstacles_x=obstacles, obstacles_r=obs_r,
                    steps=1500)


@settings(max_examples=12, deadline=None)
@given(seed=st.integers(0, 10**6), n=st.integers(1, 8), n_obs=st.integers(0, 3))
def test_random_scenarios_safe_and_resolved(seed, n, n_obs):
    try:
        sc = _random_scenario(seed, n, n_obs)
    except ScenarioError:
        return
    for method in METHODS:
        for pname in ("roundabout", "paper"):
            steps = 1500 if pname == "roundabout" and method in RESOLVING else 300
            traj = simulate(sc, Controller(method, preset(pname)), steps=steps, stop_when_settled=True)
            m = compute_metrics(traj)
            assert m["collisions"] == 0, (method, pname, m["min_separation"])
            if pname == "roundabout" and method in RESOLVING:
                assert m["all_reached"], (method, m["final_distance"])


def test_unicycle_obstacle_swap_in_metres():
    sc = builtin("obstacle-swap").scaled(0.1)
    _, m = _run(sc, "adaptive")
    assert m["all_reached"] and m["collisions"] == 0


def test_obstacle_swap_with_single_integrators():
    sc = dataclasses.replace(builtin("obstacle-swap"), dynamics="single_integrator", headings=None)
    for method in RESOLVING:
        _, m = _run(sc, method)
        assert m["all_reached"] and m["collisions"] == 0


@given(seed=st.integers(0, 10**6), scale=st.sampled_from([0.1, 1.0, 3.0]), gap=st.floats(0.0, 0.3))
def test_an_agent_at_its_goal_gives_way_to_a_waiting_neighbour(seed, scale, gap):
    """Agent 0 sits at its goal next to agent 1, stalled far from its own: 1 broadcasts waiting s_1 = its stall
    factor, and 0's gate reopens to w_01 · s_1 — always-on resolution gets ζ_0 = w_01 · max(gate_0, w_01 s_1) and
    0 turns its goal (ω_0 > 0) and moves it away from 1 (it steps away); without the broadcast 0 holds its place
    (ζ_0 = 0, ω_0 = 0, u_0 = 0)."""
    from conftest import random_params, waits
    from deadlock_cbf.sensing import observe

    rng = np.random.default_rng(seed)
    p = random_params(rng, "roundabout")
    r = scale * rng.uniform(0.5, 1.5, 2)
    e = rng.normal(size=2)
    e /= np.linalg.norm(e)
    x0 = scale * rng.normal(size=2)
    rsum = r.sum() + p.margin  # the margin is a length added to every radius sum
    x = np.array([x0, x0 + e * rsum * (1.0 + gap)])
    g = np.array([x0, x0 - 12.0 * rsum * e])  # 1's goal lies behind 0
    Q, u = np.stack([np.eye(2)] * 2), np.zeros((2, 2))
    ctl = Controller("deadlock-resolution", p)
    s = waits(ctl, x, g, r, u)
    assert s[0] == 0.0 and s[1] == pytest.approx(1.0, abs=1e-3)
    h = float(np.sum((x[0] - x[1]) ** 2) - rsum ** 2)
    w = np.exp(-max(h / rsum ** 2, 0.0))
    held, giving = ctl.command_batch(observe(x, g, r, Q, u)), ctl.command_batch(observe(x, g, r, Q, u, waiting=s))
    assert held.zeta[0] == 0.0 and held.omega[0, 0] == 0.0
    assert giving.zeta[0] == pytest.approx(w * w * s[1], rel=1e-9)
    assert giving.omega[0, 0] > 0.0
    adaptive = Controller("adaptive", p).command_batch(observe(x, g, r, Q, u, waiting=s))
    assert adaptive.zeta[0] > 0.0
    # make room: both resolution methods step away from the waiting neighbour; without the broadcast 0 stays;
    # plain clf-cbf ignores the broadcast
    assert np.all(held.u[0] == 0.0)
    for cmd in (giving, adaptive):
        assert cmd.u[0] @ -e > 0.1 * p.gamma * r[0]
    plain = Controller("clf-cbf", p).command_batch(observe(x, g, r, Q, u, waiting=s))
    assert np.all(plain.u[0] == 0.0)


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 10**6), scale=st.sampled_from([0.1, 1.0, 3.0]), gap=st.floats(0.0, 1e-4),
       d=st.sampled_from([2, 3]))
def test_of_two_agents_frozen_face_to_face_the_one_behind_in_the_order_backs_away(seed, scale, gap, d):
    """Two agents stalled face to face in contact (as the CBF leaves a frozen pair), far from their goals (each goal
    behind the other): both broadcast waiting ≈ 1;
    with the broadcast the agent behind in the common order π(x) = cᵀx backs away from the other (its velocity has
    a component away from it), the one ahead does not; without the broadcast neither backs away, and plain clf-cbf
    ignores the broadcast."""
    from conftest import random_params, waits
    from deadlock_cbf.sensing import observe
    from oracle import PRIORITY

    rng = np.random.default_rng(seed)
    p = random_params(rng, "roundabout")
    r = scale * rng.uniform(0.5, 1.5, 2)
    e = rng.normal(size=d)
    e /= np.linalg.norm(e)
    x0 = scale * rng.normal(size=d)
    rsum = r.sum() + p.margin
    x = np.array([x0, x0 + e * rsum * (1.0 + gap)])
    g = np.array([x0 + 12.0 * rsum * e, x0 - 11.0 * rsum * e])  # each goal lies behind the other
    Q, u = np.stack([np.eye(d)] * 2), np.zeros((2, d))
    s = waits(Controller("adaptive", p), x, g, r, u)
    assert np.all(s > 0.99)
    behind = int(np.argmin(x @ PRIORITY[d]))
    away = (x[behind] - x[1 - behind]) / np.linalg.norm(x[behind] - x[1 - behind])
    for method in RESOLVING:
        ctl = Controller(method, p)
        yielding = ctl.command_batch(observe(x, g, r, Q, u, waiting=s)).u
        assert yielding[behind] @ away > 0.1 * p.gamma * r[behind]
        assert yielding[1 - behind] @ -away <= 1e-9 * scale
        held = ctl.command_batch(observe(x, g, r, Q, u)).u
        assert held[behind] @ away <= 1e-9 * scale and held[1 - behind] @ -away <= 1e-9 * scale
    plain = Controller("clf-cbf", p)
    assert np.allclose(plain.command_batch(observe(x, g, r, Q, u, waiting=s)).u,
                       plain.command_batch(observe(x, g, r, Q, u)).u, atol=1e-12)


@settings(max_examples=15, deadline=None)
@given(seed=st.integers(0, 10**6), n=st.integers(2, 12), spacing=st.floats(2.05, 3.0))
def test_a_crowd_settled_at_its_goals_stays_put(seed, n, spacing):
    """Giving way is triggered only by a neighbour that waits away from its goal: agents standing at their goals,
    however tightly packed, broadcast waiting = 0 and none of them moves."""
    rng = np.random.default_rng(seed)
    side = int(np.ceil(np.sqrt(n)))
    cells = rng.permutation(side * side)[:n]
    r = rng.uniform(0.8, 1.0, n)
    x = np.stack([cells % side, cells // side], axis=1) * spacing + rng.uniform(-0.02, 0.02, (n, 2))
    sc = Scenario(name="settled", starts=x, goals=x.copy(), radii=r, steps=60)
    from conftest import random_params, waits

    p = random_params(rng, "roundabout", margin=0.0)
    for method in ("adaptive", "deadlock-resolution"):
        ctl = Controller(method, p)
        assert np.all(waits(ctl, x, x, r, np.zeros_like(x)) == 0.0)
        traj = simulate(sc, ctl)
        assert np.max(np.abs(traj.x - x[None])) == 0.0
        assert np.all(traj.zeta == 0.0)


@settings(max_examples=10, deadline=None)
@given(seed=st.integers(0, 10**6), scale=st.sampled_from([0.1, 1.0, 3.0]), speed=st.floats(0.0, 2.0))
def test_in_3d_the_goal_turns_only_for_an_agent_that_waits(seed, scale, speed):
    """docs/formulation.md, *only where it waits (3D)* and *indicator*: two agents closing head-on in contact range,
    at ``speed`` × their nominal pace. In 3D ζ is its 2D value at the activation range λ = 1 (contact range) times the
    agent's own broadcast waiting_i, for both resolution methods: 0 for an agent that makes progress fast. In 2D
    ``adaptive`` reads the wide range λ only for an agent that waits: ζ_2D(λ) = max(ζ_2D(1), ζ_3D(λ))."""
    from conftest import observed, random_params, waits

    rng = np.random.default_rng(seed)
    wide = random_params(rng, "roundabout", u_max=None)
    contact = dataclasses.replace(wide, activation_range=1.0)
    r = scale * rng.uniform(0.8, 1.2, 2)
    turn = rng.uniform(0, 2 * np.pi)
    axis = np.array([np.cos(turn), np.sin(turn)])
    gap = 0.05 * r.sum()
    x = np.stack([-(r[0] + gap / 2) * axis, (r[1] + gap / 2) * axis])
    goals = np.stack([20 * scale * axis, -20 * scale * axis])
    pace = 0.5 * wide.gamma * np.linalg.norm(goals - x, axis=1)[:, None]  # (γ/2)‖x − g‖, the nominal speed
    u = speed * pace * np.stack([axis, -axis])
    lift = lambda a: np.concatenate([a, np.zeros((2, 1))], axis=1)  # noqa: E731  the same pair in the plane z = 0
    for method in RESOLVING:
        zeta = {}
        for name, p in (("wide", wide), ("contact", contact)):
            ctl = Controller(method, p)
            zeta[name, 2] = ctl.command_batch(observed(x, goals, r, u)).zeta
            zeta[name, 3] = ctl.command_batch(observed(lift(x), lift(goals), r, lift(u))).zeta
        wait = waits(ctl, lift(x), lift(goals), r, lift(u))
        assert np.all(zeta["contact", 2] > 0.5), (method, zeta)
        np.testing.assert_allclose(zeta["contact", 3], zeta["contact", 2] * wait, rtol=1e-9, atol=1e-12,
                                   err_msg=method)
        if method == "adaptive":
            np.testing.assert_allclose(zeta["wide", 2], np.maximum(zeta["contact", 2], zeta["wide", 3]), rtol=1e-9,
                                       atol=1e-12)
        else:  # always on: no activation range
            np.testing.assert_allclose(zeta["wide", 2], zeta["contact", 2], rtol=1e-12)
            np.testing.assert_allclose(zeta["wide", 3], zeta["contact", 3], rtol=1e-12)
        if speed == 0.0:
            np.testing.assert_allclose(wait, 1.0 - np.exp(-np.sum((x - goals) ** 2, axis=1)
                                                          / (wide.wait_gate * r) ** 2), rtol=1e-9)
