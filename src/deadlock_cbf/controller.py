"""The three decentralized controllers of the paper, one code path for a batch of agents and for one robot.

* ``clf-cbf``               — the decentralized CLF-CBF QP of Eq. 7 (variables u, δ; ω ≡ 0).
* ``deadlock-resolution``   — Eq. 20 with ζ_i ≡ 1 (Reis et al.'s always-on resolution).
* ``adaptive``              — Eq. 20 with ζ_i = ζ(R_i) from the CBF-inspired risk (Eq. 17–18): the paper's method.

Each agent's QP uses only its own :class:`~deadlock_cbf.observation.Observation`; the batch path evaluates N such
QPs at once (agent axis first) and is what the single-agent path calls with N = 1.

Example:
    >>> import numpy as np
    >>> from deadlock_cbf import Controller, Observation
    >>> obs = Observation(x=[-10.0, 0.0], goal=[10.0, 0.0], radius=2.0, Q=np.pi / 2,
    ...                   neighbor_x=[[10.0, 0.0]], neighbor_radius=[2.0])
    >>> cmd = Controller("adaptive").command(obs)
    >>> cmd.u.shape
    (2,)
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from . import fastpath
from .certificates import (
    Barrier,
    DeadlockMeasure,
    DistanceBarrier,
    ExtendedCLF,
    PairwiseCollinearity,
    RotatedQuadraticCLF,
)
from .commands import Command, CommandBatch
from .errors import InvalidInputError, InvalidParameterError
from .fallback import commands_from
from .formulations import FORMULATIONS, Extras, Formulation
from .observation import Observation, ObservationBatch
from .params import Params
from .qp import QPBatch
from .solvers import QPSolution, get_backend, solution_from, solve_batch

__all__ = ["METHODS", "Controller", "CommandBatch", "Command"]

Array = NDArray[np.float64]

METHODS: tuple[str, ...] = ("clf-cbf", "deadlock-resolution", "adaptive")

#: Risks are clamped to at least this before forming W_i = R_j / (R_i + R_j) (reference.md pitfall 6).
_RISK_FLOOR = 1e-9


class Controller:
    """A decentralized controller: ``method`` with ``params``, solved by the QP backend ``solver``.

    Args:
        method: one of :data:`METHODS`.
        params: parameters (default: the library defaults, :class:`Params()`).
        solver: QP backend name (see :mod:`deadlock_cbf.solvers`).
        clf: the extended CLF V_q (default: the paper's rotated ‖x − g‖²).
        barrier: the pairwise barrier h_ij (default: the paper's distance barrier).
        measure: the deadlock measure D_ij (default: Reis et al.'s pairwise collinearity).
    """

    def __init__(
        self,
        method: str = "adaptive",
        params: Params | None = None,
        *,
        solver: str = "numba",
        clf: ExtendedCLF | None = None,
        barrier: Barrier | None = None,
        measure: DeadlockMeasure | None = None,
    ) -> None:
        if method not in METHODS:
            raise InvalidParameterError(f"unknown method {method!r}; choose one of {', '.join(METHODS)}")
        if params is not None and not isinstance(params, Params):
            raise InvalidParameterError(f"params must be a deadlock_cbf.Params. Got: {type(params).__name__}")
        get_backend(solver)
        self.method = method
        self.params = params if params is not None else Params()
        self.solver = solver
        self.clf: ExtendedCLF = clf if clf is not None else RotatedQuadraticCLF()
        self.barrier: Barrier = barrier if barrier is not None else DistanceBarrier()
        self.measure: DeadlockMeasure = measure if measure is not None else PairwiseCollinearity()
        self.formulation: Formulation = FORMULATIONS[self.params.formulation]()

    def __setattr__(self, name: str, value: object) -> None:
        super().__setattr__(name, value)
        if name in ("method", "params", "clf", "barrier", "measure", "solver"):
            self.__dict__.pop("_packed", None)  # the compiled path's view of this controller is stale
        if name == "params" and isinstance(value, Params):  # the formulation follows the parameters
            super().__setattr__("formulation", FORMULATIONS[value.formulation]())

    # ------------------------------------------------------------------ risk and commands
    def risk(self, obs: ObservationBatch) -> Array:
        """The risk R_i (N,) of each agent, as it would broadcast it (Eq. 17 for the paper formulation)."""
        return self.formulation.risk(self, obs)

    def command(self, obs: Observation) -> Command:
        """The command of one agent from its own :class:`Observation` (the deployment path)."""
        if not isinstance(obs, Observation):
            raise InvalidInputError(f"command() takes an Observation. Got: {type(obs).__name__}")
        if self.solver == "numba":
            cmd = fastpath.command_one(self, obs)
            if cmd is not None:
                return cmd
        return self.command_batch(ObservationBatch.single(obs), validate=False)[0]  # validated on construction

    def command_batch(self, obs: ObservationBatch, validate: bool = True) -> CommandBatch:
        """Commands of N agents, each from its own observation (row ``i`` of ``obs``)."""
        if validate:
            obs.validate()
        if self.solver == "numba" and fastpath.supported(self, obs.dim):
            qp, z, lam, status, extras = fastpath.build_and_solve(self, obs)
            return self._commands(qp, solution_from(qp, z, lam, status), extras)
        qp, extras = self.build(obs)
        sol = solve_batch(qp, self.solver)
        return self._commands(qp, sol, extras)

    def build(self, obs: ObservationBatch) -> tuple[QPBatch, Extras]:
        """Assemble the N QPs of ``obs`` with the formulation of ``params.formulation``."""
        return self.formulation.build(self, obs)

    def next_rotation(self, Q: Array, cmd: CommandBatch, dt: float) -> Array:
        """Each agent's rotation state after applying ``cmd`` for ``dt`` [s]."""
        return self.formulation.next_rotation(self, Q, cmd.omega, cmd.axis, dt)

    def broadcast_velocity(self, previous: Array, u: Array, dt: float) -> Array:
        """The velocity each agent broadcasts after applying ``u`` (the paper: ``u`` itself)."""
        return self.formulation.broadcast_velocity(self, previous, u, dt)

    def _commands(self, qp: QPBatch, sol: QPSolution, extras: Extras) -> CommandBatch:
        lay = qp.layout
        n = sol.z.shape[0]
        axis = extras.axis if extras.axis is not None else np.zeros((n, lay.n_rot))
        u, omega, delta, fallback = commands_from(
            np.ascontiguousarray(sol.z), sol.status.astype(np.int64), extras.degenerate, np.ascontiguousarray(axis),
            extras.axis is not None, self.method != "clf-cbf", float(self.params.omega_c), lay.dim, lay.n_rot)
        return CommandBatch(
            u=u, omega=omega, delta=delta, zeta=extras.zeta, risk=extras.risk, fallback=fallback,
            status=sol.status, active=sol.active & ~fallback[:, None], row_mask=qp.mask, layout=lay,
            axis=extras.axis,
        )

    # ------------------------------------------------------------------ helpers for the formulations
    def rotation_center(self, d: int) -> Array:
        """The rotation centre c of V_q (d,): ``params.rotation_center`` or the origin."""
        c = self.params.rotation_center
        if c is None:
            return np.zeros(d)
        if len(c) != d:
            raise InvalidParameterError(
                f"rotation_center has {len(c)} coordinates but the agents are {d}-dimensional. "
                f"Got: rotation_center={list(c)}"
            )
        return np.asarray(c, dtype=float)

    @staticmethod
    def others_u(obs: ObservationBatch) -> Array:
        """Broadcast velocities of the sensed others, zero for static obstacles (N, K, d)."""
        return np.where(obs.other_static[..., None], 0.0, obs.other_u)

    def weights(self, obs: ObservationBatch, risk: Array) -> Array:
        """Responsibility W_i for each sensed other (N, K): 1 for obstacles (Lemma 2, W_i + W_j = 1)."""
        if self.params.responsibility == "equal":
            w = np.full(obs.mask.shape, 0.5)
        else:
            needs = obs.mask & ~obs.other_static & ~np.isfinite(obs.other_risk)
            if needs.any():
                i, j = (int(v) for v in np.argwhere(needs)[0])
                raise InvalidInputError(
                    f'responsibility="risk" needs every neighbour\'s broadcast risk; agent {i} lacks it for '
                    f"neighbour slot {j} (set neighbor_risk)"
                )
            ri = np.maximum(risk, _RISK_FLOOR)[:, None]
            rj = np.maximum(np.nan_to_num(obs.other_risk, nan=1.0), _RISK_FLOOR)
            w = rj / (ri + rj)
        return np.where(obs.other_static, 1.0, w)
