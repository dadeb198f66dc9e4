"""From QP solutions to commands, with the fallback of Remark 3, compiled (one agent or a batch).

Where an agent's QP has no solution (infeasible, or a numerical failure no backend recovered) or the Remark 3
pre-check found D ≈ 0 on a present auxiliary row, the agent applies the fallback u = 0, ω = ω_c (about the last
axis in 2D, about z in 3D; ω = 0 for ``clf-cbf``, which has no rotation) and reports δ = NaN.  A scalar rotation
rate about a per-agent axis (the roundabout formulation in 3D) becomes the vector rate · axis.

A formulation may ask for the *least-violation* fallback instead (the roundabout does). First, an infeasible QP is
solved once more with every CBF row's bound raised by :data:`ROUNDOFF` · ‖a_j‖² (for a pair at contact ‖a_j‖ = 2(r_i
+ r_j): as if h_ij were larger by 4 · ROUNDOFF · (r_i + r_j)² at a rate of 1 s⁻¹): an agent wedged in contact with
three neighbours and a wall at gaps of ±10⁻¹² radii has a QP infeasible by ≈ 10⁻¹² (its barrier normals span the
plane and two of its h are −10⁻¹²), which is contact up to rounding, not a conflict — it keeps its own QP's command
(status OPTIMAL, no fallback), and the overlap this admits settles where W α h_ij = −ROUNDOFF ‖a_j‖², a relative
overlap of ≈ 2 · ROUNDOFF/(W α), far below the collision tolerance. Only a QP still infeasible after that is
re-solved with every CBF row relaxed by one shared slack σ ≥ 0 in its own units (−n̂_jᵀu ≤ b_j/‖a_j‖ + σ, n̂_j the
unit row), the input bounds kept hard, at the cost ‖u‖² + q‖ω‖² + M σ² (M = :data:`RELAX_WEIGHT`): the command that
violates the worst CBF row least. Stopping (u = 0) is no escape from a moving obstacle; this moves away from it as
far as the others allow. Rows against what never gives way — obstacles and agents that do not cooperate (``firm``
slots, W = 1) — are relaxed by σ/:data:`FIRM_RATIO` only: a cooperative neighbour can make room, an obstacle or an
intruder does not, so the violation goes where it can be absorbed. Such agents report ``fallback`` (status RELAXED),
ω = 0 and δ = NaN, and broadcast it ("pressed"): at the next step their neighbours take the whole pair's barrier
with the velocity the pressed agent applied (:func:`~deadlock_cbf.sensing.pressed_neighbours`) and make room.
Together these took the fault campaign's squeeze of an agent between a non-cooperative robot and its neighbours
under sensing noise from an overlap of 4 % of the radius to none (benchmarks/faults.py).

A robot profile's limit rows (:mod:`deadlock_cbf.limits`) stay hard in both: the least-violation QP keeps them,
and a stop the limits do not allow (an acceleration bound) becomes the command closest to u = 0 within them —
the hardest braking the robot can do (:func:`within_limits`).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from numba import njit

from . import _numba_cache  # noqa: F401 - before any compiled function: the cache's locators
from .qp import QPBatch

if TYPE_CHECKING:
    from .solvers import QPSolution

__all__ = ["commands_from", "least_violation", "loosened", "relax_infeasible", "within_limits", "RELAXED",
           "RELAX_WEIGHT", "FIRM_RATIO", "ROUNDOFF"]

_OPT = 0
#: status of a command from the least-violation fallback (after OPTIMAL 0, INFEASIBLE 1, FAILED 2)
RELAXED = 3
#: weight M of the shared slack σ² of the least-violation fallback (σ and u in length/s)
RELAX_WEIGHT = 1e4
#: how many times less a firm row (an obstacle's, a non-cooperative agent's) is relaxed than a neighbour's
FIRM_RATIO = 10.0
#: an infeasible QP's CBF rows loosened by this · ‖a_j‖² first (module docstring): round-off, not a conflict, if
#: that solves it
ROUNDOFF = 1e-10


def least_violation(qp: QPBatch, idx: np.ndarray, firm: np.ndarray | None = None) -> QPBatch:
    """The least-violation QPs of agents ``idx`` of ``qp`` (module docstring): CBF rows relaxed by σ (the firm
    slots, ``firm`` (N, K) bool, by σ/FIRM_RATIO), input bounds and robot limits hard, σ ≥ 0 in the CLF row's slot;
    CLF, auxiliary and formulation rows dropped."""
    lay = qp.layout
    d, nv = lay.dim, lay.n_vars
    A = np.zeros((idx.size, lay.n_rows, nv))
    b = np.zeros((idx.size, lay.n_rows))
    present = np.zeros((idx.size, lay.n_rows), dtype=bool)
    cbf = lay.cbf
    A[:, cbf, :d] = qp.A[idx][:, cbf, :d]
    A[:, cbf, nv - 1] = -np.linalg.norm(qp.A[idx][:, cbf, :d], axis=-1)
    if firm is not None:
        A[:, cbf, nv - 1] /= np.where(firm[idx], FIRM_RATIO, 1.0)
    b[:, cbf], present[:, cbf] = qp.b[idx][:, cbf], qp.present[idx][:, cbf]
    for hard in (lay.bounds, lay.limits):
        A[:, hard], b[:, hard] = qp.A[idx][:, hard], qp.b[idx][:, hard]
        present[:, hard] = qp.present[idx][:, hard]
    A[:, 0, nv - 1], present[:, 0] = -1.0, True  # σ ≥ 0
    H = qp.H_diag[idx].copy()
    H[:, :d], H[:, nv - 1] = 2.0, 2.0 * RELAX_WEIGHT
    return QPBatch(H_diag=H, f=np.zeros_like(H), A=A, b=b, present=present, layout=lay)


def loosened(qp: QPBatch, idx: np.ndarray) -> QPBatch:
    """The QPs of agents ``idx`` of ``qp`` with every CBF row's bound b_j raised by ROUNDOFF · ‖a_j‖² (module
    docstring); all else as it is."""
    lay = qp.layout
    A, b = qp.A[idx], qp.b[idx].copy()
    b[:, lay.cbf] += ROUNDOFF * np.einsum("nkv,nkv->nk", A[:, lay.cbf], A[:, lay.cbf])
    return QPBatch(H_diag=qp.H_diag[idx], f=qp.f[idx], A=A, b=b, present=qp.present[idx], layout=lay)


def relax_infeasible(qp: QPBatch, sol: QPSolution, solver: str, firm: np.ndarray | None = None) -> QPSolution:
    """``sol`` with every infeasible agent's solution replaced by that of its QP loosened by round-off
    (:func:`loosened`; status OPTIMAL) where that solves it, else by its least-violation command (status RELAXED,
    no active rows), solved by ``solver``; ``firm`` (N, K): the slots of obstacles and non-cooperative agents."""
    from .solvers import INFEASIBLE, OPTIMAL, solve_batch

    bad = np.flatnonzero(sol.status == INFEASIBLE)
    if bad.size:
        near = solve_batch(loosened(qp, bad), solver)
        ok = near.status == OPTIMAL
        good = bad[ok]
        sol.z[good], sol.lam[good], sol.status[good], sol.active[good] = near.z[ok], near.lam[ok], OPTIMAL, \
            near.active[ok]
        bad = bad[~ok]
    if bad.size:
        again = solve_batch(least_violation(qp, bad, firm), solver)
        ok = again.status == OPTIMAL
        sol.z[bad[ok]], sol.status[bad[ok]], sol.active[bad] = again.z[ok], RELAXED, False
    return sol


def within_limits(qp: QPBatch, u: np.ndarray, fallback: np.ndarray, solver: str) -> np.ndarray:
    """``u`` (N, d) with every fallback agent's command that breaks a limit row replaced by the command closest
    to u = 0 within its limits and input bounds (the hardest braking allowed)."""
    from .solvers import OPTIMAL, solve_batch

    lay = qp.layout
    if not lay.n_limits or not fallback.any():
        return u
    d, lim = lay.dim, lay.limits
    viol = np.einsum("nld,nd->nl", qp.A[:, lim, :d], u) > qp.b[:, lim] + 1e-12
    idx = np.flatnonzero(fallback & viol.any(axis=1))
    if not idx.size:
        return u
    keep = np.zeros((idx.size, lay.n_rows), dtype=bool)
    for hard in (lay.bounds, lim):
        keep[:, hard] = qp.present[idx][:, hard]
    H = np.full((idx.size, lay.n_vars), 2.0)
    brake = QPBatch(H_diag=H, f=np.zeros_like(H), A=qp.A[idx], b=qp.b[idx], present=keep, layout=lay)
    sol = solve_batch(brake, solver)
    ok = sol.status == OPTIMAL
    u = u.copy()
    u[idx[ok]] = sol.z[ok, :d]
    return u


@njit(cache=True)
def finish_one(z: np.ndarray, status: int, degenerate: bool, axis: np.ndarray, use_axis: bool, rotates: bool,
               omega_c: float, u: np.ndarray, omega: np.ndarray) -> tuple[float, bool]:
    """One agent: u (d,) and ω (k,) into the outputs; returns (δ, fallback).  z = [u, ω, δ]."""
    d, k = u.shape[0], omega.shape[0]
    if status == RELAXED:  # the least-violation fallback: its u, no rotation
        for a in range(d):
            u[a] = z[a]
        for a in range(k):
            omega[a] = 0.0
        return np.nan, True
    fallback = status != _OPT or degenerate
    for a in range(d):
        u[a] = 0.0 if fallback else z[a]
    for a in range(k):
        omega[a] = 0.0 if (fallback or not rotates) else z[d + a]
    if fallback and rotates:
        omega[k - 1 if d == 2 else 2] = omega_c
    if use_axis:
        rate = (omega_c if rotates else 0.0) if fallback else omega[0]
        for a in range(k):
            omega[a] = rate * axis[a]
    return (np.nan if fallback else z[z.shape[0] - 1]), fallback


@njit(cache=True)
def commands_from(z: np.ndarray, status: np.ndarray, degenerate: np.ndarray, axis: np.ndarray, use_axis: bool,
                  rotates: bool, omega_c: float, d: int, k: int
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """N agents: (u (N, d), ω (N, k), δ (N,), fallback (N,)) from solutions z (N, d + k + 1)."""
    n = z.shape[0]
    u, omega = np.empty((n, d)), np.empty((n, k))
    delta, fallback = np.empty(n), np.empty(n, dtype=np.bool_)
    for i in range(n):
        delta[i], fallback[i] = finish_one(z[i], status[i], degenerate[i], axis[i], use_axis, rotates, omega_c,
                                           u[i], omega[i])
    return u, omega, delta, fallback
