"""The compiled fast path: every agent's QP rows built (:mod:`deadlock_cbf.fastrows`) and solved
(:mod:`deadlock_cbf.batched`) in one numba call — for a batch of agents, or for one robot's own observation.

It covers the default certificates (the paper's V_q, h and D) of both formulations in d ∈ {2, 3}; tests check
that it agrees with the readable NumPy path to 1e-6.  Each agent's QP still uses only its own observation
(decentralized); the batch only shares the call, split over threads.
"""

from __future__ import annotations

from functools import lru_cache
from typing import TYPE_CHECKING, NamedTuple

import numpy as np
from numba import njit, prange

from .batched import PARALLEL_MIN, active_one, chunks, solve_one, workspace
from .certificates import DistanceBarrier, PairwiseCollinearity, RotatedQuadraticCLF
from .commands import Command
from .fallback import finish_one
from .fastrows import agent_rows
from .formulations.base import Extras
from .qp import QPBatch, RowLayout
from .solvers import ACTIVE_TOL, FAILED

if TYPE_CHECKING:
    from .controller import Controller
    from .observation import Observation, ObservationBatch

__all__ = ["build_and_solve", "command_one", "packed", "supported"]

_METHOD = {"clf-cbf": 0, "deadlock-resolution": 1, "adaptive": 2}


