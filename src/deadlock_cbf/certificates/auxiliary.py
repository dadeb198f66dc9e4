"""The auxiliary CBF of Reis et al. that keeps D_ij away from zero (Eq. 15, 16).

    h_D    = ψ(h)(D − ε),  ψ(h) = exp(−(h/σ)²)                            (Eq. 15, σ = ``psi_width``)
    ∇ₓh_D  = ψ(h) ∇ₓD + ψ'(h)(D − ε) ∇ₓh                                   (Eq. 16; the paper's σ'(h) means ψ'(h))
    ∂h_D/∂ω = ψ(h) ∂D/∂ω

ψ is positive, ψ'(0) = 0 and ψ → 0 as h → ∞, as Eq. 15 requires.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from .base import Array, BarrierTerms, DeadlockTerms

__all__ = ["AuxiliaryTerms", "psi", "auxiliary_barrier"]


class AuxiliaryTerms(NamedTuple):
    """h_D and its derivatives, plus ψ(h) (used to drop negligible rows)."""

    h_D: Array  #: (N, K)
    grad_x: Array  #: (N, K, d)
    grad_omega: Array  #: (N, K, k)
    psi: Array  #: (N, K)


def psi(h: Array, width: float) -> tuple[Array, Array]:
    """ψ(h) = exp(−(h/σ)²) and its derivative ψ'(h) = −2h/σ² ψ(h)."""
    s = h / width
    value = np.exp(-(s**2))
    return value, -2.0 * s / width * value


def auxiliary_barrier(
    deadlock: DeadlockTerms, barrier: BarrierTerms, epsilon: float, width: float
) -> AuxiliaryTerms:
    """Evaluate h_D = ψ(h)(D − ε) and its gradients for every agent and sensed other."""
    value, slope = psi(barrier.h, width)
    gap = deadlock.D - epsilon
    h_D = value * gap
    grad_x = value[..., None] * deadlock.grad_x + (slope * gap)[..., None] * barrier.grad
    grad_omega = value[..., None] * deadlock.grad_omega
    return AuxiliaryTerms(h_D=h_D, grad_x=grad_x, grad_omega=grad_omega, psi=value)
