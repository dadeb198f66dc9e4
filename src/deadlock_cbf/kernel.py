"""The compiled engine: every agent's QP rows built by its formulation's kernel and solved, in one call.

A formulation registers, for its gains record (a NamedTuple of named parameter values), a compiled ``rows``
function that writes agent i's QP from agent i's own row of the observation arrays, and a compiled ``risk``
function (:func:`register`).  The drivers below are generic: numba resolves :func:`agent_rows` and
:func:`agent_risk` by the type of the gains record at compile time, so the batched simulator, the other QP
backends (rows only) and the one-robot path all run the same composition of :mod:`deadlock_cbf.equations`.
Each agent's QP uses only its own observation (decentralized); a batch only shares the call, split over threads.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np
from numba import njit, prange
from numba.extending import overload

from . import _numba_cache  # noqa: F401 - before any compiled function: the cache's locators
from .batched import PARALLEL_MIN, active_one, chunks, solve_one, workspace
from .equations.rows import limit_rows
from .fallback import finish_one

__all__ = ["ObsArrays", "QPArrays", "register", "registered", "agent_rows", "agent_risk", "rows_only",
           "rows_and_solve", "risks", "single", "entry_point"]


class ObsArrays(NamedTuple):
    """N agents' observations as the kernels read them (see :class:`~deadlock_cbf.observation.ObservationBatch`)."""

    x: np.ndarray  #: (N, d)
    goal: np.ndarray  #: (N, d)
    radius: np.ndarray  #: (N,)
    Q: np.ndarray  #: (N, d, d)
    u_last: np.ndarray  #: (N, d)
    other_x: np.ndarray  #: (N, K, d)
    other_radius: np.ndarray  #: (N, K)
    other_u: np.ndarray  #: (N, K, d)
    other_risk: np.ndarray  #: (N, K), NaN where not broadcast
    other_waiting: np.ndarray  #: (N, K) broadcast ``waiting`` ∈ [0, 1], 0 where not broadcast and for obstacles
    other_static: np.ndarray  #: (N, K) obstacle slots
    mask: np.ndarray  #: (N, K) sensed slots
    limit_A: np.ndarray  #: (N, L, d) a robot profile's rows on u (L = 0 without one)
    limit_b: np.ndarray  #: (N, L)


class QPArrays(NamedTuple):
    """N QPs min ½ zᵀ diag(H) z + fᵀz s.t. A z ≤ b (rows where ``present``) and what the formulation reports."""

    A: np.ndarray  #: (N, m, n)
    b: np.ndarray  #: (N, m)
    present: np.ndarray  #: (N, m)
    H: np.ndarray  #: (N, n) diagonal of the Hessian
    f: np.ndarray  #: (N, n)
    zeta: np.ndarray  #: (N,) indicator ζ_i
    risk: np.ndarray  #: (N,) risk R_i
    degenerate: np.ndarray  #: (N,) Remark 3 pre-check: a present auxiliary row has D ≈ 0
    axis: np.ndarray  #: (N, 3) axis of a scalar 3D rotation rate (zeros where unused)

    @classmethod
    def empty(cls, n: int, m: int, nv: int) -> QPArrays:
        return cls(np.empty((n, m, nv)), np.empty((n, m)), np.empty((n, m), dtype=np.bool_), np.empty((n, nv)),
                   np.empty((n, nv)), np.empty(n), np.empty(n), np.empty(n, dtype=np.bool_), np.zeros((n, 3)))


#: gains-record class -> (rows, risk) compiled functions of its formulation
_KERNELS: dict[type, tuple[Any, Any]] = {}


def register(gains: type, rows: Any, risk: Any) -> None:
    """Make ``rows(g, obs, i, qp)`` and ``risk(g, obs, i) -> float`` the kernels of records of class ``gains``."""
    from ._numba_cache import add_source

    _KERNELS[gains] = (rows, risk)
    for fn in (rows, risk):  # the drivers carry this code: its module's edits must invalidate their cache
        add_source(fn)


def registered(gains: type) -> bool:
    return gains in _KERNELS


def agent_rows(g, obs, i, qp):  # noqa: ANN001, ANN201 - resolved by numba through the overload below
    """Agent i's QP rows into row i of ``qp`` by the formulation of ``g`` (compiled code only)."""
    raise NotImplementedError("agent_rows is only callable from compiled code")


