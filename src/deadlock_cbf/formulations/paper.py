"""The paper's formulation, exactly: Eq. 7 (``clf-cbf``), Eq. 20 with ζ ≡ 1 (``deadlock-resolution``) and with ζ
from Eq. 17–18 (``adaptive``), composed from :mod:`deadlock_cbf.equations`.

Rows: [CLF (Eq. 20a) | CBF × K (Eq. 20b) | aux × K (Eq. 20c) | input bounds × 2d]; an auxiliary row is present
where ζ_i ≥ ζ_min and ψ(h_ij) > ψ_min.  The risk's mean runs over what agent i senses (neighbours and obstacles);
with nothing sensed ζ_i = 0.  ``clf-cbf`` has a zero ω column and no auxiliary rows: exactly the QP of Eq. 7.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, NamedTuple

import numpy as np
from numba import njit

from .. import (
    _numba_cache,  # noqa: F401 - before any compiled function: the cache's locators
    kernel,
)
from ..equations.barrier import barrier_rate, other_rate, pair_barrier
from ..equations.clf import goal_clf, rotated_clf
from ..equations.collinearity import DEGENERATE_SIN2, aux_gradient, collinearity, psi
from ..equations.risk import indicator, responsibility, risk_term
from ..equations.rows import aux_row, box_rows, cbf_row, cleared, clf_row, cost
from ..errors import InvalidParameterError
from ..rotation import integrate_rotation
from .base import METHOD_CODE, Array, Formulation

if TYPE_CHECKING:
    from ..params import Params

__all__ = ["PaperGains", "FORMULATION", "rows", "risk"]


class PaperGains(NamedTuple):
    """The values the paper kernel reads (symbols and units: :data:`deadlock_cbf.params.PARAM_DOCS`)."""

    method: int  #: 0 clf-cbf, 1 deadlock-resolution, 2 adaptive
    omega_c: float
    scalar_rate: bool
    u_max: float  #: ≤ 0: unbounded
    by_risk: bool
    margin: float  #: m, added to every radius sum  #: responsibility "risk"
    gamma: float
    alpha: float
    beta: float
    p: float
    q: float
    epsilon: float
    psi_width: float
    psi_min: float
    phi: float
    c: float
    steepness: float
    zeta_min: float
    center: np.ndarray  #: (d,) rotation centre c_Q


@njit(cache=True, inline="always")
def _barriers(g, obs, i, hs, grads):
    """h_ij into hs (K,), ∇h_ij into grads (K, d); returns (R_i of Eq. 17, number sensed)."""
    xi, ri, ui = obs.x[i], obs.radius[i], obs.u_last[i]
    ox, orad, ou, mask = obs.other_x[i], obs.other_radius[i], obs.other_u[i], obs.mask[i]
    total = 0.0
    count = 0
    for j in range(ox.shape[0]):
        hs[j] = pair_barrier(g, xi, ox[j], ri + orad[j] + g.margin, grads[j])
        if mask[j]:
            count += 1
            total += risk_term(barrier_rate(grads[j], ui, ou[j]), hs[j], g.alpha)
    return g.phi + total / max(count, 1), count


@njit(cache=True)
def risk(g, obs, i):
    """R_i of Eq. 17 (what agent i broadcasts)."""
    K, d = obs.other_x.shape[1], obs.x.shape[1]
    return _barriers(g, obs, i, np.empty(K), np.empty((K, d)))[0]


@njit(cache=True)
def rows(g, obs, i, qp):
    """Agent i's QP of Eq. 7 / Eq. 20 into row i of ``qp``."""
    d, K, k = obs.x.shape[1], obs.other_x.shape[1], qp.A.shape[2] - obs.x.shape[1] - 1
    A, b, present = cleared(qp, i)
    buf = np.empty(K * (d + 1) + d * (k + 6) + 2 * k)
    hs, grads = buf[:K], buf[K:K * (d + 1)].reshape((K, d))
    o = K * (d + 1)
    a, gx, work = buf[o:o + d], buf[o + d:o + 2 * d], buf[o + 2 * d:o + 6 * d]
    dga = buf[o + 6 * d:o + d * (k + 6)].reshape((d, k))
    o += d * (k + 6)
    dvq, gw = buf[o:o + k], buf[o + k:o + 2 * k]
    R, count = _barriers(g, obs, i, hs, grads)
    if g.method == 2:
        zeta = indicator(R, g.c, g.steepness) if count > 0 else 0.0  # Eq. 18
    else:
        zeta = 1.0 if g.method == 1 else 0.0
    xi, gi = obs.x[i], obs.goal[i]
    V = goal_clf(xi, gi)
    Vq = rotated_clf(xi, gi, obs.Q[i], g.center, a, dvq, dga, work)
    if g.method == 0:
        dvq[:] = 0.0
    b[0] = clf_row(A[0], xi, gi, V, a, dvq, Vq, zeta, g.gamma, 1.0)
    present[0] = True
    degenerate = False
    mask, orisk, static = obs.mask[i], obs.other_risk[i], obs.other_static[i]
    for j in range(K):
        if not mask[j]:
            continue
        w = responsibility(R, orisk[j], static[j], g.by_risk)
        rate = other_rate(grads[j], obs.other_u[i, j], static[j])
        b[1 + j] = cbf_row(A[1 + j], grads[j], hs[j], w, g.alpha, rate)
        present[1 + j] = True
        if g.method == 0 or zeta < g.zeta_min:
            continue
        ps, dps = psi(hs[j], g.psi_width)
        if ps <= g.psi_min:
            continue
        D, aa, bb, ab = collinearity(a, grads[j])
        if D <= DEGENERATE_SIN2 * 0.5 * aa * bb:
            degenerate = True
        aux_gradient(a, grads[j], dga, aa, bb, ab, ps, dps, D - g.epsilon, gx, gw)
        b[1 + K + j] = aux_row(A[1 + K + j], gx, gw, ps * (D - g.epsilon), g.beta)
        present[1 + K + j] = True
    if g.u_max > 0.0:
        box_rows(A, b, present, 1 + 2 * K, 0, d, g.u_max, g.u_max)
    cost(qp.H[i], qp.f[i], d, k, g.p, g.q, 0.0)
    qp.zeta[i] = zeta
    qp.risk[i] = R
    qp.degenerate[i] = degenerate


