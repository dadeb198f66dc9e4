"""What a controller returns: one agent's :class:`Command`, or the :class:`CommandBatch` of N agents."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from .qp import RowLayout

__all__ = ["Command", "CommandBatch"]

Array = NDArray[np.float64]


@dataclass(slots=True)  # slots: built once per control cycle on the one-robot path, where every µs counts
class Command:
    """One agent's command and how it was obtained.

    Attributes:
        u: velocity command (d,) [length/s].  omega: rotation rate (k,) [rad/s].
        delta: CLF slack (NaN on fallback).  zeta: indicator ζ_i.  risk: R_i.
        fallback: True if the fallback u = 0, ω = ω_c (Remark 3) was applied.
        row_active: (m,) which rows of the agent's QP held with equality (none on fallback).
        row_present: (m,) which rows were in the QP.
        layout: where each family of rows sits (see :class:`~deadlock_cbf.qp.RowLayout`).
    """

    u: Array
    omega: Array
    delta: float
    zeta: float
    risk: float
    fallback: bool
    row_active: NDArray[np.bool_]
    row_present: NDArray[np.bool_]
    layout: RowLayout
    axis: Array | None = None  #: (3,) the axis of the scalar rotation rate the QP used (roundabout, 3D)

    @property
    def active(self) -> dict[str, NDArray[np.bool_] | bool]:
        """Active rows by family: ``{"clf": bool, "cbf": (K,), "aux": (K,), "bounds": (2d,)}``, where K orders
        the sensed neighbours first, then the obstacles."""
        lay, act = self.layout, self.row_active
        return {"clf": bool(act[lay.clf]), "cbf": act[lay.cbf], "aux": act[lay.aux], "bounds": act[lay.bounds]}

    @property
    def aux_present(self) -> NDArray[np.bool_]:
        """(K,) which auxiliary rows were in the QP."""
        return self.row_present[self.layout.aux]


@dataclass
class CommandBatch:
    """Commands of N agents (agent axis first); see :class:`Command` for the fields."""

    u: Array  #: (N, d)
    omega: Array  #: (N, k)
    delta: Array  #: (N,)
    zeta: Array  #: (N,)
    risk: Array  #: (N,)
    fallback: NDArray[np.bool_]  #: (N,)
    status: NDArray[np.int_]  #: (N,) solver status (see :mod:`deadlock_cbf.solvers`)
    row_active: NDArray[np.bool_]  #: (N, m) rows that held with equality
    row_present: NDArray[np.bool_]  #: (N, m) rows present in each QP
    layout: RowLayout
    axis: Array | None = None  #: (N, 3) rotation axis of each agent's scalar rate (roundabout, 3D)

    def __getitem__(self, i: int) -> Command:
        return Command(
            u=self.u[i], omega=self.omega[i], delta=float(self.delta[i]), zeta=float(self.zeta[i]),
            risk=float(self.risk[i]), fallback=bool(self.fallback[i]), row_active=self.row_active[i],
            row_present=self.row_present[i], layout=self.layout,
            axis=None if self.axis is None else self.axis[i],
        )
