"""One robot's controller with the state it keeps between control cycles: the per-robot object.

A robot running the paper's controller keeps, between cycles, its rotation state Q (the virtual goal's rotation,
Section IV-B), the velocity it broadcasts (the applied one for the ``paper`` formulation, its low-pass for the
``roundabout``) and its last command.  :class:`Agent` carries them, so a robot loop is::

    agent = Agent(Controller("adaptive"), goal=[10.0, 0.0], radius=2.0)
    while running:
        x = my_position()                                   # own position (the controlled point)
        others = received_broadcasts()                      # neighbours' Broadcast messages
        cmd = agent.step(x, neighbors=others, dt=0.05)      # this cycle's command (and the state update)
        send_velocity(cmd.u)
        publish(agent.broadcast(x))                         # what the neighbours receive next cycle

Driving every agent of a scenario through its own :class:`Agent`, with observations built from the world and the
broadcasts of the previous cycle, reproduces :func:`deadlock_cbf.simulate` (tests check it to 1e-12).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .commands import Command
from .controller import Controller
from .equations.so import turn_axis
from .errors import InvalidInputError
from .observation import Observation, as_array
from .rotation import initial_rotation

__all__ = ["Agent", "Broadcast"]

Array = NDArray[np.float64]


class Broadcast(NamedTuple):
    """What a robot sends its neighbours each cycle."""

    x: Array  #: (d,) position [length]
    u: Array  #: (d,) broadcast velocity [length/s]
    risk: float  #: its risk R_i (NaN before its first command)
    radius: float  #: its safety radius [length]


class Agent:
    """One robot: a :class:`Controller`, its goal and radius, and the state it keeps between cycles.

    Args:
        controller: the controller (method, parameters, solver); several agents may share one.
        goal: (d,) goal [length].  radius: safety radius r_i [length].
    """

    def __init__(self, controller: Controller, goal: ArrayLike, radius: float) -> None:
        if not isinstance(controller, Controller):
            raise InvalidInputError(f"controller must be a deadlock_cbf.Controller. Got: {type(controller).__name__}")
        self.controller = controller
        self.goal = as_array("goal", goal, (None,))
        d = self.goal.shape[0]
        if d not in (2, 3):
            raise InvalidInputError(f"goal must have 2 or 3 coordinates. Got shape {self.goal.shape}")
        self.radius = float(as_array("radius", radius, ()))
        if not self.radius > 0:
            raise InvalidInputError(f"radius must be > 0. Got radius={self.radius!r}")
        self.Q: Array = initial_rotation(controller.formulation.initial_angle(controller.params), d, 1)[0]
        self.u_broadcast: Array = np.zeros(d)  #: the velocity it broadcasts (and uses in its own risk)
        self.last: Command | None = None  #: the last command

    def observe(self, x: ArrayLike, neighbors: Sequence[Broadcast] = (), obstacle_x: ArrayLike | None = None,
                obstacle_radius: ArrayLike | None = None, obstacle_u: ArrayLike | None = None) -> Observation:
        """This robot's :class:`Observation`: own position ``x`` and state, the neighbours' broadcasts, sensed
        obstacles."""
        d = self.goal.shape[0]
        nb = list(neighbors)
        risk = [b.risk for b in nb]
        return Observation(  # the Observation validates and converts every array
            x=x, goal=self.goal, radius=self.radius, Q=self.Q, u_last=self.u_broadcast,  # type: ignore[arg-type]
            neighbor_x=np.array([b.x for b in nb], dtype=float).reshape(-1, d),
            neighbor_radius=np.array([b.radius for b in nb], dtype=float),
            neighbor_u=np.array([b.u for b in nb], dtype=float).reshape(-1, d),
            neighbor_risk=np.array(risk, dtype=float) if nb and np.all(np.isfinite(risk)) else None,
            obstacle_x=obstacle_x, obstacle_radius=obstacle_radius, obstacle_u=obstacle_u)  # type: ignore[arg-type]

    def step(self, x: ArrayLike, neighbors: Sequence[Broadcast] = (), dt: float = 0.05, *,
             obstacle_x: ArrayLike | None = None, obstacle_radius: ArrayLike | None = None,
             obstacle_u: ArrayLike | None = None) -> Command:
        """This cycle's command from what the robot senses now; then advance its rotation state and broadcast
        velocity by ``dt`` [s] (the command is assumed applied for dt)."""
        if not (isinstance(dt, (int, float)) and not isinstance(dt, bool) and np.isfinite(dt) and dt > 0):
            raise InvalidInputError(f"dt must be a positive number of seconds. Got dt={dt!r}")
        obs = self.observe(x, neighbors, obstacle_x, obstacle_radius, obstacle_u)
        cmd = self.controller.command(obs)
        ctl = self.controller
        self.Q = ctl.formulation.next_rotation(ctl.params, ctl.method, self.Q[None], cmd.omega[None],
                                               _axis(obs, self.goal.shape[0]), float(dt))[0]
        self.u_broadcast = self.controller.broadcast_velocity(self.u_broadcast[None], cmd.u[None], float(dt))[0]
        self.last = cmd
        return cmd

    def broadcast(self, x: ArrayLike) -> Broadcast:
        """The message for the neighbours: position ``x``, broadcast velocity, risk of the last command, radius."""
        risk = float("nan") if self.last is None else float(self.last.risk)
        return Broadcast(x=as_array("x", x, self.goal.shape), u=self.u_broadcast.copy(), risk=risk,
                         radius=self.radius)


def _axis(obs: Observation, d: int) -> Array:
    """(1, 3): in 3D the turning axis the kernel used this cycle (a scalar-rate formulation's ω is rate · axis)."""
    axis = np.zeros(3)
    if d == 3:
        turn_axis(obs.x, obs.goal, axis)
    return axis[None]
