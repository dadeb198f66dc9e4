"""The paper's task CLF and its rotated extension (Section V, Eq. 11–12), for one agent.

    V(x) = ‖x − g‖²,   V_q(x, Q) = V(Q(x − c) + c)                                  (Eq. 11, rotation centre c)

With y = Q(x − c) + c and a = ∇ₓV_q:

    a = ∇ₓV_q     = 2 Qᵀ(y − g)                                                     (Eq. 12)
    ∂V_q/∂ω       = O_d(x − c)ᵀ a                                                   (Eq. 12, Q̇ = Q ω̂)
    ∂a/∂ω         = H_{V_q} O_d(x − c) − O_d(a) = 2 O_d(x − c) − O_d(a)             (as in Eq. 16, H_{V_q} = 2I)

(the paper's V(Qx) is c = 0; reference.md pitfall 1).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .. import _numba_cache  # noqa: F401 - before any compiled function: the cache's locators
from .so import o_column

__all__ = ["goal_clf", "rotated_clf"]


@njit(cache=True, inline="always")
def goal_clf(x: np.ndarray, goal: np.ndarray) -> float:
    """V(x) = ‖x − g‖² (its gradient 2(x − g) is formed where it is used)."""
    v = 0.0
    for a in range(x.shape[0]):
        v += (x[a] - goal[a]) ** 2
    return v


@njit(cache=True, inline="always")
def rotated_clf(x: np.ndarray, goal: np.ndarray, Q: np.ndarray, center: np.ndarray, a_out: np.ndarray,
                dvq: np.ndarray, dga: np.ndarray, work: np.ndarray) -> float:
    """V_q (Eq. 11) and, into the outputs, a = ∇ₓV_q (d,), ∂V_q/∂ω (k,) and ∂a/∂ω (d, k) (Eq. 12).

    ``work``: scratch (4d,).
    """
    d = x.shape[0]
    k = dvq.shape[0]
    rel, ey, col, col2 = work[0:d], work[d:2 * d], work[2 * d:3 * d], work[3 * d:4 * d]
    for a in range(d):
        rel[a] = x[a] - center[a]
    for a in range(d):
        s = center[a] - goal[a]
        for b in range(d):
            s += Q[a, b] * rel[b]
        ey[a] = s
    vq = 0.0
    for a in range(d):
        s = 0.0
        for b in range(d):
            s += Q[b, a] * ey[b]
        a_out[a] = 2.0 * s
        vq += ey[a] * ey[a]
    for lc in range(k):
        o_column(rel, lc, col)
        o_column(a_out, lc, col2)
        s = 0.0
        for a in range(d):
            s += col[a] * a_out[a]
            dga[a, lc] = 2.0 * col[a] - col2[a]
        dvq[lc] = s
    return vq
