"""The batched compiled QP kernel against a reference solver and the KKT conditions."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from conftest import random_params
from deadlock_cbf.batched import solve_qp_batch
from deadlock_cbf.qp import QPBatch, RowLayout
from deadlock_cbf.solvers import INFEASIBLE, OPTIMAL, solve_batch


def _random_qps(seed: int, n_qp: int, n: int, m: int, feasible: bool = True) -> QPBatch:
    rng = np.random.default_rng(seed)
    H = rng.uniform(0.5, 30.0, (n_qp, n))
    f = rng.normal(0, 3, (n_qp, n))
    A = rng.normal(0, 1, (n_qp, m, n)) * rng.uniform(0.01, 100, (n_qp, m, 1))
    z0 = rng.normal(0, 2, (n_qp, n))
    slack = rng.uniform(-1.0, 2.0, (n_qp, m)) if feasible else rng.normal(0, 1, (n_qp, m))
    b = np.einsum("qmn,qn->qm", A, z0) + slack * (slack > 0) if feasible else rng.normal(0, 1, (n_qp, m))
    mask = rng.uniform(size=(n_qp, m)) < 0.85
    return QPBatch(H_diag=H, f=f, A=A, b=b, present=mask,
                   layout=RowLayout(n_others=0, dim=n - 1, n_rot=0, bounded=False))


@given(seed=st.integers(0, 10**6), n=st.integers(2, 8), m=st.integers(1, 40))
def test_kernel_matches_daqp_and_kkt(seed, n, m):
    qp = _random_qps(seed, 6, n, m)
    a, b = solve_batch(qp, "numba"), solve_batch(qp, "daqp")
    np.testing.assert_array_equal(a.status, b.status)
    for i in np.flatnonzero(a.status == OPTIMAL):
        z, lam = a.z[i], a.lam[i]
        rows = qp.present[i]
        A, bb = qp.A[i, rows], qp.b[i, rows]
        scale = 1 + np.abs(z).max()
        np.testing.assert_allclose(z, b.z[i], atol=1e-6 * scale)
        assert np.all(A @ z <= bb + 1e-7 * (1 + np.abs(bb)) * np.linalg.norm(A, axis=1).clip(1))
        assert np.all(lam >= 0)
        np.testing.assert_allclose(qp.H_diag[i] * z + qp.f[i] + A.T @ lam[rows], 0, atol=1e-6 * (1 + np.abs(lam).max()))


def test_single_row_and_unconstrained():
    H = np.array([[2.0, 2.0]])
    f = np.array([[-2.0, 0.0]])
    z, lam, st_ = solve_qp_batch(H, f, np.zeros((1, 0, 2)), np.zeros((1, 0)), np.zeros((1, 0), dtype=bool))
    np.testing.assert_allclose(z, [[1.0, 0.0]])
    z, lam, st_ = solve_qp_batch(H, f, np.array([[[1.0, 0.0]]]), np.array([[-1.0]]), np.ones((1, 1), dtype=bool))
    np.testing.assert_allclose(z, [[-1.0, 0.0]], atol=1e-12)
    np.testing.assert_allclose(lam, [[4.0]], atol=1e-10)  # Hz + f + λa = 0: −2 − 2 + λ = 0


def test_infeasible_is_reported():
    A = np.array([[[1.0, 0.0], [-1.0, 0.0]]])
    b = np.array([[-1.0, -1.0]])  # x ≤ −1 and x ≥ 1
    z, lam, st_ = solve_qp_batch(np.ones((1, 2)), np.zeros((1, 2)), A, b, np.ones((1, 2), dtype=bool))
    assert st_[0] == INFEASIBLE and np.isnan(z).all()
    zero = np.zeros((1, 1, 2))
    z, lam, st_ = solve_qp_batch(np.ones((1, 2)), np.zeros((1, 2)), zero, np.array([[-1.0]]), np.ones((1, 1), bool))
    assert st_[0] == INFEASIBLE


def test_large_batch_uses_threads_and_agrees():
    qp = _random_qps(3, 600, 4, 12)
    a, b = solve_batch(qp, "numba"), solve_batch(qp, "daqp")
    ok = a.status == OPTIMAL
    np.testing.assert_array_equal(a.status, b.status)
    np.testing.assert_allclose(a.z[ok], b.z[ok], atol=1e-6 * (1 + np.abs(b.z[ok]).max()))


@pytest.mark.parametrize("n", [12, 700])  # the serial and the threaded compiled call
def test_active_rows_of_a_controllers_solve_are_the_tight_rows(n):
    """The rows a controller reports active (found inside the compiled rows-and-solve call) are exactly the present
    rows that hold with equality at the commanded z = [u, ω, δ], by the residual test of ``active_rows``."""
    from deadlock_cbf import Controller
    from deadlock_cbf.batched import active_rows
    from deadlock_cbf.crowd_bench import crowd
    from deadlock_cbf.sensing import gather, sensed
    from deadlock_cbf.simulator import World, advance, initial_state
    from deadlock_cbf.solvers import ACTIVE_TOL

    sc = crowd(n, seed=n)
    ctl = Controller("adaptive", random_params(np.random.default_rng(n), "roundabout", sensing_radius=3.0,
                                               u_max=10.0))
    world, state = World.of([sc]), initial_state(sc, ctl)
    for _ in range(10):  # into the crowd's interactions
        state, _ = advance(world, state, ctl)
    nb, ob = sensed(state.x, world.radii, 3.0, world.obstacles_x, world.obstacles_r)
    obs = gather(state.x, world.goals, world.radii, state.Q, state.u_last, nb, ob, world.obstacles_x,
                 world.obstacles_r)
    cmd, qp = ctl.command_batch(obs), ctl.build(obs)
    z = np.concatenate([cmd.u, np.reshape(cmd.omega, (n, -1)), cmd.delta[:, None]], axis=1)
    expected = active_rows(qp.A, qp.b, qp.present, np.ascontiguousarray(z), ~cmd.fallback, ACTIVE_TOL)
    assert expected[:, qp.layout.cbf].any()  # barrier rows are active somewhere: the test bites
    np.testing.assert_array_equal(cmd.row_active, expected)
