"""QP checks: every returned command satisfies its rows and the KKT conditions, and agrees across solvers."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from conftest import random_params, random_world
from deadlock_cbf import METHODS, Controller, preset
from deadlock_cbf.sensing import observe
from deadlock_cbf.solvers import OPTIMAL, solve_batch

_RNG = np.random.default_rng(2024)
#: random, all-distinct values: the paper formulation, and the roundabout with bounds and risk-weighted responsibility
PARAMS = [random_params(_RNG, "paper"), random_params(_RNG, "roundabout", responsibility="risk", u_max=6.0)]


def _obs(seed: int, n: int, d: int, ctl: Controller):
    rng = np.random.default_rng(seed)
    x, g, r, Q, u = random_world(rng, n, d)
    obs = observe(x, g, r, Q, u, np.array([[0.0] * (d - 1) + [9.0]]), np.array([1.0]))
    return observe(x, g, r, Q, u, np.array([[0.0] * (d - 1) + [9.0]]), np.array([1.0]),
                   risk=ctl.risk(obs))


@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("pidx", [0, 1])
@pytest.mark.parametrize("d", [2, 3])
@given(seed=st.integers(0, 100_000), n=st.integers(2, 6))
def test_kkt_and_feasibility(method, pidx, d, seed, n):
    ctl = Controller(method, PARAMS[pidx])
    obs = _obs(seed, n, d, ctl)
    qp = ctl.build(obs)
    sol = solve_batch(qp, "daqp")
    for i in range(n):
        if sol.status[i] != OPTIMAL:
            continue
        rows = qp.present[i]
        A, b, z, lam = qp.A[i, rows], qp.b[i, rows], sol.z[i], sol.lam[i, rows]
        tol = 1e-6 * (1 + np.abs(b))
        assert np.all(A @ z <= b + tol), "primal feasibility"
        assert np.all(lam >= -1e-8), "dual feasibility"
        stat = qp.H_diag[i] * z + qp.f[i] + A.T @ lam
        np.testing.assert_allclose(stat, 0.0, atol=1e-6 * (1 + np.abs(lam).max()))
        assert np.all(np.abs(lam * (b - A @ z)) <= 1e-6 * (1 + np.abs(b))), "complementary slackness"


@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("other", ["quadprog", "clarabel"])
@given(seed=st.integers(0, 100_000), n=st.integers(2, 5), d=st.sampled_from([2, 3]))
def test_solvers_agree(method, other, seed, n, d):
    a, b = Controller(method, PARAMS[1]), Controller(method, PARAMS[1], solver=other)
    obs = _obs(seed, n, d, a)
    ca, cb = a.command_batch(obs), b.command_batch(obs)
    ok = ~ca.fallback & ~cb.fallback
    np.testing.assert_array_equal(ca.fallback, cb.fallback)
    # the interior-point method stops at a 1e-10 duality gap: about 1e-4 in u when the rate cost is large
    tol = 1e-5 if other == "quadprog" else 5e-4
    np.testing.assert_allclose(ca.u[ok], cb.u[ok], atol=tol)
    np.testing.assert_allclose(ca.omega[ok], cb.omega[ok], atol=tol)
    np.testing.assert_allclose(ca.delta[ok], cb.delta[ok], atol=1e-5 * (1 + np.abs(ca.delta[ok]).max(initial=0)))


def test_input_bounds_are_rows():
    p = preset("paper").replace(u_max=0.5)
    obs = observe(np.array([[-10.0, 0.0]]), np.array([[10.0, 0.0]]), np.array([2.0]),
                  np.eye(2)[None], np.zeros((1, 2)))
    cmd = Controller("clf-cbf", p).command_batch(obs)
    assert np.max(np.abs(cmd.u)) <= 0.5 + 1e-9
    assert cmd[0].active["bounds"].any()


def test_fallback_on_degenerate_collinearity():
    """Remark 3: a present auxiliary row with D = 0 gives u = 0, ω = ω_c, counted as a fallback."""
    p = preset("paper").replace(theta0=0.0)
    x = np.array([[-2.05, 0.0], [2.05, 0.0]])
    obs = observe(x, -x, np.full(2, 2.0), np.broadcast_to(np.eye(2), (2, 2, 2)).copy(), np.zeros((2, 2)))
    cmd = Controller("deadlock-resolution", p).command_batch(obs)
    assert cmd.fallback.all()
    np.testing.assert_array_equal(cmd.u, 0.0)
    np.testing.assert_allclose(cmd.omega[:, 0], p.omega_c)
    assert np.isnan(cmd.delta).all()
