"""The CBF-inspired risk (Eq. 17), the deadlock indicator (Eq. 18) and the responsibility share (Lemma 2).

    R_i = φ + mean_j [−ḣ_ij − α h_ij]                                              (Eq. 17)
    ζ_i = 1 / (1 + exp(−t (R_i − c)))                                               (Eq. 18)
    W_i = R_j / (R_i + R_j)  ("risk"),  W_i = ½  ("equal"),  W_i = 1 for a static obstacle   (Lemma 2)
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .. import _numba_cache  # noqa: F401 - before any compiled function: the cache's locators

__all__ = ["risk_term", "indicator", "responsibility", "RISK_FLOOR"]

#: risks are clamped to at least this before forming W_i = R_j / (R_i + R_j) (reference.md pitfall 6)
RISK_FLOOR = 1e-9


@njit(cache=True, inline="always")
def risk_term(hdot: float, h: float, alpha: float) -> float:
    """One neighbour's term of Eq. 17: −ḣ_ij − α h_ij (how far the CBF condition is from being violated)."""
    return -hdot - alpha * h


@njit(cache=True, inline="always")
def indicator(risk: float, c: float, steepness: float) -> float:
    """ζ(R) = 1 / (1 + exp(−t (R − c))) (Eq. 18)."""
    return 1.0 / (1.0 + np.exp(-steepness * (risk - c)))


@njit(cache=True, inline="always")
def responsibility(own_risk: float, other_risk: float, static: bool, by_risk: bool) -> float:
    """W_i of agent i towards one sensed other (Lemma 2, W_i + W_j = 1); an unknown (NaN) risk counts as 1."""
    if static:
        return 1.0
    if not by_risk:
        return 0.5
    ri = max(own_risk, RISK_FLOOR)
    rj = max(other_risk if np.isfinite(other_risk) else 1.0, RISK_FLOOR)
    return rj / (ri + rj)
