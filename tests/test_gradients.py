"""Finite-difference checks of every gradient of the compiled equations: V_q (x and Q), h, D, h_D, in 2D and 3D;
and the 2D closed forms of reference.md §3."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from deadlock_cbf.equations.barrier import barrier_rate, distance_barrier, other_rate
from deadlock_cbf.equations.clf import goal_clf, rotated_clf
from deadlock_cbf.equations.collinearity import aux_gradient, collinearity, psi
from deadlock_cbf.equations.so import o_column
from deadlock_cbf.rotation import hat, initial_rotation, integrate_rotation, n_rot

EPS = 1e-6


def _state(seed: int, d: int):
    rng = np.random.default_rng(seed)
    x, g, c = rng.normal(0, 5, d), rng.normal(0, 5, d), rng.normal(0, 2, d)
    Q = integrate_rotation(initial_rotation(0.0, d, 1), rng.normal(0, 1, (1, n_rot(d))), 1.0)[0]
    other = x + rng.normal(0, 3, d)
    return x, g, c, Q, other, rng


def _clf(x, g, Q, c):
    d, k = x.shape[0], n_rot(x.shape[0])
    a, dvq, dga = np.empty(d), np.empty(k), np.empty((d, k))
    vq = rotated_clf(x, g, Q, c, a, dvq, dga, np.empty(4 * d))
    return vq, a, dvq, dga


def _fd_x(fun, x):
    return np.stack([(fun(x + EPS * e) - fun(x - EPS * e)) / (2 * EPS) for e in np.eye(x.shape[0])], axis=-1)


def _fd_w(fun, Q):
    """Derivative along Q̇ = Q ω̂ for each unit rate."""
    k = n_rot(Q.shape[0])
    cols = [(fun(integrate_rotation(Q[None], e[None], EPS)[0]) - fun(integrate_rotation(Q[None], e[None], -EPS)[0]))
            / (2 * EPS) for e in np.eye(k)]
    return np.stack(cols, axis=-1)


def _close(a, b, rel=2e-5):
    scale = max(1.0, float(np.max(np.abs(b))))
    np.testing.assert_allclose(a, b, atol=rel * scale, rtol=rel)


@pytest.mark.parametrize("d", [2, 3])
@given(seed=st.integers(0, 10_000))
def test_o_column_is_the_so_basis(d, seed):
    v = np.random.default_rng(seed).normal(size=d)
    out = np.empty(d)
    for lc in range(n_rot(d)):
        e = np.zeros(n_rot(d))
        e[lc] = 1.0
        o_column(v, lc, out)
        np.testing.assert_allclose(out, hat(e, d) @ v, atol=1e-15)


@pytest.mark.parametrize("d", [2, 3])
@given(seed=st.integers(0, 10_000))
def test_clf_gradients(d, seed):
    x, g, c, Q, _, _ = _state(seed, d)
    vq, a, dvq, dga = _clf(x, g, Q, c)
    assert goal_clf(x, g) == pytest.approx(np.sum((x - g) ** 2))
    _close(a, _fd_x(lambda y: _clf(y, g, Q, c)[0], x))
    _close(dvq, _fd_w(lambda R: _clf(x, g, R, c)[0], Q))
    _close(dga, _fd_w(lambda R: _clf(x, g, R, c)[1], Q))


@pytest.mark.parametrize("d", [2, 3])
@given(seed=st.integers(0, 10_000))
def test_barrier_gradient_and_rate(d, seed):
    x, _, _, _, other, rng = _state(seed, d)
    rsum = float(rng.uniform(1, 5))
    grad = np.empty(d)
    h = distance_barrier(x, other, rsum, grad)
    assert h == pytest.approx(np.sum((x - other) ** 2) - rsum**2)
    _close(grad, _fd_x(lambda y: distance_barrier(y, other, rsum, np.empty(d)), x))
    ui, uj = rng.normal(size=d), rng.normal(size=d)
    hdot = (distance_barrier(x + EPS * ui, other + EPS * uj, rsum, np.empty(d))
            - distance_barrier(x - EPS * ui, other - EPS * uj, rsum, np.empty(d))) / (2 * EPS)
    _close(barrier_rate(grad, ui, uj), hdot)
    _close(barrier_rate(grad, ui, np.zeros(d)), grad @ ui)  # a static obstacle
    assert other_rate(grad, uj, True) == pytest.approx(grad @ uj) and other_rate(grad, uj, False) == 0.0


def _aux(x, other, g, Q, c, rsum, eps, width):
    vq, a, dvq, dga = _clf(x, g, Q, c)
    b = np.empty(x.shape[0])
    h = distance_barrier(x, other, rsum, b)
    D, aa, bb, ab = collinearity(a, b)
    ps, dps = psi(h, width)
    return D, ps * (D - eps), (a, b, dga, aa, bb, ab, ps, dps, D - eps)


@pytest.mark.parametrize("d", [2, 3])
@given(seed=st.integers(0, 10_000))
def test_collinearity_and_aux_gradients(d, seed):
    x, g, c, Q, other, rng = _state(seed, d)
    rsum, eps, width = float(rng.uniform(1, 4)), float(rng.uniform(0.01, 1)), float(rng.uniform(20, 60))
    D, hD, args = _aux(x, other, g, Q, c, rsum, eps, width)
    a, b = args[0], args[1]
    assert D == pytest.approx(0.5 * (a @ a * (b @ b) - (a @ b) ** 2))
    gx, gw = np.empty(d), np.empty(n_rot(d))
    aux_gradient(*args, gx, gw)
    _close(gx, _fd_x(lambda y: _aux(y, other, g, Q, c, rsum, eps, width)[1], x))
    _close(gw, _fd_w(lambda R: _aux(x, other, g, R, c, rsum, eps, width)[1], Q))


@given(seed=st.integers(0, 10_000))
def test_2d_closed_forms(seed):
    """reference.md §3: D = ½(a×b)², ∇ₓD = 2(a×b)S(a−b), ∂θD = −2(a×b)(ĝᵀb), ĝ = Qᵀg (c = 0)."""
    x, g, _, Q, other, _ = _state(seed, 2)
    c = np.zeros(2)
    D, _, (a, b, dga, aa, bb, ab, *_rest) = _aux(x, other, g, Q, c, 4.0, 0.0, 1e9)
    gx, gw = np.empty(2), np.empty(1)
    aux_gradient(a, b, dga, aa, bb, ab, 1.0, 0.0, D, gx, gw)  # ψ ≡ 1: the gradients of D itself
    cross = a[0] * b[1] - a[1] * b[0]
    S = hat(np.array([1.0]), 2)
    _close(D, 0.5 * cross**2, rel=1e-10)
    _close(gx, 2 * cross * (S @ (a - b)), rel=1e-10)
    _close(gw[0], -2 * cross * (b @ (Q.T @ g)), rel=1e-10)


@given(theta=st.floats(-7, 7), seed=st.integers(0, 1000))
def test_rotation_helpers_agree(theta, seed):
    """The NumPy R(θ) (Observation angles, initial states) and the compiled one (the roundabout's virtual goal)."""
    from deadlock_cbf.equations.so import axis_rotation, rotation_angle, turn_axis
    from deadlock_cbf.rotation import rot2

    Q = np.empty((2, 2))
    axis_rotation(theta, np.zeros(3), Q)
    np.testing.assert_allclose(Q, rot2(theta), atol=1e-15)
    assert rotation_angle(Q) == pytest.approx(np.arctan2(np.sin(theta), np.cos(theta)), abs=1e-12)
    rng = np.random.default_rng(seed)
    n = np.empty(3)
    turn_axis(rng.normal(size=3), rng.normal(size=3), n)
    R3 = np.empty((3, 3))
    axis_rotation(abs(theta) % np.pi, n, R3)
    np.testing.assert_allclose(R3, integrate_rotation(np.eye(3)[None], n[None], abs(theta) % np.pi)[0], atol=1e-12)