def agent_risk(g, obs, i):  # noqa: ANN001, ANN201
    """Agent i's risk R_i by the formulation of ``g`` (compiled code only)."""
    raise NotImplementedError("agent_risk is only callable from compiled code")


def _kernel_of(g: Any, which: int) -> Any:
    cls = getattr(g, "instance_class", None)
    if cls not in _KERNELS:
        return None
    return _KERNELS[cls][which]


@overload(agent_rows)
def _agent_rows(g, obs, i, qp):  # noqa: ANN001, ANN202
    fn = _kernel_of(g, 0)
    return None if fn is None else fn.py_func  # compiled in place: no wrapper call per agent


@overload(agent_risk)
def _agent_risk(g, obs, i):  # noqa: ANN001, ANN202
    fn = _kernel_of(g, 1)
    return None if fn is None else fn.py_func


@njit(cache=True, inline="always")
def _agent_qp(g, obs, i, qp):
    """Agent i's QP: its formulation's rows, then its robot limits in the last L rows."""
    agent_rows(g, obs, i, qp)
    limit_rows(qp.A[i], qp.b[i], qp.present[i], qp.A.shape[1] - obs.limit_b.shape[1], obs.limit_A[i],
               obs.limit_b[i])


@njit(cache=True)
def _rows(g, obs, qp):
    for i in range(obs.x.shape[0]):
        _agent_qp(g, obs, i, qp)


@njit(cache=True, inline="always")
def _solve_agent(g, obs, i, qp, z, lam, status, active, tol, ws):
    """Agent i's QP built and solved, and its active rows (:func:`active_one`; none unless solved, status 0) — one
    definition for the batched calls and for one robot's :func:`single`."""
    _agent_qp(g, obs, i, qp)
    status[i] = solve_one(qp.H[i], qp.f[i], qp.A[i], qp.b[i], qp.present[i], z[i], lam[i], ws)
    if status[i] == 0:
        active_one(qp.A[i], qp.b[i], qp.present[i], z[i], tol, active[i])
    else:
        active[i, :] = False


