"""The safety filter: a safe reference passes unchanged, an unsafe one becomes the closest safe command (KKT),
and agents that follow a reckless reference through the filter never collide."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from conftest import random_params, random_world
from deadlock_cbf import Params, builtin, compute_metrics
from deadlock_cbf.safety_filter import SafetyFilter
from deadlock_cbf.sensing import observe
from deadlock_cbf.solvers import solve_batch


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 10**6), n=st.integers(2, 6), d=st.sampled_from([2, 3]),
       formulation=st.sampled_from(["paper", "roundabout"]))
def test_safe_reference_unchanged_else_kkt(seed, n, d, formulation):
    rng = np.random.default_rng(seed)
    x, g, r, Q, u = random_world(rng, n, d)
    p = random_params(rng, formulation, u_max=4.0)
    f = SafetyFilter(p)
    obs = observe(x, g, r, Q, u, np.array([[0.0] * (d - 1) + [9.0]]), np.array([1.0]))
    ref = rng.normal(0, 3, (n, d))
    out = f.filter_batch(obs, ref)
    qp = f.qp(obs, ref)
    for i in range(n):
        rows = qp.present[i]
        A, b = qp.A[i, rows, :d], qp.b[i, rows]
        if np.all(A @ ref[i] <= b):
            np.testing.assert_array_equal(out[i], ref[i])  # exactly
        elif np.all(A @ out[i] <= b + 1e-7 * (1 + np.abs(b))):  # feasible: the closest safe command (KKT)
            sol = solve_batch(qp, "daqp")
            np.testing.assert_allclose(out[i], sol.z[i, :d], atol=1e-6)
            lam = sol.lam[i, rows]
            stat = 2.0 * (out[i] - ref[i]) + A.T @ lam
            np.testing.assert_allclose(stat, 0.0, atol=1e-5 * (1 + np.abs(lam).max(initial=0)))


def test_reckless_reference_through_the_filter_never_collides():
    """Every agent wants to drive straight to its goal at 3 length/s through the others; filtered, no collision."""
    from deadlock_cbf import Controller, simulate

    sc = builtin("circle-swap", 8, seed=3)
    f = SafetyFilter(Params(u_max=3.0))
    x = sc.starts.copy()
    traj = simulate(sc, Controller("clf-cbf"), steps=2)  # a trajectory record to fill
    xs = [x.copy()]
    eye = np.broadcast_to(np.eye(2), (8, 2, 2)).copy()
    for _ in range(400):
        e = sc.goals - x
        ref = 3.0 * e / np.maximum(np.linalg.norm(e, axis=1, keepdims=True), 1e-9)
        u = f.filter_batch(observe(x, sc.goals, sc.control_radii, eye, np.zeros_like(x)), ref)
        x = x + sc.dt * u
        xs.append(x.copy())
    import dataclasses

    rec = dataclasses.replace(traj, x=np.array(xs), u=np.diff(np.array(xs), axis=0) / sc.dt)
    m = compute_metrics(rec)
    assert m["collisions"] == 0 and m["min_separation"] > -1e-9
