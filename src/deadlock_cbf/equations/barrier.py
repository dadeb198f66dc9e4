"""The pairwise collision barrier of the paper (Eq. 3, Section V) and its rate.

    h_ij = ‖x_i − x_j‖² − (r_i + r_j)²,   ∇_{x_i} h_ij = 2(x_i − x_j),   ∂²h_ij/∂x_i² = 2I.

Static obstacles use the same form with the obstacle's centre and radius.  A formulation may use another barrier
by registering it for its gains record (:func:`pair_barrier`, docs/extending.md).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numba import njit
from numba.extending import overload

from .. import _numba_cache  # noqa: F401 - before any compiled function: the cache's locators

__all__ = ["distance_barrier", "barrier_rate", "other_rate", "pair_barrier", "register_barrier"]


@njit(cache=True, inline="always")
def distance_barrier(xi: np.ndarray, xj: np.ndarray, rsum: float, grad: np.ndarray) -> float:
    """h_ij (Eq. 3) for centres xi, xj (d,) and radius sum r_i + r_j; ∇_{x_i}h_ij into ``grad`` (d,)."""
    h = -rsum * rsum
    for a in range(xi.shape[0]):
        e = xi[a] - xj[a]
        grad[a] = 2.0 * e
        h += e * e
    return h


@njit(cache=True, inline="always")
def barrier_rate(grad: np.ndarray, ui: np.ndarray, uj: np.ndarray) -> float:
    """ḣ_ij = ∇_{x_i}h_ijᵀ(u_i − u_j) for single integrators (u_j = 0 for a static obstacle) (Eq. 17)."""
    s = 0.0
    for a in range(grad.shape[0]):
        s += grad[a] * (ui[a] - uj[a])
    return s


@njit(cache=True, inline="always")
def other_rate(grad: np.ndarray, uj: np.ndarray, static: bool) -> float:
    """∇_{x_i}h_ijᵀ u_j for an obstacle (static or moving, W = 1), 0 for a cooperating neighbour.

    A cooperating neighbour takes its own share of the CBF (Lemma 2); an obstacle does not, so agent i's row
    carries the whole rate: ∇hᵀ(u_i − u_j) ≥ −α h  ⇔  −∇hᵀu_i ≤ α h − ∇hᵀu_j.
    """
    if not static:
        return 0.0
    s = 0.0
    for a in range(grad.shape[0]):
        s += grad[a] * uj[a]
    return s


#: gains-record class -> compiled barrier with the signature of :func:`distance_barrier`; absent: Eq. 3
_BARRIERS: dict[Any, Any] = {}


def register_barrier(gains: type, barrier: Any) -> None:
    """Make ``barrier(xi, xj, rsum, grad) -> h`` (compiled) the pair barrier of records of class ``gains``."""
    from .._numba_cache import add_source

    _BARRIERS[gains] = barrier
    add_source(barrier)


def pair_barrier(g, xi, xj, rsum, grad):  # noqa: ANN001, ANN201 - typed by numba through the overload below
    """h_ij and ∇_{x_i}h_ij of the formulation whose gains record is ``g`` (compiled code only)."""
    raise NotImplementedError("pair_barrier is only callable from compiled code")


@overload(pair_barrier, inline="always")
def _pair_barrier(g, xi, xj, rsum, grad):  # noqa: ANN001, ANN202
    fn = _BARRIERS.get(getattr(g, "instance_class", None), distance_barrier)
    return lambda g, xi, xj, rsum, grad: fn(xi, xj, rsum, grad)