@njit(cache=True, parallel=True)
def _solve_parallel(g, obs, qp, z, lam, status, active, tol, n_chunks):
    n = obs.x.shape[0]
    for ch in prange(n_chunks):
        ws = workspace(qp.A.shape[1], qp.A.shape[2])
        for i in range(ch * n // n_chunks, (ch + 1) * n // n_chunks):
            _solve_agent(g, obs, i, qp, z, lam, status, active, tol, ws)


@njit(cache=True)
def _solve_serial(g, obs, qp, z, lam, status, active, tol):
    ws = workspace(qp.A.shape[1], qp.A.shape[2])
    for i in range(obs.x.shape[0]):
        _solve_agent(g, obs, i, qp, z, lam, status, active, tol, ws)


@njit(cache=True)
def _risks(g, obs, out):
    for i in range(obs.x.shape[0]):
        out[i] = agent_risk(g, obs, i)


def rows_only(g: Any, obs: ObsArrays, m: int, nv: int) -> QPArrays:
    """Every agent's QP (no solve), for the other QP backends and for inspection."""
    qp = QPArrays.empty(obs.x.shape[0], m, nv)
    _rows(g, obs, qp)
    return qp


def rows_and_solve(g: Any, obs: ObsArrays, m: int, nv: int, tol: float
                   ) -> tuple[QPArrays, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Every agent's QP built and solved in one compiled call: (qp, z (N, n), λ (N, m), status (N,), the rows
    active at the solution (N, m), within ``tol`` as :func:`~deadlock_cbf.batched.active_one` finds them)."""
    n = obs.x.shape[0]
    qp = QPArrays.empty(n, m, nv)
    z, lam, status = np.empty((n, nv)), np.empty((n, m)), np.empty(n, dtype=np.int64)
    active = np.empty((n, m), dtype=np.bool_)
    if n >= PARALLEL_MIN:
        _solve_parallel(g, obs, qp, z, lam, status, active, tol, chunks(n))
    else:
        _solve_serial(g, obs, qp, z, lam, status, active, tol)
    return qp, z, lam, status, active


def risks(g: Any, obs: ObsArrays) -> np.ndarray:
    """Each agent's risk R_i (N,), as it broadcasts it."""
    out = np.empty(obs.x.shape[0])
    _risks(g, obs, out)
    return out


@njit(cache=True)
def single(g, x, goal, radius, Q, u_last, nx, nr, nu, nrisk, nwait, ox, orad, oou, la, lb, tol, out, rows, axis):
    """One agent's command from its own observation arrays: rows, solve, active rows and the Remark 3 fallback.

    u (d,) and ω (k,) go into ``out`` (d + k,), the active and the present rows into ``rows`` (2, m), the axis of a
    scalar 3D rate (zeros where unused) into ``axis`` (3,);
    returns (δ, ζ, R, fallback, status).  ``nrisk`` (``nwait``) is empty when no risk (waiting) was broadcast;
    ``oou`` (M, d) are the obstacles' velocities (zero when static); ``la`` (L, d), ``lb`` (L,) the robot's limit
    rows.
    """
    d = x.shape[0]
    kn = nx.shape[0]
    k = kn + ox.shape[0]
    m, nv = rows.shape[1], out.shape[0] + 1
    flags = np.zeros(2 * k + m + 1, dtype=np.bool_)  # the boolean arrays, carved from one allocation
    static, mask = flags[:k].reshape((1, k)), flags[k:2 * k].reshape((1, k))
    mask[:] = True
    risk, wait = np.full((1, k), np.nan), np.zeros((1, k))
    if k == kn:  # neighbours only: the observation's own arrays, no copies
        other_x, other_r, other_u = nx.reshape((1, k, d)), nr.reshape((1, k)), nu.reshape((1, k, d))
    else:
        other_x, other_r, other_u = np.empty((1, k, d)), np.empty((1, k)), np.zeros((1, k, d))
        for j in range(k):
            src = nx[j] if j < kn else ox[j - kn]
            other_r[0, j] = nr[j] if j < kn else orad[j - kn]
            static[0, j] = j >= kn
            for a in range(d):
                other_x[0, j, a] = src[a]
                other_u[0, j, a] = nu[j, a] if j < kn else oou[j - kn, a]
    if nrisk.shape[0] == kn:
        for j in range(kn):
            risk[0, j] = nrisk[j]
    if nwait.shape[0] == kn:
        for j in range(kn):
            wait[0, j] = nwait[j]
    obs = ObsArrays(x.reshape((1, d)), goal.reshape((1, d)), np.full(1, radius), Q.reshape((1, d, d)),
                    u_last.reshape((1, d)), other_x, other_r, other_u, risk, wait, static, mask,
                    la.reshape((1, la.shape[0], d)), lb.reshape((1, lb.shape[0])))
    f = np.zeros(m * nv + m + 2 * nv + 5)  # the float arrays of the QP, carved from one allocation
    qp = QPArrays(f[:m * nv].reshape((1, m, nv)), f[m * nv:m * (nv + 1)].reshape((1, m)),
                  flags[2 * k:2 * k + m].reshape((1, m)), f[m * (nv + 1):m * (nv + 1) + nv].reshape((1, nv)),
                  f[m * (nv + 1) + nv:m * (nv + 1) + 2 * nv].reshape((1, nv)), f[-5:-4], f[-4:-3],
                  flags[-1:], f[-3:].reshape((1, 3)))
    zs, lam, st = np.empty((1, nv)), np.empty((1, m)), np.empty(1, dtype=np.int64)
    _solve_agent(g, obs, 0, qp, zs, lam, st, rows[0:1], tol, workspace(m, nv))
    z, status, active, present = zs[0], st[0], rows[0], rows[1]
    u, omega = out[:d], out[d:]
    delta, fallback = finish_one(z, status, qp.degenerate[0], qp.axis[0, :omega.shape[0]],
                                 g.scalar_rate and d == 3, g.method != 0, g.omega_c, u, omega)
    if fallback:
        active[:] = False
    present[:] = qp.present[0]
    axis[:] = qp.axis[0]
    return delta, qp.zeta[0], qp.risk[0], fallback, status


def entry_point(fn: Any, args: tuple) -> Any:
    """The compiled entry of dispatcher ``fn`` for arguments of the types of ``args`` (compiling it if needed).

    Calling it skips numba's per-call type resolution (≈ 1 µs for a gains record); the caller must pass arguments
    of exactly these types on every call (the one-robot path does: the arrays of an ``Observation`` are always
    C-contiguous, aligned, writeable float64).
    """
    sig = tuple(fn.typeof_pyval(a) for a in args)
    if sig not in fn.overloads:
        fn.compile(sig)
    return fn.overloads[sig].entry_point
