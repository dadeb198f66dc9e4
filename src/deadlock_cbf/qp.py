"""Assembly of every agent's QP (Eq. 7 and Eq. 20), vectorized over agents.

Each agent i has its own QP over z = [u (d), ω (k), δ (1)]:

    min  ‖u‖² + q‖ω‖² + pδ²  (= ½ zᵀ diag(H) z + fᵀz with H = 2·[1…1, q…q, p], f = 0)
    s.t. (1−ζ)(∇Vᵀu + γV) + ζ(∇ₓV_qᵀu + (∂V_q/∂ω)ᵀω + γV_q) ≤ δ        (Eq. 20a; Eq. 7 with ζ = 0)
         −∇_{x_i}h_ijᵀ u ≤ W_i α h_ij                ∀ sensed j       (Eq. 20b)
         −∇ₓh_Dᵀ u − (∂h_D/∂ω)ᵀ ω ≤ β h_D           ∀ sensed j       (Eq. 20c, ζ divided out, see below)
         ±u_l ≤ u_max                                (optional input bounds, as rows)

The factor ζ of Eq. 20c is divided out: ζ(ḣ_D + βh_D) ≥ 0 is the same constraint for every ζ > 0, so the
adaptive switch is made by dropping the row when ζ < ζ_min (reference.md pitfall 2).  A row is also dropped where
ψ(h_ij) ≤ ψ_min: ψ scales out of the row, so only a cutoff switches it off.  In ``clf-cbf`` the ω column is zero
and no auxiliary rows exist, which gives ω = 0 and exactly the QP of Eq. 7.

Rows are laid out as [CLF | CBF × K | aux × K | bounds × 2d | formulation extras]; absent rows are masked,
never deleted, so that all agents' QPs share one shape.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from .certificates.auxiliary import AuxiliaryTerms
from .certificates.base import Array, BarrierTerms, CLFTerms
from .params import Params

__all__ = ["QPBatch", "RowLayout", "build_qp"]


@dataclass(frozen=True)
class RowLayout:
    """Where each family of rows sits in the stacked constraint matrix."""

    n_others: int  #: K
    dim: int  #: d
    n_rot: int  #: k
    bounded: bool  #: whether the 2d input-bound rows exist
    n_extra: int = 0  #: rows a formulation adds at the end (e.g. bounds on its rotation state)

    @property
    def n_vars(self) -> int:
        return self.dim + self.n_rot + 1

    @property
    def clf(self) -> int:
        return 0

    @property
    def cbf(self) -> slice:
        return slice(1, 1 + self.n_others)

    @property
    def aux(self) -> slice:
        return slice(1 + self.n_others, 1 + 2 * self.n_others)

    @property
    def bounds(self) -> slice:
        start = 1 + 2 * self.n_others
        return slice(start, start + (2 * self.dim if self.bounded else 0))

    @property
    def extra(self) -> slice:
        return slice(self.bounds.stop, self.bounds.stop + self.n_extra)

    @property
    def n_rows(self) -> int:
        return self.extra.stop


@dataclass
class QPBatch:
    """N QPs  min ½ zᵀ diag(H) z + fᵀz  s.t.  A z ≤ b  (rows where ``mask``)."""

    H: Array  #: (N, n) diagonal of the Hessian
    f: Array  #: (N, n)
    A: Array  #: (N, m, n)
    b: Array  #: (N, m)
    mask: NDArray[np.bool_]  #: (N, m)
    layout: RowLayout


def build_qp(
    params: Params,
    clf: CLFTerms,
    barrier: BarrierTerms,
    aux: AuxiliaryTerms | None,
    zeta: Array,
    weight: Array,
    others_mask: NDArray[np.bool_],
    aux_mask: NDArray[np.bool_] | None,
    omega_nominal: Array | None = None,
    q_scale: Array | None = None,
    extra: tuple[Array, Array, NDArray[np.bool_]] | None = None,
) -> QPBatch:
    """Assemble the QPs of N agents.

    Args:
        params: controller parameters.
        clf: V and V_q terms (N agents).
        barrier: h_ij terms (N, K).
        aux: h_D terms (N, K), or None for ``clf-cbf`` (no rotation variable in any row).
        zeta: the blend ζ_i (N,) of the CLF row (0 for ``clf-cbf``, 1 for ``deadlock-resolution``).
        weight: responsibility W_i for each sensed other (N, K).
        others_mask: (N, K) sensed others.
        aux_mask: (N, K) auxiliary rows present (ignored when ``aux`` is None).
        omega_nominal: optional (N, k) nominal rotation rate; the cost becomes q‖ω − ω_nom‖².
        q_scale: optional (N,) factor on q per agent (a formulation's scale rule).
        extra: optional rows (A (N, e, n), b (N, e), mask (N, e)) appended after the input bounds.
    """
    n, d = clf.grad_V.shape
    k_rot = clf.dVq_domega.shape[1]
    k = others_mask.shape[1]
    layout = RowLayout(n_others=k, dim=d, n_rot=k_rot, bounded=params.u_max is not None,
                       n_extra=0 if extra is None else extra[1].shape[1])
    nv, m = layout.n_vars, layout.n_rows
    A = np.zeros((n, m, nv))
    b = np.zeros((n, m))
    mask = np.zeros((n, m), dtype=bool)

    z1 = zeta[:, None]
    A[:, 0, :d] = (1.0 - z1) * clf.grad_V + z1 * clf.grad_Vq
    A[:, 0, d:d + k_rot] = z1 * clf.dVq_domega
    A[:, 0, -1] = -1.0
    b[:, 0] = -params.gamma * ((1.0 - zeta) * clf.V + zeta * clf.Vq)
    mask[:, 0] = True

    A[:, layout.cbf, :d] = -barrier.grad
    b[:, layout.cbf] = weight * params.alpha * barrier.h
    mask[:, layout.cbf] = others_mask

    if aux is not None and aux_mask is not None:
        A[:, layout.aux, :d] = -aux.grad_x
        A[:, layout.aux, d:d + k_rot] = -aux.grad_omega
        b[:, layout.aux] = params.beta * aux.h_D
        mask[:, layout.aux] = aux_mask

    if layout.bounded:
        eye = np.eye(d)
        A[:, layout.bounds, :d] = np.concatenate([eye, -eye])
        b[:, layout.bounds] = params.u_max
        mask[:, layout.bounds] = True
    if extra is not None:
        A[:, layout.extra], b[:, layout.extra], mask[:, layout.extra] = extra

    q = params.q * (np.ones(n) if q_scale is None else q_scale)[:, None]
    H = np.empty((n, nv))
    H[:, :d] = 2.0
    H[:, d:d + k_rot] = 2.0 * q
    H[:, -1] = 2.0 * params.p
    f = np.zeros((n, nv))
    if omega_nominal is not None:
        f[:, d:d + k_rot] = -2.0 * q * omega_nominal
    return QPBatch(H=H, f=f, A=A, b=b, mask=mask, layout=layout)
