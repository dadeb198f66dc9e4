"""The three decentralized controllers of the paper, one code path for a batch of agents and for one robot.

* ``clf-cbf``               — the decentralized CLF-CBF QP of Eq. 7 (variables u, δ; ω ≡ 0).
* ``deadlock-resolution``   — Eq. 20 with ζ_i ≡ 1 (Reis et al.'s always-on resolution).
* ``adaptive``              — Eq. 20 with ζ_i = ζ(R_i) from the CBF-inspired risk (Eq. 17–18): the paper's method.

Data flows one way: the observation and the controller's gains record (its parameters, by name) go into the
compiled kernel of the formulation (:mod:`deadlock_cbf.kernel`), whose QPs a solver solves; the commands follow.
Each agent's QP uses only its own :class:`~deadlock_cbf.observation.Observation`.

Example:
    >>> import numpy as np
    >>> from deadlock_cbf import Controller, Observation
    >>> obs = Observation(x=[-10.0, 0.0], goal=[10.0, 0.0], radius=2.0, Q=0.0,
    ...                   neighbor_x=[[10.0, 0.0]], neighbor_radius=[2.0])
    >>> cmd = Controller("adaptive").command(obs)
    >>> cmd.u.shape
    (2,)
"""

from __future__ import annotations

from functools import lru_cache
from typing import Any

import numpy as np
from numpy.typing import NDArray

from . import kernel
from .commands import Command, CommandBatch
from .errors import InvalidInputError, InvalidParameterError
from .fallback import commands_from, relax_infeasible, within_limits
from .formulations import FORMULATIONS, Formulation
from .observation import Observation, ObservationBatch
from .params import METHODS, Params
from .qp import QPBatch, RowLayout
from .solvers import ACTIVE_TOL, FAILED, INFEASIBLE, QPSolution, get_backend, solution_from, solve_batch

__all__ = ["METHODS", "Controller", "CommandBatch", "Command"]

Array = NDArray[np.float64]


_NO_RISK = np.zeros(0)


