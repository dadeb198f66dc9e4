"""Finite-difference checks of every gradient: V, V_q (x and Q), h, D, h_D, in 2D and 3D."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from deadlock_cbf.certificates import (
    DistanceBarrier,
    PairwiseCollinearity,
    RotatedQuadraticCLF,
    auxiliary_barrier,
)
from deadlock_cbf.rotation import hat, initial_rotation, integrate_rotation, n_rot

EPS = 1e-6


def _state(seed: int, d: int):
    rng = np.random.default_rng(seed)
    x = rng.normal(0, 5, (1, d))
    g = rng.normal(0, 5, (1, d))
    c = rng.normal(0, 2, (1, d))
    Q = integrate_rotation(initial_rotation(0.0, d, 1), rng.normal(0, 1, (1, n_rot(d))), 1.0)
    other = x[:, None] + rng.normal(0, 3, (1, 2, d))
    return x, g, c, Q, other


def _clf(P):
    return RotatedQuadraticCLF(P)


def _rotate(Q, dw, eps):
    """Q exp(eps ω̂): the perturbation along Q̇ = Q ω̂."""
    return integrate_rotation(Q, dw[None], eps)


def _fd_x(fun, x, eps=EPS):
    cols = []
    for i in range(x.shape[1]):
        e = np.zeros_like(x)
        e[0, i] = eps
        cols.append((fun(x + e) - fun(x - e)) / (2 * eps))
    return np.stack(cols, axis=-1)


def _fd_w(fun, Q, k, eps=EPS):
    cols = []
    for i in range(k):
        e = np.zeros(k)
        e[i] = 1.0
        cols.append((fun(_rotate(Q, e, eps)) - fun(_rotate(Q, e, -eps))) / (2 * eps))
    return np.stack(cols, axis=-1)


def _P(d, seed):
    if seed is None:
        return None
    rng = np.random.default_rng(seed)
    A = rng.normal(size=(d, d))
    return A @ A.T + d * np.eye(d)


def _close(a, b, rel=2e-5):
    scale = max(1.0, float(np.max(np.abs(b))))
    np.testing.assert_allclose(a, b, atol=rel * scale, rtol=rel)


@pytest.mark.parametrize("d", [2, 3, 4])
@pytest.mark.parametrize("pseed", [None, 7])
@given(seed=st.integers(0, 10_000))
def test_clf_gradients(d, pseed, seed):
    x, g, c, Q, _ = _state(seed, d)
    clf = _clf(_P(d, pseed))
    t = clf.evaluate(x, g, Q, c)
    _close(t.grad_V, _fd_x(lambda y: clf.evaluate(y, g, Q, c).V, x))
    _close(t.grad_Vq, _fd_x(lambda y: clf.evaluate(y, g, Q, c).Vq, x))
    _close(t.hess_Vq[0], _fd_x(lambda y: clf.evaluate(y, g, Q, c).grad_Vq, x)[0])
    k = n_rot(d)
    _close(t.dVq_domega, _fd_w(lambda R: clf.evaluate(x, g, R, c).Vq, Q, k))
    _close(t.dgrad_domega, _fd_w(lambda R: clf.evaluate(x, g, R, c).grad_Vq, Q, k))


@pytest.mark.parametrize("d", [2, 3])
@given(seed=st.integers(0, 10_000))
def test_barrier_gradient(d, seed):
    x, _, _, _, other = _state(seed, d)
    rs = np.array([[4.0, 3.0]])
    t = DistanceBarrier().evaluate(x, other, rs)
    fd = _fd_x(lambda y: DistanceBarrier().evaluate(y, other, rs).h, x)
    _close(t.grad, fd)
    np.testing.assert_allclose(np.broadcast_to(t.hess, (1, 2, d, d)), 2 * np.eye(d)[None, None].repeat(2, 1))


@pytest.mark.parametrize("d", [2, 3])
@pytest.mark.parametrize("closed_form", [True, False])
@pytest.mark.parametrize("pseed", [None, 3])
@given(seed=st.integers(0, 10_000))
def test_collinearity_and_aux_gradients(d, closed_form, pseed, seed):
    x, g, c, Q, other = _state(seed, d)
    clf, bar, meas = _clf(_P(d, pseed)), DistanceBarrier(), PairwiseCollinearity(closed_form)
    rs = np.array([[4.0, 4.0]])

    def terms(y, R):
        ct = clf.evaluate(y, g, R, c)
        bt = bar.evaluate(y, other, rs)
        dt = meas.evaluate(ct, bt)
        return dt, auxiliary_barrier(dt, bt, 0.1, 30.0)

    D, aux = terms(x, Q)
    k = n_rot(d)
    _close(D.grad_x, _fd_x(lambda y: terms(y, Q)[0].D, x))
    _close(D.grad_omega, _fd_w(lambda R: terms(x, R)[0].D, Q, k))
    _close(aux.grad_x, _fd_x(lambda y: terms(y, Q)[1].h_D, x))
    _close(aux.grad_omega, _fd_w(lambda R: terms(x, R)[1].h_D, Q, k))


@given(seed=st.integers(0, 10_000))
def test_2d_closed_forms_equal_general_formulas(seed):
    x, g, c, Q, other = _state(seed, 2)
    ct = RotatedQuadraticCLF().evaluate(x, g, Q, np.zeros_like(c))
    bt = DistanceBarrier().evaluate(x, other, np.array([[4.0, 4.0]]))
    a, b = PairwiseCollinearity(True).evaluate(ct, bt), PairwiseCollinearity(False).evaluate(ct, bt)
    for f in ("D", "grad_x", "grad_omega"):
        _close(getattr(a, f), getattr(b, f), rel=1e-10)
    # reference.md §3: D = ½(a×b)², ∇ₓD = 2(a×b)S(a−b), ∂θD = −2(a×b)(ĝᵀb), ĝ = Qᵀg
    av, bv = ct.grad_Vq[0], bt.grad[0]
    cross = av[0] * bv[:, 1] - av[1] * bv[:, 0]
    S = hat(np.array([1.0]), 2)
    ghat = Q[0].T @ g[0]
    _close(a.D[0], 0.5 * cross**2, rel=1e-10)
    _close(a.grad_x[0], 2 * cross[:, None] * ((av - bv) @ S.T), rel=1e-10)
    _close(a.grad_omega[0, :, 0], -2 * cross * (bv @ ghat), rel=1e-10)
