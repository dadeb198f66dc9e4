"""Interfaces of the replaceable certificates (V, V_q, h, D, h_D, risk).

Each certificate is a small object with one ``evaluate`` method that returns plain arrays, agent axis first.
The QP assembly (:mod:`deadlock_cbf.qp`) only consumes these arrays, so a different extended CLF, barrier or
deadlock measure is a new module implementing the protocol, not an edit of the assembly.

Shapes: N agents, K sensed others (neighbours and obstacles, padded), d state dimension, k = d(d−1)/2.
"""

from __future__ import annotations

from typing import NamedTuple, Protocol

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]

__all__ = [
    "Array",
    "CLFTerms",
    "BarrierTerms",
    "DeadlockTerms",
    "ExtendedCLF",
    "Barrier",
    "DeadlockMeasure",
]


class CLFTerms(NamedTuple):
    """The task CLF V(x) and the extended CLF V_q(x, Q) with their derivatives."""

    V: Array  #: (N,) task CLF value V(x_i)
    grad_V: Array  #: (N, d) ∇V(x_i)
    Vq: Array  #: (N,) extended CLF value V_q(x_i, Q_i)
    grad_Vq: Array  #: (N, d) ∇ₓV_q (called a in the 2D closed forms)
    dVq_domega: Array  #: (N, k) ∂V_q/∂ω, so that V̇_q = ∇ₓV_qᵀ u + (∂V_q/∂ω)ᵀ ω
    hess_Vq: Array  #: (N, d, d) Hessian ∂²V_q/∂x²
    dgrad_domega: Array  #: (N, d, k) ∂(∇ₓV_q)/∂ω along Q̇ = Q ω̂


class BarrierTerms(NamedTuple):
    """Pairwise barrier h_ij and its derivatives with respect to x_i."""

    h: Array  #: (N, K) barrier values (length²)
    grad: Array  #: (N, K, d) ∇_{x_i} h_ij
    hess: Array  #: broadcastable to (N, K, d, d): ∂²h_ij/∂x_i²


class DeadlockTerms(NamedTuple):
    """The collinearity (deadlock) measure D_ij(x, Q_i) and its derivatives."""

    D: Array  #: (N, K) measure value (length⁴)
    grad_x: Array  #: (N, K, d) ∇ₓD_ij
    grad_omega: Array  #: (N, K, k) ∂D_ij/∂ω along Q̇ = Q ω̂
    scale: Array  #: (N, K) ½‖∇V_q‖²‖∇h‖², the value D would have for orthogonal gradients


class ExtendedCLF(Protocol):
    """An extended CLF V_q(x, Q) built on a task CLF V(x)."""

    def evaluate(self, x: Array, goal: Array, Q: Array, center: Array) -> CLFTerms:
        """Evaluate at states ``x`` (N, d), goals (N, d), rotations ``Q`` (N, d, d), centres (N, d)."""
        ...


class Barrier(Protocol):
    """A pairwise collision barrier h_ij between agent i and a sensed other j."""

    def evaluate(self, x: Array, other_x: Array, radius_sum: Array) -> BarrierTerms:
        """Evaluate for ``x`` (N, d), others (N, K, d) and radius sums r_i + r_j (N, K)."""
        ...


class DeadlockMeasure(Protocol):
    """A measure that is zero on the necessary condition of a boundary equilibrium."""

    def evaluate(self, clf: CLFTerms, barrier: BarrierTerms) -> DeadlockTerms:
        """Evaluate for every agent and sensed other."""
        ...
