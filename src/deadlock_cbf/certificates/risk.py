"""The CBF-inspired risk R_i (Eq. 17) and the deadlock indicator ζ_i (Eq. 18).

    R_i = φ + mean_j [−ḣ_ij − α h_ij],  ḣ_ij = ∇_{x_i}h_ijᵀ (u_i⁻ − u_j⁻)          (Eq. 17)
    ζ_i = 1 / (1 + exp(−t (R_i − c)))                                             (Eq. 18)

u⁻ are the last applied velocities (zero before the first step; static obstacles have zero velocity).  The mean
runs over what agent i senses (neighbours and obstacles); with nothing sensed ζ_i = 0, since the mean over an
empty set would otherwise read as risk φ.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from scipy.special import expit

from .base import Array, BarrierTerms

__all__ = ["cbf_risk", "indicator"]


def cbf_risk(
    barrier: BarrierTerms, u_self: Array, u_other: Array, mask: NDArray[np.bool_], alpha: float, phi: float
) -> tuple[Array, Array]:
    """Risk R_i (N,) and the number of sensed others (N,).

    Args:
        barrier: h_ij and ∇_{x_i}h_ij for the padded others (N, K).
        u_self: last applied velocity of each agent (N, d).
        u_other: last applied velocity of each sensed other (N, K, d); zero for obstacles.
        mask: (N, K) True where the slot holds a sensed other.
    """
    hdot = np.einsum("nkd,nkd->nk", barrier.grad, u_self[:, None, :] - u_other)
    term = np.where(mask, -hdot - alpha * barrier.h, 0.0)
    count = mask.sum(axis=1)
    mean = term.sum(axis=1) / np.maximum(count, 1)
    return phi + mean, count


def indicator(risk: Array, count: Array, steepness: float, c: float) -> Array:
    """ζ_i = σ(t (R_i − c)), and 0 for agents that sense nothing (N,)."""
    return np.where(count > 0, expit(steepness * (risk - c)), 0.0)
