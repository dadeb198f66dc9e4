"""The pairwise collision barrier of the paper (Eq. 3, Section V).

h_ij = ‖x_i − x_j‖² − (r_i + r_j)²,  ∇_{x_i} h_ij = 2(x_i − x_j),  ∂²h_ij/∂x_i² = 2I.
Static obstacles use the same form with the obstacle's centre and radius.
"""

from __future__ import annotations

import numpy as np

from .base import Array, BarrierTerms

__all__ = ["DistanceBarrier"]


class DistanceBarrier:
    """h = ‖x_i − x_j‖² − (r_i + r_j)² for every agent i and sensed other j."""

    def evaluate(self, x: Array, other_x: Array, radius_sum: Array) -> BarrierTerms:
        e = x[:, None, :] - other_x  # (N, K, d)
        h = np.einsum("nkd,nkd->nk", e, e) - radius_sum**2
        d = x.shape[1]
        return BarrierTerms(h=h, grad=2.0 * e, hess=2.0 * np.eye(d)[None, None])
