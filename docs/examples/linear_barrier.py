"""A new barrier shape as a new formulation: the roundabout with h_ij = ‖x_i − x_j‖ − (r_i + r_j).

The paper's barrier (Eq. 3) is a squared distance; this one is the distance itself (units: length), whose
gradient (x_i − x_j)/‖x_i − x_j‖ does not grow with the separation.  Everything else is the roundabout's
composition, reused as it is: a distinct gains record selects this barrier wherever the roundabout's kernel
evaluates h_ij (docs/extending.md walks through each line).
"""

from __future__ import annotations

import dataclasses

import numpy as np
from numba import njit

from deadlock_cbf import kernel
from deadlock_cbf.equations.barrier import register_barrier
from deadlock_cbf.formulations import FORMULATIONS, roundabout


class LinearBarrierGains(roundabout.RoundaboutGains):
    """The roundabout's values; the record's own class is what selects the barrier below."""

    __slots__ = ()


@njit(cache=True)
def linear_barrier(xi: np.ndarray, xj: np.ndarray, rsum: float, grad: np.ndarray) -> float:
    """h = ‖x_i − x_j‖ − (r_i + r_j); ∇_{x_i}h = (x_i − x_j)/‖x_i − x_j‖ into ``grad``."""
    dist = 0.0
    for a in range(xi.shape[0]):
        dist += (xi[a] - xj[a]) ** 2
    dist = np.sqrt(dist)
    for a in range(xi.shape[0]):
        grad[a] = (xi[a] - xj[a]) / dist if dist > 0.0 else 0.0
    return dist - rsum


register_barrier(LinearBarrierGains, linear_barrier)
kernel.register(LinearBarrierGains, roundabout.rows, roundabout.risk)
FORMULATIONS["roundabout-linear"] = dataclasses.replace(
    roundabout.FORMULATION, name="roundabout-linear",
    gains=lambda p, method, d: LinearBarrierGains(*roundabout.FORMULATION.gains(p, method, d)))
