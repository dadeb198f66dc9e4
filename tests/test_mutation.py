"""Mutation check: perturb each parameter in turn by a few percent; the library's output must change, and exactly
as the readable oracle (tests/oracle.py) predicts.  A parameter the kernels do not read, or read in the place of
another, fails here (e.g. γ and α swapped inside a kernel)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

import oracle
from conftest import random_params, random_world, waits
from deadlock_cbf import METHODS, Controller, Params
from deadlock_cbf.formulations import COMMON_PARAMETERS, FORMULATIONS
from deadlock_cbf.rotation import initial_rotation, rot2
from deadlock_cbf.sensing import observe
from deadlock_cbf.simulator import initial_state

#: parameters whose effect is not on one step's commands, each with its own probe below
_STATE = {"theta0", "risk_tau", "sensing_radius", "route", "detour_after"}  # route, detour_after: the simulator's
#: (tests/test_routing.py, tests/test_detour.py)
_DISCRETE = {"formulation", "responsibility", "clf_mode"}
_PLANAR = {"theta_queue"}  # read only in 2D (the queue's bound: the turning sense and keep right are 2D)
#: the other value of each discrete parameter (from the default)
_SWITCHED = {"responsibility": "risk", "clf_mode": "track"}


def _world(seed: int, d: int):
    rng = np.random.default_rng(seed)
    x, g, r, Q, u = random_world(rng, 6, d)
    r = r * rng.uniform(0.8, 1.2, 6)
    u[::2] *= 0.02  # slow agents: the stall terms of the roundabout matter
    g[1] = x[1] + 0.5 * (g[1] - x[1]) / np.linalg.norm(g[1] - x[1])  # one agent near its goal: the goal gate
    # an overlapping pair far away: with |u| ≤ u_max their QPs are infeasible, so the fallback (ω_c) is probed
    far = np.zeros((2, d))
    far[:, 0] = [60.0, 61.0]
    x, g = np.concatenate([x, far]), np.concatenate([g, far[::-1] + 5.0])
    creep = np.zeros((2, d))
    creep[:, 0] = 0.2  # creeping towards their goals in the open: the pace of the waiting signal is probed
    r, Q, u = np.concatenate([r, [2.0, 2.0]]), np.concatenate([Q, Q[:2]]), np.concatenate([u, creep])
    obst = (np.array([[0.0] * (d - 1) + [9.0]]), np.array([1.5]))
    return x, g, r, Q, u, obst, rng


#: robot limit rows (loose: never active) for agents 0 and 3, so that what reads a profile (α_r) is probed too
_LIMITED, _L = (0, 3), 3


def _limited(obs):
    n, d = obs.x.shape
    la = np.zeros((n, _L, d))
    la[list(_LIMITED)] = np.random.default_rng(5).normal(size=(len(_LIMITED), _L, d))
    return dataclasses.replace(obs, limit_A=la, limit_b=np.full((n, _L), 50.0))


def _signature(p: Params, world, use_oracle: bool) -> np.ndarray:
    x, g, r, Q, u, obst, _ = world
    parts = []
    for method in METHODS:
        ctl = Controller(method, p)
        # what each agent broadcasts as waiting (give way, yield): read by the neighbours' rows
        wait = waits(ctl, x, g, r, u, *obst)
        if wait is not None and use_oracle:
            wait = oracle.broadcast_waiting(p, observe(x, g, r, Q, u, *obst))
        obs = _limited(observe(x, g, r, Q, u, *obst, waiting=wait))
        risk = oracle.risk(p, obs) if use_oracle else ctl.risk(obs)
        obs = _limited(observe(x, g, r, Q, u, *obst, risk=risk, waiting=wait))
        if use_oracle:
            cu, om, zeta, R, fb = oracle.commands(p, method, obs)
            qp = oracle.build(p, method, obs)
        else:
            cmd = ctl.command_batch(obs)
            cu, om, zeta, R, fb, qp = cmd.u, cmd.omega, cmd.zeta, cmd.risk, cmd.fallback, ctl.build(obs)
            # the oracle has no limit rows: compare the rows before them
            qp = dataclasses.replace(qp, A=qp.A[:, :-_L], b=qp.b[:, :-_L], present=qp.present[:, :-_L])
        rows = np.where(qp.present[..., None], qp.A, 0.0), np.where(qp.present, qp.b, 0.0)
        parts += [cu, om, zeta, np.where(np.isfinite(R), R, 0.0), fb, qp.present, *rows, qp.H_diag, qp.f, risk]
        if wait is not None:
            parts.append(wait)
    return np.concatenate([np.asarray(v, dtype=float).ravel() for v in parts])


def _perturbed(p: Params, name: str) -> Params:
    v = getattr(p, name)
    if name == "rotation_center":
        return p.replace(rotation_center=[c * 1.03 + 0.05 for c in v])
    if v == 0.0:  # e.g. margin: a few percent of nothing is nothing
        return p.replace(**{name: 0.05})
    if name == "escape_angle":
        return p.replace(escape_angle=max(p.theta_max, v * 0.97))
    return p.replace(**{name: v * 1.03})


def _base(formulation: str, d: int, name: str, world) -> Params:
    rng = world[-1]
    fixed: dict = {"u_max": 3.0, "responsibility": "risk"}
    if formulation == "paper":
        fixed["rotation_center"] = list(rng.uniform(-2, 2, d))
    p = random_params(rng, formulation, **fixed)
    x, g, r, Q, u, obst, _ = world
    R = oracle.risk(p, observe(x, g, r, Q, u, *obst))
    p = p.replace(c=float(R[0]) - 1.0 / p.steepness)  # ζ_0 = σ(t(R_0 − c)) = σ(1): away from saturation
    if name in ("psi_min", "zeta_min"):  # thresholds: put the base value at a realized ψ / ζ
        x, g, r, Q, u, obst, _ = world
        obs = observe(x, g, r, Q, u, *obst)
        if name == "psi_min":
            rsum = obs.radius[:, None] + obs.other_radius + p.margin
            h = np.sum((obs.x[:, None] - obs.other_x) ** 2, -1) - rsum**2
            vals = np.exp(-((h / p.psi_width) ** 2))[obs.mask]
            vals = vals[(vals > 1e-6) & (vals < 0.9)]
        else:
            vals = oracle.paper_build(p, "adaptive", obs).zeta
            vals = vals[(vals > 1e-6) & (vals < 0.9)]
        assert vals.size, f"no {name} threshold to probe"
        p = p.replace(**{name: float(np.sort(vals)[vals.size // 2]) * 0.99})  # just below a realized value
    return p


@pytest.mark.parametrize("d", [2, 3])
@pytest.mark.parametrize("formulation", ["paper", "roundabout"])
def test_every_parameter_is_read_where_the_oracle_reads_it(formulation, d):
    names = [n for n in (*COMMON_PARAMETERS, *FORMULATIONS[formulation].parameters)
             if n not in _STATE | _DISCRETE and not (d == 3 and n in _PLANAR)]
    for name in names:
        world = _world(11 + d, d)
        p = _base(formulation, d, name, world)
        q = _perturbed(p, name)
        lib_p, lib_q = _signature(p, world, False), _signature(q, world, False)
        np.testing.assert_allclose(lib_q, _signature(q, world, True), atol=1e-6, rtol=1e-7,
                                   err_msg=f"{formulation}: {name} perturbed, library differs from the oracle")
        assert np.max(np.abs(lib_q - lib_p)) > 1e-9, f"{formulation}: {name} changed nothing (never read?)"


@pytest.mark.parametrize("name", sorted(_DISCRETE - {"formulation"}))
def test_discrete_switch_changes_commands(name):
    world = _world(3, 2)
    p = random_params(world[-1], "roundabout", u_max=3.0)
    q = p.replace(**{name: _SWITCHED[name]})
    a, b = _signature(p, world, False), _signature(q, world, False)
    np.testing.assert_allclose(b, _signature(q, world, True), atol=1e-6, rtol=1e-7)
    assert np.max(np.abs(a - b)) > 1e-9


def test_state_parameters():
    """θ₀ sets the paper's initial rotation; τ filters the broadcast velocity; r_s decides what is sensed."""
    from deadlock_cbf.builtins import builtin

    rng = np.random.default_rng(5)
    p = random_params(rng, "paper")
    for th in (p.theta0, p.theta0 * 1.03):
        st = initial_state(builtin("paper-swap"), Controller("adaptive", p.replace(theta0=th)))
        np.testing.assert_allclose(st.Q, initial_rotation(th, 2, 4))
        np.testing.assert_allclose(st.Q, rot2(np.full(4, th)))
    r = random_params(rng, "roundabout")
    prev, u = rng.normal(size=(5, 2)), rng.normal(size=(5, 2))
    for tau in (r.risk_tau, r.risk_tau * 1.03):
        out = Controller("adaptive", r.replace(risk_tau=tau)).broadcast_velocity(prev, u, 0.05)
        np.testing.assert_allclose(out, prev + (1 - math.exp(-0.05 / tau)) * (u - prev), rtol=1e-14)
    x = rng.uniform(-20, 20, (40, 2))
    radius = rng.uniform(0.5, 1.5, 40)
    for rs in (4.0, 4.0 * 1.03, 7.0):
        obs = observe(x, x, radius, np.broadcast_to(np.eye(2), (40, 2, 2)), np.zeros((40, 2)), sensing_radius=rs)
        dist = np.linalg.norm(x[:, None] - x[None], axis=-1) - radius[None]
        want = (dist <= rs) & ~np.eye(40, dtype=bool)
        got = np.zeros((40, 40), dtype=bool)
        for i in range(40):
            for s in np.flatnonzero(obs.mask[i]):
                j = int(np.flatnonzero(np.all(x == obs.other_x[i, s], axis=1))[0])
                got[i, j] = True
        np.testing.assert_array_equal(got, want)
