"""Limits of the adaptive method: ζ → 0 gives clf-cbf, ζ ≡ 1 gives deadlock-resolution."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from conftest import random_world
from deadlock_cbf import Controller, preset
from deadlock_cbf.sensing import observe


@pytest.mark.parametrize("d", [2, 3])
@given(seed=st.integers(0, 100_000), n=st.integers(2, 5))
def test_zeta_limits(d, seed, n):
    rng = np.random.default_rng(seed)
    obs = observe(*random_world(rng, n, d))
    base = preset("paper").replace(psi_width=30.0)
    off = Controller("adaptive", base.replace(c=1e9)).command_batch(obs)  # ζ = 0
    on = Controller("adaptive", base.replace(c=-1e9)).command_batch(obs)  # ζ = 1
    clf = Controller("clf-cbf", base).command_batch(obs)
    dr = Controller("deadlock-resolution", base).command_batch(obs)
    np.testing.assert_allclose(off.zeta, 0.0, atol=1e-300)
    np.testing.assert_allclose(on.zeta, 1.0)
    np.testing.assert_allclose(off.u, clf.u, atol=1e-8)
    np.testing.assert_allclose(off.omega, 0.0, atol=1e-8)
    np.testing.assert_array_equal(on.fallback, dr.fallback)
    np.testing.assert_allclose(on.u, dr.u, atol=1e-8)
    np.testing.assert_allclose(on.omega, dr.omega, atol=1e-8)


def test_nothing_sensed_means_zeta_zero():
    obs = observe(np.array([[0.0, 0.0]]), np.array([[5.0, 0.0]]), np.array([1.0]), np.eye(2)[None],
                  np.zeros((1, 2)))
    cmd = Controller("adaptive", preset("paper").replace(c=-1e9)).command_batch(obs)
    assert cmd.zeta[0] == 0.0
    # one CLF row 2eᵀu − δ ≤ −γ‖e‖², e = x − g: u = γ‖e‖² (−2e) / (4‖e‖² + 1/p) in closed form
    np.testing.assert_allclose(cmd.u[0], [25.0 * 10.0 / (100.0 + 1.0), 0.0], atol=1e-9)