@njit(cache=True, parallel=True)
def _kernel_parallel(x, goal, radius, Q, u_last, ox, orad, ou, orisk, ostatic, omask, center, method, form, P, ub,
                     A, b, mask, H, f, zeta, risk, degen, axis, z, lam, status, chunks):
    n = x.shape[0]
    for ch in prange(chunks):
        ws = workspace(A.shape[1], A.shape[2])
        for i in range(ch * n // chunks, (ch + 1) * n // chunks):
            agent_rows(i, x, goal, radius, Q, u_last, ox, orad, ou, orisk, ostatic, omask, center, method, form, P, ub,
                   A, b, mask, H, f, zeta, risk, degen, axis)
            status[i] = solve_one(H[i], f[i], A[i], b[i], mask[i], z[i], lam[i], ws)


@njit(cache=True)
def _kernel_serial(x, goal, radius, Q, u_last, ox, orad, ou, orisk, ostatic, omask, center, method, form, P, ub,
                   A, b, mask, H, f, zeta, risk, degen, axis, z, lam, status):
    ws = workspace(A.shape[1], A.shape[2])
    for i in range(x.shape[0]):
        agent_rows(i, x, goal, radius, Q, u_last, ox, orad, ou, orisk, ostatic, omask, center, method, form, P, ub,
               A, b, mask, H, f, zeta, risk, degen, axis)
        status[i] = solve_one(H[i], f[i], A[i], b[i], mask[i], z[i], lam[i], ws)


@njit(cache=True)
def _single(x, goal, radius, Q, u_last, nx, nr, nu, nrisk, ox, orad, center, P, out, rows):
    """One agent's command from its own observation arrays: rows, solve, active rows and the Remark 3 fallback.

    P: :func:`packed` parameters followed by (method, formulation, u bound, rotates, ω_c, active tolerance).
    u (d,) and ω (k,) go into ``out`` (d + k,), the active and the present rows into ``rows`` (2, m) — arrays
    passed in, since returning arrays from compiled code costs more; returns (δ, ζ, R, fallback, status).
    """
    method, form, ub, rotates, omega_c, tol = int(P[22]), int(P[23]), P[24], P[25] > 0.5, P[26], P[27]
    d = x.shape[0]
    u, omega, active, row_mask = out[:d], out[d:], rows[0], rows[1]
    m, nv = rows.shape[1], out.shape[0] + 1
    kn = nx.shape[0]
    k_oth = kn + ox.shape[0]
    X, G, U = np.empty((1, d)), np.empty((1, d)), np.empty((1, d))
    Qa = np.empty((1, d, d))
    for a in range(d):
        X[0, a], G[0, a], U[0, a] = x[a], goal[a], u_last[a]
        for bb in range(d):
            Qa[0, a, bb] = Q[a, bb]
    R = np.full(1, radius)
    oxx, orr, ouu = np.empty((1, k_oth, d)), np.empty((1, k_oth)), np.zeros((1, k_oth, d))
    ork = np.full((1, k_oth), np.nan)
    ost = np.zeros((1, k_oth), dtype=np.bool_)
    present = np.ones((1, k_oth), dtype=np.bool_)
    for j in range(k_oth):
        for a in range(d):
            oxx[0, j, a] = nx[j, a] if j < kn else ox[j - kn, a]
        if j < kn:
            orr[0, j] = nr[j]
            for a in range(d):
                ouu[0, j, a] = nu[j, a]
            if nrisk.shape[0] == kn:
                ork[0, j] = nrisk[j]
        else:
            orr[0, j] = orad[j - kn]
            ost[0, j] = True
    A, b = np.empty((1, m, nv)), np.empty((1, m))
    mask = np.empty((1, m), dtype=np.bool_)
    H, f = np.empty((1, nv)), np.empty((1, nv))
    zeta, risk = np.empty(1), np.empty(1)
    degen = np.empty(1, dtype=np.bool_)
    axis = np.zeros((1, 3))
    agent_rows(0, X, G, R, Qa, U, oxx, orr, ouu, ork, ost, present, center, method, form, P, ub, A, b, mask, H, f,
               zeta, risk, degen, axis)
    z, lam = np.empty(nv), np.empty(m)
    status = solve_one(H[0], f[0], A[0], b[0], mask[0], z, lam, workspace(m, nv))
    active[:] = False
    if status == 0:
        active_one(A[0], b[0], mask[0], z, tol, active)
    delta, fallback = finish_one(z, status, degen[0], axis[0], form == 1 and d == 3, rotates, omega_c, u, omega)
    if fallback:
        active[:] = False
    row_mask[:] = mask[0]
    return delta, zeta[0], risk[0], fallback, status


class _Packed(NamedTuple):
    """A controller's settings as the kernels take them (cached per controller and dimension)."""

    P: np.ndarray
    center: np.ndarray
    method: int
    form: int
    u_bound: float
    rotates: bool
    omega_c: float
    risk_weights: bool  #: responsibility "risk": needs the neighbours' broadcast risks
    P_single: np.ndarray  #: P followed by the settings :func:`_single` takes


def packed(ctl: Controller, d: int) -> _Packed | None:
    """The kernels' view of ``ctl`` in dimension d, or None where the fast path does not cover it.

    Covered: the default certificates (the paper's V_q, h and D), d ∈ {2, 3}.  The result is cached on the
    controller, which drops it whenever its method, parameters or certificates are replaced.
    """
    cache: dict = ctl.__dict__.setdefault("_packed", {})  # dropped by Controller.__setattr__ on any change
    if d in cache:
        return cache[d]
    ok = (d in (2, 3) and type(ctl.clf) is RotatedQuadraticCLF and ctl.clf.P is None
          and type(ctl.barrier) is DistanceBarrier and type(ctl.measure) is PairwiseCollinearity)
    out = None
    if ok:
        p = ctl.params
        form = 0 if p.formulation == "paper" else 1
        P = np.array([p.gamma, p.alpha, p.beta, p.p, p.q, p.epsilon, p.psi_width, p.psi_min, p.phi, p.c,
                      p.steepness, p.zeta_min, 1.0 if p.responsibility == "risk" else 0.0, p.theta_max, p.omega_max,
                      p.k_theta, p.kappa_theta, p.goal_gate, p.escape_angle, p.stall_speed, p.activation_range,
                      p.speed_factor])
        out = _Packed(P=P, center=ctl.rotation_center(d) if form == 0 else np.zeros(d),
                      method=_METHOD[ctl.method], form=form, u_bound=-1.0 if p.u_max is None else float(p.u_max),
                      rotates=ctl.method != "clf-cbf", omega_c=float(p.omega_c),
                      risk_weights=p.responsibility == "risk",
                      P_single=np.concatenate([P, [_METHOD[ctl.method], form, -1.0 if p.u_max is None else p.u_max,
                                                   ctl.method != "clf-cbf", p.omega_c, ACTIVE_TOL]]))
    cache[d] = out
    return out


def supported(ctl: Controller, d: int) -> bool:
    """Whether the fast path covers this controller (default certificates, d ∈ {2, 3})."""
    return packed(ctl, d) is not None


@lru_cache(maxsize=256)
def _layout(k_oth: int, d: int, bounded: bool, form: int) -> tuple[RowLayout, int, int]:
    """The row layout, its number of rows and of variables."""
    lay = RowLayout(n_others=k_oth, dim=d, n_rot=1 if d == 2 else 3, bounded=bounded, n_extra=(4 + 2 * d) * form)
    return lay, lay.n_rows, lay.n_vars


def command_one(ctl: Controller, o: Observation) -> Command | None:
    """One agent's :class:`Command` by the compiled path, or None where the batch path must take it
    (fast path not covering the controller, a missing broadcast risk to report, or a numerical failure to
    re-solve with the safety net of :func:`deadlock_cbf.solvers.solution_from`)."""
    d = o.x.shape[0]
    pk = packed(ctl, d)
    nx = o.neighbor_x
    if pk is None or (pk.risk_weights and nx.shape[0] and o.neighbor_risk is None):  # type: ignore[union-attr]
        return None
    lay, m, nv = _layout(nx.shape[0] + o.obstacle_x.shape[0], d, pk.u_bound > 0.0, pk.form)  # type: ignore
    nrisk = o.neighbor_risk if o.neighbor_risk is not None else _NO_RISK
    out, rows = np.empty(nv - 1), np.empty((2, m), dtype=np.bool_)
    delta, zeta, risk, fallback, status = _single(
        o.x, o.goal, o.radius, o.Q, o.u_last, nx, o.neighbor_radius, o.neighbor_u, nrisk, o.obstacle_x,
        o.obstacle_radius, pk.center, pk.P_single, out, rows)
    if status == FAILED:
        return None
    return Command(u=out[:d], omega=out[d:], delta=delta, zeta=zeta, risk=risk, fallback=fallback,
                   row_active=rows[0], row_present=rows[1], layout=lay)


_NO_RISK = np.zeros(0)


def build_and_solve(ctl: Controller, obs: ObservationBatch):
    """Rows and solutions of all N agents' QPs; returns (QPBatch, z, λ, status, Extras)."""
    n, d = obs.x.shape
    pk = packed(ctl, d)
    if pk is None:
        raise ValueError("the fast path does not cover this controller (check supported() first)")
    if pk.risk_weights:
        ctl.weights(obs, np.zeros(n))  # raises the clear error if a broadcast risk is missing
    layout = _layout(obs.mask.shape[1], d, pk.u_bound > 0.0, pk.form)[0]
    nv, m = layout.n_vars, layout.n_rows
    A = np.empty((n, m, nv))
    b = np.empty((n, m))
    mask = np.empty((n, m), dtype=np.bool_)
    H = np.empty((n, nv))
    f = np.empty((n, nv))
    zeta, risk = np.empty(n), np.empty(n)
    degen = np.empty(n, dtype=np.bool_)
    axis = np.zeros((n, 3))
    z, lam = np.empty((n, nv)), np.empty((n, m))
    status = np.empty(n, dtype=np.int64)
    c_ = np.ascontiguousarray
    args = (c_(obs.x), c_(obs.goal), c_(obs.radius), c_(obs.Q), c_(obs.u_last), c_(obs.other_x),
            c_(obs.other_radius), c_(obs.other_u), c_(obs.other_risk), c_(obs.other_static), c_(obs.mask),
            pk.center, pk.method, pk.form, pk.P, pk.u_bound, A, b, mask, H, f, zeta, risk, degen, axis, z, lam,
            status)
    if n >= PARALLEL_MIN:
        _kernel_parallel(*args, chunks(n))
    else:
        _kernel_serial(*args)
    extras = Extras(zeta=zeta, risk=risk, degenerate=degen, axis=axis if (pk.form == 1 and d == 3) else None)
    return QPBatch(H=H, f=f, A=A, b=b, mask=mask, layout=layout), z, lam, status, extras
