"""The collinearity measure D_ij of Reis et al. (Eq. 14, 16) for single integrators (f = 0, g = G = I).

With a = ∇ₓV_q, b = ∇_{x_i}h_ij and the scaled projector P_v = ‖v‖² I − v vᵀ:

    D     = ½ aᵀ P_b a = ½(‖a‖²‖b‖² − (aᵀb)²)                    (Eq. 14 with P_f = 0, G = I)
    ∇ₓD   = H_{V_q} P_b a + H_h P_a b                             (Eq. 16: Γ and ∇f terms vanish for g = I, f = 0)
    ∂D/∂ω = (∂a/∂ω)ᵀ P_b a                                        (Eq. 16, H_V O_d(x) − O_d(∇V) = ∂a/∂ω)

D = 0 exactly when a ∥ b.  In 2D (a × b = a₁b₂ − a₂b₁, S = [[0, −1], [1, 0]]) the closed forms
P_b a = −(a × b) S b and P_a b = (a × b) S a give D = ½(a × b)² and
∇ₓD = (a × b)(H_h S a − H_{V_q} S b), which is 2(a × b) S (a − b) for the paper's Hessians (reference.md §3).
"""

from __future__ import annotations

import numpy as np

from .base import Array, BarrierTerms, CLFTerms, DeadlockTerms

__all__ = ["PairwiseCollinearity"]


class PairwiseCollinearity:
    """D_ij of Eq. 14 for every agent i and sensed other j.

    Args:
        closed_form: use the 2D cross-product forms when d = 2 (faster; equal to the general formulas).
    """

    def __init__(self, closed_form: bool = True) -> None:
        self.closed_form = closed_form

    def evaluate(self, clf: CLFTerms, barrier: BarrierTerms) -> DeadlockTerms:
        a = clf.grad_Vq[:, None, :]  # (N, 1, d)
        b = barrier.grad  # (N, K, d)
        aa = np.einsum("nkd,nkd->nk", a, a)
        bb = np.einsum("nkd,nkd->nk", b, b)
        scale = 0.5 * aa * bb
        H_V = clf.hess_Vq[:, None]  # (N, 1, d, d)
        H_h = barrier.hess
        dadw = clf.dgrad_domega[:, None]  # (N, 1, d, k)
        if self.closed_form and a.shape[-1] == 2:
            cross = a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]  # (N, K)
            Sa = np.stack([-a[..., 1], a[..., 0]], axis=-1)
            Sb = np.stack([-b[..., 1], b[..., 0]], axis=-1)
            D = 0.5 * cross**2
            grad_x = cross[..., None] * (_matvec(H_h, Sa) - _matvec(H_V, Sb))
            Pb_a = -cross[..., None] * Sb
        else:
            ab = np.einsum("nkd,nkd->nk", a, b)
            D = scale - 0.5 * ab**2
            Pb_a = bb[..., None] * a - ab[..., None] * b
            Pa_b = aa[..., None] * b - ab[..., None] * a
            grad_x = _matvec(H_V, Pb_a) + _matvec(H_h, Pa_b)
        grad_omega = np.einsum("nkdl,nkd->nkl", np.broadcast_to(dadw, b.shape + dadw.shape[-1:]), Pb_a)
        return DeadlockTerms(D=D, grad_x=grad_x, grad_omega=grad_omega, scale=scale)


def _matvec(M: Array, v: Array) -> Array:
    """Batched M v with broadcasting over the leading axes: M (..., d, d), v (..., d)."""
    return (M @ v[..., None])[..., 0]
