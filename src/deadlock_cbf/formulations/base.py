"""The interface every formulation implements."""

from __future__ import annotations

from typing import TYPE_CHECKING, NamedTuple, Protocol

import numpy as np
from numpy.typing import NDArray

from ..qp import QPBatch

if TYPE_CHECKING:
    from ..controller import Controller
    from ..observation import ObservationBatch

Array = NDArray[np.float64]

__all__ = ["Extras", "Formulation", "Array"]


class Extras(NamedTuple):
    """Per-agent quantities a formulation reports beside its QP."""

    zeta: Array  #: (N,) indicator ζ_i used in the CLF row
    risk: Array  #: (N,) risk R_i
    degenerate: NDArray[np.bool_]  #: (N,) Remark 3 pre-check: a present auxiliary row has D ≈ 0
    axis: Array | None = None  #: (N, k) unit direction of a scalar rotation rate (roundabout), else None


class Formulation(Protocol):
    """Turns observations into QPs and advances the agents' internal states."""

    def build(self, ctl: Controller, obs: ObservationBatch) -> tuple[QPBatch, Extras]:
        """Assemble the QP of each of the N agents from its own observation."""
        ...

    def risk(self, ctl: Controller, obs: ObservationBatch) -> Array:
        """The risk R_i each agent broadcasts (N,)."""
        ...

    def next_rotation(self, ctl: Controller, Q: Array, omega: Array, axis: Array | None, dt: float) -> Array:
        """The rotation state after one step of ``dt`` [s] with rates ``omega`` (N, k) (``axis`` from Extras)."""
        ...

    def broadcast_velocity(self, ctl: Controller, previous: Array, u: Array, dt: float) -> Array:
        """The velocity (N, d) an agent broadcasts (and uses in its own risk) after applying ``u``."""
        ...
