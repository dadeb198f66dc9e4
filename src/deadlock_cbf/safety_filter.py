"""A safety filter for a user's own controller, planner or learned policy.

Given a reference command u_ref, each agent solves

    min ‖u − u_ref‖²   s.t.   −∇h_ijᵀu ≤ W_i α h_ij (− ∇h_ijᵀu_j for a moving obstacle)  ∀ sensed j      (Eq. 20b)
                              ±u_l ≤ u_max                                                 (input bounds)
                              limit_A u ≤ limit_b                          (a robot profile, deadlock_cbf.limits)

with the same barrier rows (and responsibility shares) as the controllers — built by the formulation's compiled
kernel — and nothing else: no CLF, no rotation, no formulation rows.  Where u_ref already satisfies every row the
output is u_ref exactly (the QP's unconstrained minimum); otherwise it is the closest safe command.  An infeasible
QP gets the least-violation command of :mod:`deadlock_cbf.fallback`.

Example:
    >>> from deadlock_cbf import Observation
    >>> from deadlock_cbf.safety_filter import SafetyFilter
    >>> obs = Observation(x=[0.0, 0.0], goal=[9.0, 0.0], radius=1.0, Q=0.0, neighbor_x=[[3.0, 0.0]],
    ...                   neighbor_radius=[1.0])
    >>> SafetyFilter().filter(obs, [0.1, 0.0]).tolist()   # already safe: unchanged
    [0.1, 0.0]
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .commands import CommandBatch
from .controller import Controller
from .errors import InvalidInputError
from .fallback import relax_infeasible
from .observation import Observation, ObservationBatch, as_array
from .params import Params
from .qp import QPBatch
from .solvers import solve_batch

__all__ = ["SafetyFilter"]

Array = NDArray[np.float64]


class SafetyFilter:
    """The closest safe command to a reference, agent by agent (module docstring).

    Args:
        params: parameters (the barrier's α, the responsibility rule, u_max, margin, sensing; default Params()).
        solver: QP backend name.
    """

    def __init__(self, params: Params | None = None, *, solver: str = "numba") -> None:
        self.controller = Controller("clf-cbf", params, solver=solver)

    def filter(self, obs: Observation, u_ref: ArrayLike) -> Array:
        """One robot's safe command (d,) from its observation and its reference command u_ref (d,)."""
        if not isinstance(obs, Observation):
            raise InvalidInputError(f"filter() takes an Observation. Got: {type(obs).__name__}")
        return self.filter_batch(ObservationBatch.single(obs), np.asarray(u_ref, dtype=float)[None])[0]

    def filter_batch(self, obs: ObservationBatch, u_ref: ArrayLike) -> Array:
        """Safe commands (N, d) of N agents from their observations and reference commands u_ref (N, d)."""
        return np.ascontiguousarray(self.commands(obs, u_ref).u)

    def commands(self, obs: ObservationBatch, u_ref: ArrayLike) -> CommandBatch:
        """The filtered commands as a :class:`~deadlock_cbf.commands.CommandBatch` (ω = 0, ζ = 0; ``fallback``
        where the QP was infeasible and the least-violation command was taken) — what the simulator records."""
        ref = as_array("u_ref", u_ref, (obs.n_agents, obs.dim))
        qp = self.qp(obs, ref)
        solver = self.controller.solver
        firm = obs.other_static & obs.mask
        return self.controller.commands(qp, relax_infeasible(qp, solve_batch(qp, solver), solver, firm))

    def qp(self, obs: ObservationBatch, u_ref: Array) -> QPBatch:
        """The filter's QPs: the barrier, bound and limit rows of the formulation's kernel, cost ‖u − u_ref‖²."""
        qp = self.controller.build(obs)
        lay, d = qp.layout, obs.dim
        keep = np.zeros_like(qp.present)
        for rows in (lay.cbf, lay.bounds, lay.limits):
            keep[:, rows] = qp.present[:, rows]
        qp.present = keep
        qp.H_diag[:, :d] = 2.0
        qp.f = np.zeros_like(qp.f)
        qp.f[:, :d] = -2.0 * u_ref
        return qp
