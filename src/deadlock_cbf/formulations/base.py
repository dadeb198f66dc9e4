"""What a formulation is: a gains record, a compiled kernel registered for it, and its state updates.

A formulation turns an agent's observation into its QP (rows and cost) and says how the agent's internal state
(its rotation Q and the velocity it broadcasts) evolves.  Adding one is one module that defines a gains record
(a NamedTuple: the parameter values its kernel reads, by name), its compiled ``rows`` and ``risk`` functions
(registered with :func:`deadlock_cbf.kernel.register`), and a :class:`Formulation`; plus one line in
:data:`deadlock_cbf.formulations.FORMULATIONS` (docs/extending.md walks through one).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

if TYPE_CHECKING:
    from ..params import Params


__all__ = ["Formulation", "Array", "METHOD_CODE", "COMMON_PARAMETERS", "foreign_parameters"]

Array = NDArray[np.float64]

#: how the kernels see the method (the ``method`` field of every gains record)
METHOD_CODE = {"clf-cbf": 0, "deadlock-resolution": 1, "adaptive": 2}

#: parameters every formulation reads (the rest belong to one formulation each)
COMMON_PARAMETERS = ("gamma", "alpha", "p", "q", "c", "steepness", "responsibility", "sensing_radius", "u_max",
                     "margin", "formulation", "route")


@dataclass(frozen=True)
class Formulation:
    """A formulation's Python side; its compiled side is the kernel registered for ``gains``'s record class.

    Attributes:
        name: the value of ``Params.formulation`` that selects it.
        parameters: the formulation's own parameters (beyond :data:`COMMON_PARAMETERS`); setting any other
            formulation's parameter is an error.
        gains: (params, method, d) -> the record its kernel reads.
        n_extra: d -> the number of rows it appends after the input bounds.
        next_rotation: (params, method, Q (N, d, d), ω (N, k), axis (N, 3), dt [s]) -> Q⁺ (N, d, d).
        broadcast_velocity: (params, previous (N, d), u (N, d), dt [s]) -> the velocity each agent broadcasts.
        initial_angle: params -> the rotation angle θ of Q at t = 0 [rad].
        scalar_rate: in 3D, the rotation is one rate about a per-agent axis (reported in ``QPArrays.axis``).
        soft_fallback: an infeasible QP gets the least-violation fallback rather than Remark 3's stop.
        waiting: (gains, observation arrays of N agents) -> what each agent broadcasts as ``waiting`` (N,) ∈ [0, 1]
            (how little progress it makes towards its goal, away from it), from its own observation; None: it
            broadcasts 0.
    """

    name: str
    parameters: tuple[str, ...]
    gains: Callable[[Params, str, int], Any]
    n_extra: Callable[[int], int]
    next_rotation: Callable[[Params, str, Array, Array, Array, float], Array]
    broadcast_velocity: Callable[[Params, Array, Array, float], Array]
    initial_angle: Callable[[Params], float]
    scalar_rate: bool = False
    #: an infeasible QP gets the least-violation fallback (:mod:`deadlock_cbf.fallback`) instead of u = 0
    soft_fallback: bool = False
    waiting: Callable[[Any, Any], Array] | None = None


def foreign_parameters(params: Params, formulations: dict[str, Formulation]) -> list[str]:
    """Parameters of other formulations that ``params`` sets to a non-default value (ignored by its own)."""
    own = set(formulations[params.formulation].parameters) | set(COMMON_PARAMETERS)
    default = type(params).__dataclass_fields__
    return [name for name in params.names() if name not in own
            and getattr(params, name) != default[name].default]
