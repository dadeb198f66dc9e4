"""QP solver backends chosen by name, solving a :class:`~deadlock_cbf.qp.QPBatch` agent by agent.

Backends: ``numba`` (default: the batched compiled least-distance kernel of :mod:`deadlock_cbf.batched`, all
agents in one call), ``daqp`` (a dual active-set solver, exact to round-off, one call per agent), ``quadprog``
(Goldfarb–Idnani) and ``clarabel`` (interior point), the last two from the ``test`` extra.  Before solving,
every present row is scaled to unit norm (the solution is unchanged, the conditioning improves); a zero row is
dropped if it holds (b ≥ 0) and makes the QP infeasible otherwise.  An agent whose solve fails numerically, or
that quadprog or clarabel declares infeasible, is re-solved with ``daqp``, so that a solver's round-off failure
never becomes a fallback.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from .errors import SolverNotFoundError
from .qp import QPBatch

__all__ = ["QPSolution", "solve_batch", "available_solvers", "SOLVERS", "OPTIMAL", "INFEASIBLE", "FAILED"]

Array = NDArray[np.float64]

OPTIMAL, INFEASIBLE, FAILED = 0, 1, 2

#: A backend solves min ½zᵀdiag(H)z + fᵀz s.t. Az ≤ b; it returns (z, λ, status).
Backend = Callable[[Array, Array, Array, Array], tuple[Array, Array, int]]

#: a row is active when its scaled slack is below this (relative to 1 + |b|/‖a‖)
ACTIVE_TOL = 1e-7


@dataclass
class QPSolution:
    """Solutions of a batch of QPs."""

    z: Array  #: (N, n) primal solution (NaN where not OPTIMAL)
    lam: Array  #: (N, m) multipliers of the original (unscaled) rows, 0 for absent rows
    status: NDArray[np.int_]  #: (N,) OPTIMAL, INFEASIBLE or FAILED
    active: NDArray[np.bool_]  #: (N, m) present rows that hold with equality


def _daqp(H: Array, f: Array, A: Array, b: Array) -> tuple[Array, Array, int]:
    import daqp

    x, _, flag, info = daqp.solve(np.diag(H), f, A, b, primal_tol=1e-10, dual_tol=1e-12)
    if flag in (1, 2):
        return np.asarray(x, dtype=float), np.asarray(info["lam"], dtype=float), OPTIMAL
    return np.full(H.shape, np.nan), np.zeros(A.shape[0]), INFEASIBLE if flag == -1 else FAILED


def _quadprog(H: Array, f: Array, A: Array, b: Array) -> tuple[Array, Array, int]:
    import quadprog

    try:
        x, _, _, _, lam, _ = quadprog.solve_qp(np.diag(H), -f, -A.T.copy(), -b, 0)
    except ValueError as exc:
        status = INFEASIBLE if "inconsistent" in str(exc) else FAILED
        return np.full(H.shape, np.nan), np.zeros(A.shape[0]), status
    return np.asarray(x, dtype=float), np.asarray(lam, dtype=float), OPTIMAL


def _clarabel(H: Array, f: Array, A: Array, b: Array, tol: float = 1e-10) -> tuple[Array, Array, int]:
    import clarabel
    from scipy import sparse

    settings = clarabel.DefaultSettings()
    settings.verbose = False
    # 1e-10: as tight as the interior-point method reliably reaches (1e-12 stalls on tight, rank-deficient QPs)
    settings.tol_gap_abs = settings.tol_gap_rel = settings.tol_feas = tol
    settings.tol_ktratio = 100 * tol
    cones = [clarabel.NonnegativeConeT(A.shape[0])] if A.shape[0] else []
    solver = clarabel.DefaultSolver(
        sparse.csc_matrix(np.diag(H)), f, sparse.csc_matrix(A), b, cones, settings
    )
    sol = solver.solve()
    name = str(sol.status)
    if name.endswith("Solved") and "Almost" not in name:
        return np.asarray(sol.x, dtype=float), np.asarray(sol.z, dtype=float), OPTIMAL
    if name.endswith("AlmostSolved"):  # accepted only where it is feasible (rows are unit-norm here)
        x = np.asarray(sol.x, dtype=float)
        if A.shape[0] == 0 or float(np.max(A @ x - b)) <= 1e-7 * (1.0 + float(np.max(np.abs(b)))):
            return x, np.asarray(sol.z, dtype=float), OPTIMAL
        return np.full(H.shape, np.nan), np.zeros(A.shape[0]), FAILED
    status = INFEASIBLE if "Infeasible" in name else FAILED
    return np.full(H.shape, np.nan), np.zeros(A.shape[0]), status


def _numba_unbatched(H: Array, f: Array, A: Array, b: Array) -> tuple[Array, Array, int]:
    from .batched import solve_qp_batch

    z, lam, st = solve_qp_batch(H[None], f[None], A[None], b[None], np.ones((1, A.shape[0]), dtype=bool))
    return z[0], lam[0], int(st[0])


SOLVERS: dict[str, tuple[str, Backend]] = {
    "numba": ("numba", _numba_unbatched),
    "daqp": ("daqp", _daqp),
    "quadprog": ("quadprog", _quadprog),
    "clarabel": ("clarabel", _clarabel),
}


def available_solvers() -> list[str]:
    """Names of the backends whose package imports here."""
    import importlib.util

    return [name for name, (module, _) in SOLVERS.items() if importlib.util.find_spec(module) is not None]


def get_backend(name: str) -> Backend:
    """The backend called ``name``, or :class:`SolverNotFoundError` with the install line."""
    import importlib.util

    if name not in SOLVERS:
        raise SolverNotFoundError(f"unknown QP solver {name!r}; choose one of {sorted(SOLVERS)}")
    module, fn = SOLVERS[name]
    if importlib.util.find_spec(module) is None:
        raise SolverNotFoundError(
            f"QP solver {name!r} needs the package {module!r}: pip install 'deadlock-cbf[{module}]'"
        )
    return fn


def _solve_numba(qp: QPBatch) -> QPSolution:
    from .batched import solve_qp_batch

    z, lam, status = solve_qp_batch(qp.H_diag, qp.f, qp.A, qp.b, qp.present)
    return solution_from(qp, z, lam, status)


def solution_from(qp: QPBatch, z: Array, lam: Array, status: NDArray[np.int_],
                  active: NDArray[np.bool_] | None = None) -> QPSolution:
    """A :class:`QPSolution` for batched results, with the active rows found from the residuals (``active``: already
    found, as the compiled rows-and-solve call does).

    Agents whose batched solve reports a numerical failure (not an infeasibility) are re-solved with the
    per-agent ``daqp`` backend, so a rare round-off failure of the kernel never becomes a fallback.
    """
    failed = np.flatnonzero(status == FAILED)
    if failed.size:
        sub = QPBatch(H_diag=qp.H_diag[failed], f=qp.f[failed], A=qp.A[failed], b=qp.b[failed],
                      present=qp.present[failed], layout=qp.layout)
        again = solve_batch(sub, "daqp")
        z, lam, status = z.copy(), lam.copy(), status.copy()
        z[failed], lam[failed], status[failed] = again.z, again.lam, again.status
        active = None  # found anew for the re-solved agents too
    if active is None:
        from .batched import active_rows

        active = active_rows(qp.A, qp.b, qp.present, np.ascontiguousarray(z), status == OPTIMAL, ACTIVE_TOL)
    return QPSolution(z=z, lam=lam, status=status.astype(int), active=active)


def solve_batch(qp: QPBatch, solver: str = "numba") -> QPSolution:
    """Solve every agent's QP of ``qp`` with the backend ``solver`` (``numba``: all at once, compiled)."""
    if solver == "numba":
        get_backend(solver)
        return _solve_numba(qp)
    backend = get_backend(solver)
    n, m, nv = qp.A.shape
    norms = np.linalg.norm(qp.A, axis=2)
    zero_row = norms <= 1e-300
    present = qp.present & ~zero_row
    infeasible_zero = (qp.present & zero_row & (qp.b < 0)).any(axis=1)
    scale = np.where(present, 1.0 / np.where(zero_row, 1.0, norms), 0.0)
    As = qp.A * scale[..., None]
    bs = qp.b * scale
    z = np.full((n, nv), np.nan)
    lam = np.zeros((n, m))
    status = np.full(n, FAILED, dtype=int)
    active = np.zeros((n, m), dtype=bool)
    for i in range(n):
        if infeasible_zero[i]:
            status[i] = INFEASIBLE
            continue
        rows = np.flatnonzero(present[i])
        zi, li, st = backend(qp.H_diag[i], qp.f[i], As[i, rows], bs[i, rows])
        status[i] = st
        if st != OPTIMAL:
            continue
        z[i] = zi
        lam[i, rows] = li * scale[i, rows]
        resid = bs[i, rows] - As[i, rows] @ zi
        active[i, rows] = resid <= ACTIVE_TOL * (1.0 + np.abs(bs[i, rows]))
    # a numerical failure gets daqp as a safety net, and so does an infeasibility verdict of quadprog or clarabel
    # (quadprog reports "inconsistent constraints" on some feasible, degenerate QPs)
    failed = np.flatnonzero((status == FAILED) | ((status == INFEASIBLE) & (solver != "daqp")))
    if failed.size and solver != "daqp":
        sub = QPBatch(H_diag=qp.H_diag[failed], f=qp.f[failed], A=qp.A[failed], b=qp.b[failed],
                      present=qp.present[failed], layout=qp.layout)
        again = solve_batch(sub, "daqp")
        z[failed], lam[failed], status[failed], active[failed] = again.z, again.lam, again.status, again.active
    return QPSolution(z=z, lam=lam, status=status, active=active)