kernel.register(PaperGains, rows, risk)


def _gains(p: Params, method: str, d: int) -> PaperGains:
    center = np.zeros(d) if p.rotation_center is None else np.asarray(p.rotation_center, dtype=float)
    if center.shape != (d,):
        raise InvalidParameterError(
            f"rotation_center has {center.shape[0]} coordinates but the agents are {d}-dimensional. "
            f"Got: rotation_center={list(p.rotation_center or ())}")
    return PaperGains(
        method=METHOD_CODE[method], omega_c=p.omega_c, scalar_rate=False,
        u_max=-1.0 if p.u_max is None else p.u_max, by_risk=p.responsibility == "risk", margin=p.margin, gamma=p.gamma,
        alpha=p.alpha, beta=p.beta, p=p.p, q=p.q, epsilon=p.epsilon, psi_width=p.psi_width, psi_min=p.psi_min,
        phi=p.phi, c=p.c, steepness=p.steepness, zeta_min=p.zeta_min, center=center)


def _next_rotation(p: Params, method: str, Q: Array, omega: Array, axis: Array, dt: float) -> Array:
    """Q⁺ = Q exp(dt ω̂), exact for constant ω (2D: θ += dt ω); ``clf-cbf`` keeps Q."""
    return Q if method == "clf-cbf" else integrate_rotation(Q, omega, dt)


def _broadcast(p: Params, previous: Array, u: Array, dt: float) -> Array:
    """The paper's risk uses the last applied velocity (a copy: the caller's array stays its own)."""
    return np.array(u, dtype=float, copy=True)


FORMULATION = Formulation(
    name="paper",
    parameters=("beta", "epsilon", "psi_width", "psi_min", "phi", "zeta_min", "theta0", "rotation_center", "omega_c"),
    gains=_gains, n_extra=lambda d: 0, next_rotation=_next_rotation, broadcast_velocity=_broadcast,
    initial_angle=lambda p: p.theta0,
)