class Controller:
    """A decentralized controller: ``method`` with ``params``, its QPs solved by the backend ``solver``.

    Args:
        method: one of :data:`METHODS`.
        params: parameters (default: the library defaults, :class:`Params()`); the formulation is
            ``params.formulation``.
        solver: QP backend name (see :mod:`deadlock_cbf.solvers`); the rows are the same for every backend.
    """

    def __init__(self, method: str = "adaptive", params: Params | None = None, *, solver: str = "numba") -> None:
        self._gains: dict[int, Any] = {}
        self._entry: dict[int, Any] = {}  #: the one-robot kernel's compiled entry per dimension
        self._layouts: dict[tuple[int, int, int], RowLayout] = {}  #: by (sensed others, d, limit rows)
        self.method = method
        self.params = params if params is not None else Params()
        self.solver = solver

    @property
    def method(self) -> str:
        return self._method

    @method.setter
    def method(self, value: str) -> None:
        if value not in METHODS:
            raise InvalidParameterError(f"unknown method {value!r}; choose one of {', '.join(METHODS)}")
        self._method = value
        self._gains, self._entry, self._layouts = {}, {}, {}

    @property
    def params(self) -> Params:
        return self._params

    @params.setter
    def params(self, value: Params) -> None:
        if not isinstance(value, Params):
            raise InvalidParameterError(
                f"params must be a deadlock_cbf.Params (e.g. Params.from_mapping({{...}})). "
                f"Got: {type(value).__name__}")
        self._params = value
        self._gains, self._entry, self._layouts = {}, {}, {}

    @property
    def solver(self) -> str:
        return self._solver

    @solver.setter
    def solver(self, value: str) -> None:
        get_backend(value)
        self._solver = value

    @property
    def formulation(self) -> Formulation:
        """The formulation that ``params.formulation`` names."""
        return FORMULATIONS[self._params.formulation]

    def gains(self, d: int) -> Any:
        """The record of named parameter values the formulation's kernel reads, for d-dimensional agents."""
        if d not in self._gains:
            if d not in (2, 3):
                raise InvalidInputError(f"agents must be 2- or 3-dimensional. Got d={d}")
            g = self.formulation.gains(self._params, self._method, d)
            if not kernel.registered(type(g)):
                raise InvalidParameterError(
                    f"formulation {self._params.formulation!r} has no compiled kernel registered for "
                    f"{type(g).__name__} (call deadlock_cbf.kernel.register in its module)")
            self._gains[d] = g
        return self._gains[d]

    def layout(self, n_others: int, d: int, n_limits: int = 0) -> RowLayout:
        """The row layout of an agent's QP with ``n_others`` sensed others and ``n_limits`` robot-limit rows."""
        return _layout(n_others, d, self._params.u_max is not None, self.formulation.n_extra(d), n_limits)

    # ------------------------------------------------------------------ risk and commands
    def risk(self, obs: ObservationBatch) -> Array:
        """The risk R_i (N,) of each agent, as it would broadcast it (Eq. 17 for the paper formulation)."""
        return kernel.risks(self.gains(obs.dim), obs.arrays())

    def command(self, obs: Observation) -> Command:
        """The command of one agent from its own :class:`Observation` (the deployment path)."""
        if not isinstance(obs, Observation):
            raise InvalidInputError(f"command() takes an Observation. Got: {type(obs).__name__}")
        d = obs.x.shape[0]
        g = self._gains.get(d) or self.gains(d)
        nx, ox = obs.neighbor_x, obs.obstacle_x  # arrays after validation
        if self._solver == "numba" and not (g.by_risk and nx.shape[0] and obs.neighbor_risk is None):  # type: ignore[union-attr]
            la, lb = obs.limit_A, obs.limit_b
            shape = (nx.shape[0] + ox.shape[0], d, lb.shape[0])  # type: ignore[union-attr]
            lay = self._layouts.get(shape) or self._layouts.setdefault(shape, self.layout(*shape))
            out, rows, axis = np.empty(lay.n_vars - 1), np.empty((2, lay.n_rows), dtype=np.bool_), np.empty(3)
            nrisk = obs.neighbor_risk if obs.neighbor_risk is not None else _NO_RISK
            nwait = obs.neighbor_waiting if obs.neighbor_waiting is not None else _NO_RISK
            args = (g, obs.x, obs.goal, obs.radius, obs.Q, obs.u_last, nx, obs.neighbor_radius, obs.neighbor_u,
                    nrisk, nwait, ox, obs.obstacle_radius, obs.obstacle_u, la, lb, ACTIVE_TOL, out, rows, axis)
            entry = self._entry.get(d)
            if entry is None:
                entry = self._entry[d] = kernel.entry_point(kernel.single, args)
            delta, zeta, risk, fallback, status = entry(*args)
            soft = status == INFEASIBLE and self.formulation.soft_fallback
            braked = fallback and lb.shape[0] > 0  # type: ignore[union-attr]
            if status != FAILED and not soft and not braked:  # those go through the batch path below
                return Command(out[:d], out[d:], delta, zeta, risk, fallback, rows[0], rows[1], lay,  # field order
                               axis if self._scalar(d) else None)
        return self.command_batch(ObservationBatch.single(obs), validate=False)[0]  # validated on construction

    def command_batch(self, obs: ObservationBatch, validate: bool = True) -> CommandBatch:
        """Commands of N agents, each from its own observation (row ``i`` of ``obs``)."""
        if validate:
            obs.validate()
        g = self.gains(obs.dim)
        if g.by_risk:
            _check_risks(obs)
        lay = self.layout(obs.mask.shape[1], obs.dim, obs.n_limits)
        if self._solver == "numba":
            arrays, z, lam, status, active = kernel.rows_and_solve(g, obs.arrays(), lay.n_rows, lay.n_vars, ACTIVE_TOL)
            qp = _batch(arrays, lay)
            return self.commands(qp, self._relax(qp, solution_from(qp, z, lam, status, active), obs))
        qp = _batch(kernel.rows_only(g, obs.arrays(), lay.n_rows, lay.n_vars), lay)
        return self.commands(qp, self._relax(qp, solve_batch(qp, self._solver), obs))

    def _relax(self, qp: QPBatch, sol: QPSolution, obs: ObservationBatch) -> QPSolution:
        """The formulation's least-violation fallback for the agents whose QP is infeasible (if it has one)."""
        if not self.formulation.soft_fallback:
            return sol
        return relax_infeasible(qp, sol, self._solver, obs.other_static & obs.mask)

    def build(self, obs: ObservationBatch) -> QPBatch:
        """Every agent's QP (rows, cost, ζ, R) without solving it."""
        g = self.gains(obs.dim)
        if g.by_risk:
            _check_risks(obs)
        lay = self.layout(obs.mask.shape[1], obs.dim, obs.n_limits)
        return _batch(kernel.rows_only(g, obs.arrays(), lay.n_rows, lay.n_vars), lay)

    def next_rotation(self, Q: Array, cmd: CommandBatch, dt: float) -> Array:
        """Each agent's rotation state after applying ``cmd`` for ``dt`` [s]."""
        axis = cmd.axis if cmd.axis is not None else np.zeros((Q.shape[0], 3))
        return self.formulation.next_rotation(self._params, self._method, Q, cmd.omega, axis, dt)

    def broadcast_velocity(self, previous: Array, u: Array, dt: float) -> Array:
        """The velocity each agent broadcasts after applying ``u`` (the paper: ``u`` itself)."""
        return self.formulation.broadcast_velocity(self._params, previous, u, dt)

    @property
    def detour_after(self) -> float:
        """How long [s] an agent waits before it plans a detour (:mod:`deadlock_cbf.detour`): τ_d/γ; 0 where it
        never does — ``detour_after`` 0, ``route`` "none", plain clf-cbf, or a formulation without the waiting
        signal."""
        p = self._params
        if (self.formulation.waiting is None or "detour_after" not in self.formulation.parameters
                or self._method == "clf-cbf" or p.route != "geodesic"):
            return 0.0
        return p.detour_after / p.gamma

    def waiting(self, obs: ObservationBatch, validate: bool = True) -> Array | None:
        """What each agent broadcasts as ``waiting`` (N,) ∈ [0, 1], from its own row of ``obs`` (its position,
        routed goal, broadcast velocity ``u_last`` and the obstacles it senses; its neighbours' broadcasts are not
        read); None where the formulation has no such signal (it then broadcasts 0)."""
        if not isinstance(obs, ObservationBatch):
            raise InvalidInputError(f"waiting() takes an ObservationBatch (ObservationBatch.single(obs) for one "
                                    f"robot). Got: {type(obs).__name__}")
        fn = self.formulation.waiting
        if fn is None:
            return None
        if validate:
            obs.validate()
        return fn(self.gains(obs.dim), obs.arrays())

    def _scalar(self, d: int) -> bool:
        """Whether ω is one rate about a per-agent axis (the formulation's scalar rate, in 3D only)."""
        return self.formulation.scalar_rate and d == 3

    def commands(self, qp: QPBatch, sol: QPSolution) -> CommandBatch:
        """The commands of solved QPs ``qp`` (the fallback where a solution is missing, limits kept)."""
        lay = qp.layout
        scalar = self._scalar(lay.dim)
        axis = qp.axis if qp.axis is not None else np.zeros((sol.z.shape[0], 3))
        u, omega, delta, fallback = commands_from(
            np.ascontiguousarray(sol.z), sol.status.astype(np.int64), np.asarray(qp.degenerate),
            np.ascontiguousarray(axis), scalar, self._method != "clf-cbf", float(self._params.omega_c), lay.dim,
            lay.n_rot)
        u = within_limits(qp, u, fallback, self._solver)
        return CommandBatch(
            u=u, omega=omega, delta=delta, zeta=qp.zeta, risk=qp.risk, fallback=fallback,  # type: ignore[arg-type]
            status=sol.status, row_active=sol.active & ~fallback[:, None], row_present=qp.present, layout=lay,
            axis=qp.axis if scalar else None,
        )


@lru_cache(maxsize=512)
def _layout(n_others: int, d: int, bounded: bool, n_extra: int, n_limits: int) -> RowLayout:
    return RowLayout(n_others=n_others, dim=d, n_rot=1 if d == 2 else 3, bounded=bounded, n_extra=n_extra,
                     n_limits=n_limits)


def _batch(a: kernel.QPArrays, lay: RowLayout) -> QPBatch:
    return QPBatch(H_diag=a.H, f=a.f, A=a.A, b=a.b, present=a.present, layout=lay, zeta=a.zeta, risk=a.risk,
                   degenerate=a.degenerate, axis=a.axis)


def _check_risks(obs: ObservationBatch) -> None:
    """responsibility="risk" needs every sensed neighbour's broadcast risk (obstacles have none)."""
    needs = obs.mask & ~obs.other_static & ~np.isfinite(obs.other_risk)
    if needs.any():
        i, j = (int(v) for v in np.argwhere(needs)[0])
        raise InvalidInputError(
            f'responsibility="risk" needs every neighbour\'s broadcast risk; agent {i} lacks it for neighbour '
            f"slot {j} (set neighbor_risk)")
