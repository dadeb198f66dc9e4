"""The compiled fast path builds the same QPs and gives the same commands as the readable NumPy path."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from conftest import random_world
from deadlock_cbf import METHODS, Controller, fastpath, preset
from deadlock_cbf.sensing import observe


def _setup(seed: int, n: int, d: int, preset_name: str, variant: int, method: str):
    rng = np.random.default_rng(seed)
    x, g, r, Q, u = random_world(rng, n, d)
    obstacles = (np.array([[0.0] * (d - 1) + [9.0]]), np.array([1.5])) if variant % 2 else (None, None)
    p = preset(preset_name)
    if preset_name == "paper":
        p = p.replace(psi_width=30.0)
    if variant % 3 == 0:
        p = p.replace(u_max=3.0)
    if variant % 4 == 1:
        p = p.replace(responsibility="risk")
    ctl = Controller(method, p)
    obs = observe(x, g, r, Q, u, *obstacles)
    if p.responsibility == "risk":
        obs = observe(x, g, r, Q, u, *obstacles, risk=ctl.risk(obs))
    return ctl, obs


@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("preset_name", ["paper", "default"])
@given(seed=st.integers(0, 10**6), n=st.integers(1, 7), d=st.sampled_from([2, 3]), variant=st.integers(0, 11))
def test_fast_rows_equal_numpy_rows(method, preset_name, seed, n, d, variant):
    ctl, obs = _setup(seed, n, d, preset_name, variant, method)
    qp, ex = ctl.build(obs)
    qf, z, lam, status, exf = fastpath.build_and_solve(ctl, obs)
    np.testing.assert_array_equal(qp.mask, qf.mask)
    m = qp.mask
    np.testing.assert_allclose(qf.A[m], qp.A[m], rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(qf.b[m], qp.b[m], rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(qf.H, qp.H, rtol=1e-12)
    np.testing.assert_allclose(qf.f, qp.f, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(exf.zeta, ex.zeta, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(exf.risk, ex.risk, rtol=1e-9, atol=1e-12)
    np.testing.assert_array_equal(exf.degenerate, ex.degenerate)


@pytest.mark.parametrize("preset_name", ["paper", "default"])
@given(seed=st.integers(0, 10**6), n=st.integers(1, 7), d=st.sampled_from([2, 3]), variant=st.integers(0, 11))
def test_fast_commands_equal_reference_commands(preset_name, seed, n, d, variant):
    for method in METHODS:
        ctl, obs = _setup(seed, n, d, preset_name, variant, method)
        fast = ctl.command_batch(obs)
        ref = Controller(method, ctl.params, solver="daqp").command_batch(obs)
        np.testing.assert_array_equal(fast.fallback, ref.fallback)
        np.testing.assert_allclose(fast.u, ref.u, atol=1e-6)
        np.testing.assert_allclose(fast.omega, ref.omega, atol=1e-6)
        np.testing.assert_allclose(fast.zeta, ref.zeta, atol=1e-12)


def test_stacked_observations_equal_world_observation():
    """ObservationBatch.from_observations (robots' own observations stacked) gives the simulator's commands."""
    from deadlock_cbf import Observation, ObservationBatch

    rng = np.random.default_rng(4)
    x, g, r, Q, u = random_world(rng, 5, 2)
    ctl = Controller("adaptive")
    world = ctl.command_batch(observe(x, g, r, Q, u))
    obs = [Observation(x=x[i], goal=g[i], radius=r[i], Q=Q[i], u_last=u[i], neighbor_x=np.delete(x, i, 0),
                       neighbor_radius=np.delete(r, i), neighbor_u=np.delete(u, i, 0)) for i in range(5)]
    stacked = ctl.command_batch(ObservationBatch.from_observations(obs))
    np.testing.assert_allclose(stacked.u, world.u, atol=1e-12)
    for i, o in enumerate(obs):
        np.testing.assert_allclose(ctl.command(o).u, world.u[i], atol=1e-12)
