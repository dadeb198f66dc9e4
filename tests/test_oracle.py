"""The compiled kernels build the QPs and commands of the readable NumPy oracle (tests/oracle.py), with random,
all-distinct parameter values, in 2D and 3D, with obstacles, input bounds and risk-weighted responsibility."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import oracle
from conftest import random_params, random_world
from deadlock_cbf import METHODS, Controller, Observation, ObservationBatch
from deadlock_cbf.sensing import observe


def _setup(seed: int, n: int, d: int, formulation: str, variant: int, method: str):
    rng = np.random.default_rng(seed)
    x, g, r, Q, u = random_world(rng, n, d)
    r = r * rng.uniform(0.8, 1.2, n)  # unequal radii
    obstacles = (np.array([[0.0] * (d - 1) + [9.0]]), np.array([1.5])) if variant % 2 else (None, None)
    if variant % 6 == 5:  # stalled agents beside a wall of discs: the obstacle-side turning sense (roundabout)
        u = u * rng.choice([0.0, 1e-3, 0.3], n)[:, None]
        ends = rng.uniform(-9, 9, (2, d))
        wall = ends[0] + np.linspace(0.0, 1.0, 24)[:, None] * (ends[1] - ends[0])
        keep = np.all(np.linalg.norm(wall[:, None] - x[None], axis=2) > r + 0.6 + 0.05, axis=1)
        obstacles = (wall[keep], np.full(int(keep.sum()), 0.6))
    if variant % 8 == 6:  # some agents at their goals beside waiting neighbours: give way (roundabout)
        at = rng.uniform(size=n) < 0.5
        g = np.where(at[:, None], x + rng.normal(0.0, 0.05, (n, d)) * r[:, None], g)
    fixed: dict = {}
    if variant % 3 == 0:
        fixed["u_max"] = float(rng.uniform(2.0, 5.0))
    if variant % 4 == 1:
        fixed["responsibility"] = "risk"
    if formulation == "roundabout" and variant % 7 == 3:
        fixed["clf_mode"] = "track"
    if formulation == "paper" and variant % 5 == 2:
        fixed["rotation_center"] = list(rng.uniform(-2, 2, d))
    p = random_params(rng, formulation, **fixed)
    ctl = Controller(method, p)
    waiting = rng.uniform(0.0, 1.0, n) * (rng.uniform(size=n) < 0.7) if variant % 2 == 0 else None
    obs = observe(x, g, r, Q, u, *obstacles, waiting=waiting)
    if p.responsibility == "risk":
        obs = observe(x, g, r, Q, u, *obstacles, risk=ctl.risk(obs), waiting=waiting)
    return ctl, obs


@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("formulation", ["paper", "roundabout"])
@given(seed=st.integers(0, 10**6), n=st.integers(1, 7), d=st.sampled_from([2, 3]), variant=st.integers(0, 59))
def test_kernel_rows_equal_oracle_rows(method, formulation, seed, n, d, variant):
    ctl, obs = _setup(seed, n, d, formulation, variant, method)
    qk, qo = ctl.build(obs), oracle.build(ctl.params, method, obs)
    np.testing.assert_array_equal(qk.present, qo.present)
    m = qk.present
    np.testing.assert_allclose(qk.A[m], qo.A[m], rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(qk.b[m], qo.b[m], rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(qk.H_diag, qo.H_diag, rtol=1e-12)
    np.testing.assert_allclose(qk.f, qo.f, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(qk.zeta, qo.zeta, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(qk.risk, qo.risk, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(ctl.risk(obs), oracle.risk(ctl.params, obs), rtol=1e-9, atol=1e-12)
    np.testing.assert_array_equal(qk.degenerate, qo.degenerate)


@pytest.mark.parametrize("formulation", ["paper", "roundabout"])
@given(seed=st.integers(0, 10**6), n=st.integers(1, 7), d=st.sampled_from([2, 3]), variant=st.integers(0, 59))
def test_commands_equal_oracle_commands(formulation, seed, n, d, variant):
    for method in METHODS:
        ctl, obs = _setup(seed, n, d, formulation, variant, method)
        fast = ctl.command_batch(obs)
        u, om, zeta, risk, fb = oracle.commands(ctl.params, method, obs)
        np.testing.assert_array_equal(fast.fallback, fb)
        np.testing.assert_allclose(fast.u, u, atol=1e-6)
        np.testing.assert_allclose(fast.omega, om, atol=1e-6)
        np.testing.assert_allclose(fast.zeta, zeta, atol=1e-12)


@pytest.mark.parametrize("formulation", ["paper", "roundabout"])
@given(seed=st.integers(0, 10**6), n=st.integers(1, 6), d=st.sampled_from([2, 3]), variant=st.integers(0, 59))
def test_one_robot_path_equals_batch(formulation, seed, n, d, variant):
    """Controller.command on each robot's own Observation gives the batch's command (same kernel)."""
    ctl, obs = _setup(seed, n, d, formulation, variant, "adaptive")
    batch = ctl.command_batch(obs)
    for i in range(n):
        kn = int((obs.mask[i] & ~obs.other_static[i]).sum())
        ko = int((obs.mask[i] & obs.other_static[i]).sum())
        sl, so = slice(0, kn), slice(obs.mask.shape[1] - ko if ko else 0, None)
        o = Observation(x=obs.x[i], goal=obs.goal[i], radius=obs.radius[i], Q=obs.Q[i], u_last=obs.u_last[i],
                        neighbor_x=obs.other_x[i, sl], neighbor_radius=obs.other_radius[i, sl],
                        neighbor_u=obs.other_u[i, sl],
                        neighbor_risk=obs.other_risk[i, sl] if ctl.params.responsibility == "risk" else None,
                        neighbor_waiting=obs.waiting_array()[i, sl] if kn and variant % 2 == 0 else None,
                        obstacle_x=obs.other_x[i, so] if ko else None,
                        obstacle_radius=obs.other_radius[i, so] if ko else None)
        cmd = ctl.command(o)
        np.testing.assert_allclose(cmd.u, batch.u[i], atol=1e-12)
        np.testing.assert_allclose(cmd.omega, batch.omega[i], atol=1e-12)
        assert cmd.zeta == pytest.approx(batch.zeta[i], abs=1e-14)


def test_stacked_observations_equal_world_observation():
    """ObservationBatch.from_observations (robots' own observations stacked) gives the simulator's commands."""
    rng = np.random.default_rng(4)
    x, g, r, Q, u = random_world(rng, 5, 2)
    g[:2] = x[:2]  # two agents at their goals, beside waiting neighbours
    wait = rng.uniform(0.2, 1.0, 5)
    ctl = Controller("adaptive", random_params(rng, "roundabout"))
    world = ctl.command_batch(observe(x, g, r, Q, u, waiting=wait))
    obs = [Observation(x=x[i], goal=g[i], radius=r[i], Q=Q[i], u_last=u[i], neighbor_x=np.delete(x, i, 0),
                       neighbor_radius=np.delete(r, i), neighbor_u=np.delete(u, i, 0),
                       neighbor_waiting=np.delete(wait, i)) for i in range(5)]
    stacked = ctl.command_batch(ObservationBatch.from_observations(obs))
    np.testing.assert_allclose(stacked.u, world.u, atol=1e-12)


@given(seed=st.integers(0, 10**6), n=st.integers(1, 9), d=st.sampled_from([2, 3]), walls=st.booleans(),
       capped=st.booleans())
def test_broadcast_waiting_equals_oracle(seed, n, d, walls, capped):
    """What each agent broadcasts as ``waiting``: no progress towards its goal (its broadcast velocity's component
    along the goal direction) while away from it (the goal gate), read against its pace ρ_i in the open and against
    the stall speed where an obstacle at rest is within 5 radii of it — each from what it senses."""
    from conftest import observed, waits

    rng = np.random.default_rng(seed)
    x, g, r, _, u = random_world(rng, n, d)
    u = u * rng.choice([0.0, 1e-2, 0.3, 1.0], n)[:, None]
    g = np.where((rng.uniform(size=n) < 0.3)[:, None], x, g)
    p = random_params(rng, "roundabout", u_max=rng.uniform(0.5, 3.0) if capped else None)
    ox = orad = ou = None
    if walls:  # posts beside some agents (confined), far from others; one of them drifting (a mover)
        ox = x[: max(1, n // 2)] + rng.choice([7.5, 30.0], (max(1, n // 2), 1)) * np.eye(d)[0]
        orad = rng.uniform(1.0, 2.0, len(ox))
        ou = np.zeros_like(ox)
        ou[0] = rng.normal(size=d) * rng.choice([0.0, 1.0])
    ctl = Controller("adaptive", p)
    got = waits(ctl, x, g, r, u, ox, orad, ou)
    Q = np.stack([np.eye(d)] * n)
    want = oracle.broadcast_waiting(p, observed(x, g, r, u, ox, orad, ou))
    np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-15)
    assert np.all((got >= 0.0) & (got <= 1.0))
    e = g - x
    side = np.stack([-e[:, 1], e[:, 0]], axis=1) if d == 2 else np.cross(e, rng.normal(size=(n, 3)))
    still = waits(ctl, x, g, r, np.zeros_like(u), ox, orad, ou)
    # sliding across the goal direction, or away from the goal, is no progress: as much waiting as standing still
    np.testing.assert_allclose(waits(ctl, x, g, r, side, ox, orad, ou), still, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(waits(ctl, x, g, r, -3.0 * e, ox, orad, ou), still, rtol=1e-12)
    assert np.all(waits(ctl, x, g, r, 3.0 * e, ox, orad, ou) <= still)
    assert Controller("adaptive", random_params(rng, "paper")).waiting(observe(x, g, r, Q, u)) is None


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 10**6), scale=st.sampled_from([0.1, 1.0, 4.0]), far=st.floats(4.0, 20.0))
def test_waiting_reads_progress_against_the_pace_in_the_open_and_the_stall_speed_where_confined(seed, scale, far):
    """An agent ``far`` radii from its goal creeping towards it at twice the stall speed νγr: in the open it waits
    (its pace is κ_p‖x − g‖, several times faster) — its parked neighbours make room; beside a wall (confined) it
    does not — a queue at a gap advances one agent at a time.  At its nominal speed (γ/2)‖x − g‖ it waits less
    than exp(−1/(2νκ_p)²) in the open; with a speed bound u_max the pace is capped at the speed it can reach."""
    from conftest import waits

    rng = np.random.default_rng(seed)
    p = random_params(rng, "roundabout", wait_pace=rng.uniform(0.8, 2.0))
    r = scale * rng.uniform(0.5, 1.5, 1)
    e = rng.normal(size=2)
    e /= np.linalg.norm(e)
    x, g = np.zeros((1, 2)), far * r[0] * e[None]
    creep = 2.0 * p.stall_speed * p.gamma * r[0] * e[None]
    wall = np.array([[-e[1], e[0]]]) * (r[0] + 2.0 * r[0] + 1.5 * r[0])  # surface 1.5 r beside it
    ctl = Controller("adaptive", p)
    gate = 1.0 - np.exp(-(far / p.wait_gate) ** 2)
    open_ = waits(ctl, x, g, r, creep)[0]
    pace = max(1.0, p.wait_pace * far)
    assert open_ == pytest.approx(np.exp(-(2.0 / pace) ** 2) * gate, rel=1e-12)
    beside = waits(ctl, x, g, r, creep, wall, np.array([2.0 * r[0]]))[0]
    assert beside == pytest.approx(np.exp(-4.0) * gate, rel=1e-12) and beside < open_
    away = waits(ctl, x, g, r, creep, wall * 10.0, np.array([2.0 * r[0]]))[0]  # a wall far off: in the open
    assert away == pytest.approx(open_, rel=1e-12)
    nominal = 0.5 * p.gamma * far * r[0] * e[None]
    assert waits(ctl, x, g, r, nominal)[0] <= np.exp(-1.0 / (2.0 * p.stall_speed * p.wait_pace) ** 2) + 1e-12
    u_max = 3.0 * p.stall_speed * p.gamma * r[0]  # a robot slower than its pace: progress read against its cap
    capped = waits(Controller("adaptive", p.replace(u_max=u_max)), x, g, r, creep)[0]
    cap = max(1.0, p.wait_pace * min(far, 2.0 * u_max / (p.gamma * r[0])))
    assert capped == pytest.approx(np.exp(-(2.0 / cap) ** 2) * gate, rel=1e-12)
    off = waits(Controller("adaptive", p.replace(wait_pace=0.0)), x, g, r, creep)[0]  # κ_p = 0: the stall speed
    assert off == pytest.approx(beside, rel=1e-12)


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 10**6), n=st.integers(2, 6), d=st.sampled_from([2, 3]))
def test_agents_with_robot_limits_use_their_own_cbf_rate(seed, n, d):
    """An agent with robot limit rows (a profile) has CBF rows and risk with α_r, the others with α, and every
    agent's rows against a moving obstacle α_r (roundabout): kernel rows (all but the limit rows) equal the
    oracle's, and the CBF bounds differ between the two rates."""
    rng = np.random.default_rng(seed)
    x, g, r, Q, u = random_world(rng, n, d)
    p = random_params(rng, "roundabout")
    ox = np.concatenate([x[:1] + 4.0 * r[0], x[:1] - 4.0 * r[0]])  # two obstacles near agent 0
    base = observe(x, g, r, Q, u, ox, np.array([0.5, 0.7]) * r[0])
    moving = base.other_static & base.mask
    moving[:, np.flatnonzero(moving.any(axis=0))[:1]] = False  # one obstacle stays still
    base = dataclasses.replace(base, other_u=np.where(moving[..., None], rng.normal(size=base.other_u.shape),
                                                      base.other_u))
    limited = rng.uniform(size=n) < 0.5
    limited[0] = True
    L = 3
    la = np.where(limited[:, None, None], rng.normal(size=(n, L, d)), 0.0)
    obs = dataclasses.replace(base, limit_A=la, limit_b=np.full((n, L), 50.0))
    ctl = Controller("adaptive", p)
    qk, qo, q1 = ctl.build(obs), oracle.build(p, "adaptive", obs), ctl.build(base)
    m = qo.present
    np.testing.assert_allclose(qk.A[:, :m.shape[1]][m], qo.A[m], rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(qk.b[:, :m.shape[1]][m], qo.b[m], rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(qk.risk, qo.risk, rtol=1e-9, atol=1e-12)
    lay = ctl.layout(obs.mask.shape[1], d)
    sensed = obs.mask[0]
    sensed = sensed & ~base.other_static[0]
    if sensed.any():  # agent 0's CBF bounds W α_r h against W α h without its limits (h > 0 in random worlds)
        ratio = qk.b[0, lay.cbf][sensed] / q1.b[0, lay.cbf][sensed]
        np.testing.assert_allclose(ratio, p.alpha_robot / p.alpha, rtol=1e-9)
