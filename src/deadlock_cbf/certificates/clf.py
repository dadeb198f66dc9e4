"""The paper's task CLF and its rotated extension (Section V, Eq. 11).

V(x) = (x − g)ᵀ P (x − g) (the paper: P = I, V = ‖x − g‖²), and the extended CLF

    V_q(x, Q) = V(Q(x − c) + c)                                             (Eq. 11, rotation centre c)

with c = ``rotation_center`` (the paper's V(Qx) is c = 0; reference.md pitfall 1).  With y = Q(x − c) + c:

    ∇ₓV_q      = Qᵀ ∇V(y)                                                    (Eq. 12)
    ∂V_q/∂ω    = O_d(x − c)ᵀ ∇ₓV_q                                           (Eq. 12, Q̇ = Q ω̂)
    ∂²V_q/∂x²  = Qᵀ H_V Q
    ∂∇ₓV_q/∂ω  = H_{V_q} O_d(x − c) − O_d(∇ₓV_q)                             (as in Eq. 16)
"""

from __future__ import annotations

import numpy as np

from ..rotation import o_operator
from .base import Array, CLFTerms

__all__ = ["RotatedQuadraticCLF"]


class RotatedQuadraticCLF:
    """V = (x − g)ᵀP(x − g) rotated about a centre: the paper's extended CLF (P = I).

    Args:
        P: symmetric positive definite weight (d, d); None means the identity (the paper).
    """

    def __init__(self, P: Array | None = None) -> None:
        self.P = None if P is None else np.asarray(P, dtype=float)

    def evaluate(self, x: Array, goal: Array, Q: Array, center: Array) -> CLFTerms:
        e = x - goal  # (N, d)
        rel = x - center
        y = np.einsum("nij,nj->ni", Q, rel) + center
        ey = y - goal
        if self.P is None:
            V = np.einsum("ni,ni->n", e, e)
            grad_V = 2.0 * e
            Vq = np.einsum("ni,ni->n", ey, ey)
            grad_y = 2.0 * ey
            hess = np.broadcast_to(2.0 * np.eye(x.shape[1]), Q.shape)
        else:
            Pe = e @ self.P
            V = np.einsum("ni,ni->n", e, Pe)
            grad_V = 2.0 * Pe
            Pey = ey @ self.P
            Vq = np.einsum("ni,ni->n", ey, Pey)
            grad_y = 2.0 * Pey
            hess = 2.0 * np.einsum("nji,jk,nkl->nil", Q, self.P, Q)
        a = np.einsum("nji,nj->ni", Q, grad_y)  # Qᵀ ∇V(y)
        O_rel = o_operator(rel)  # (N, d, k)
        dVq_domega = np.einsum("nik,ni->nk", O_rel, a)
        dgrad = hess @ O_rel - o_operator(a)
        return CLFTerms(V, grad_V, Vq, a, dVq_domega, hess, dgrad)
