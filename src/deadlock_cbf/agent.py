"""One robot's controller with the state it keeps between control cycles: the per-robot object.

A robot running the paper's controller keeps, between cycles, its rotation state Q (the virtual goal's rotation,
Section IV-B), the velocity it broadcasts (the applied one for the ``paper`` formulation, its low-pass for the
``roundabout``) and its last command.  :class:`Agent` carries them, so a robot loop is::

    agent = Agent(Controller("adaptive"), goal=[10.0, 0.0], radius=2.0)
    agent.warm_up(my_position())                            # compile every kernel now, not in a cycle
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

from . import detour
from .commands import Command
from .controller import Controller
from .detour import Detour, detoured
from .errors import InvalidInputError, ScenarioError
from .limits import Limits, limit_rows
from .observation import Observation, ObservationBatch, as_array
from .robots import RobotProfile, robots_of
from .rotation import initial_rotation
from .routing import Router
from .routing import warm_up as route_warm_up
from .scenarios import MAPPINGS

__all__ = ["Agent", "Broadcast"]

Array = NDArray[np.float64]


class Broadcast(NamedTuple):
    """What a robot sends its neighbours each cycle."""

    x: Array  #: (d,) position [length]
    u: Array  #: (d,) broadcast velocity [length/s]
    risk: float  #: its risk R_i (NaN before its first command)
    radius: float  #: its safety radius [length]
    #: its last command was a fallback (it could not keep its half of a barrier); ``u`` is then the velocity it
    #: applied, and the receivers take the whole barrier (:func:`~deadlock_cbf.sensing.pressed_neighbours`)
    pressed: bool = False
    #: how little progress it makes towards its goal while away from it, ∈ [0, 1] (:meth:`Controller.waiting`;
    #: 0: not waiting, or a formulation without the signal); the default formulation's agents at their goals make
    #: room for it
    waiting: float = 0.0


class Agent:
    """One robot: a :class:`Controller`, its goal and radius, and the state it keeps between cycles.

    Args:
        controller: the controller (method, parameters, solver); several agents may share one.
        goal: (d,) goal [length].  radius: safety radius r_i [length].
        robot: its robot profile (a :class:`~deadlock_cbf.robots.RobotProfile` or a built-in name), whose limits
            go into its QP each cycle (:mod:`deadlock_cbf.limits`); None: unlimited.
        length_unit: the unit of the lengths [m] (profiles are in metres).
        projection_distance: for a unicycle (differential drive), l of the near-identity map [length]: ``x`` is
            then the point l ahead of the body and :meth:`step` needs the heading; None: a single integrator.
        unicycle_mapping: "exact" (the simulator's default) or "paper" (Eq. 21), how u becomes (v, ω).
        static_map: the static obstacles the robot knows, (centres (M, d), radii (M,)) [length]: with the
            parameter ``route: geodesic`` it steers along its shortest path round them wherever they hide its goal
            (:mod:`deadlock_cbf.routing`; planned once, at the first cycle).  None: straight at the goal.
        workspace: (P, d) points the route's grid must cover besides the goal, the map and the first position.
    """

    def __init__(self, controller: Controller, goal: ArrayLike, radius: float, *,
                 robot: RobotProfile | str | None = None, length_unit: float = 1.0,
                 projection_distance: float | None = None, unicycle_mapping: str = "exact",
                 static_map: tuple[ArrayLike, ArrayLike] | None = None, workspace: ArrayLike | None = None) -> None:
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
        dyn = "single_integrator" if projection_distance is None else "unicycle"
        if dyn == "unicycle" and (d != 2 or not (isinstance(projection_distance, (int, float))
                                                and projection_distance > 0)):
            raise InvalidInputError(f"a unicycle agent is planar with projection_distance > 0. Got d={d}, "
                                    f"projection_distance={projection_distance!r}")
        if unicycle_mapping not in MAPPINGS:
            raise InvalidInputError(f"unicycle_mapping must be one of {MAPPINGS}. Got {unicycle_mapping!r}")
        self.dynamics, self.projection_distance, self.unicycle_mapping = dyn, projection_distance, unicycle_mapping
        try:
            profiles = robots_of("agent", robot, 1, dyn, 0.0, length_unit)  # ω_max·dt is checked each step
        except ScenarioError as exc:
            raise InvalidInputError(str(exc)) from None
        self.limits: Limits | None = None if profiles is None else Limits.of(profiles, length_unit)
        self.u_applied: Array = np.zeros(d)  #: the last applied command
        self.vw: Array = np.zeros(2)  #: a unicycle's last (v, ω)
        self._map = None if static_map is None or controller.params.route == "none" else _static_map(static_map, d)
        self._workspace = np.zeros((0, d)) if workspace is None else as_array("workspace", workspace, (None, d))
        self._router: Router | None = None
        self._clock = np.zeros(1)  #: its net time waiting [s] (:mod:`deadlock_cbf.detour`)
        self._detours: tuple[Detour | None, ...] = ()  #: its detour's route, or none
        #: the obstacles (centres, radii, velocities) sensed at the last cycle, read by :meth:`broadcast`
        self._sensed: tuple[ArrayLike | None, ArrayLike | None, ArrayLike | None] = (None, None, None)

    def routed_goal(self, x: Array) -> Array:
        """The goal (d,) the controller steers to from ``x`` (d,): the goal, or with a static map and ``route:
        geodesic`` the routed goal (:mod:`deadlock_cbf.routing`); on a detour, its detour's
        (:mod:`deadlock_cbf.detour`)."""
        if self._detours:
            return detoured(self.goal[None], x[None], self._detours)[0]
        if self._map is None:
            return self.goal
        if self._router is None:
            self._router = Router(self.goal[None], np.array([self.radius]), *self._map,
                                  np.concatenate([self._workspace, x[None]]))
        return self._router.goals(x[None])[0]

    def observe(self, x: ArrayLike, neighbors: Sequence[Broadcast] = (), obstacle_x: ArrayLike | None = None,
                obstacle_radius: ArrayLike | None = None, obstacle_u: ArrayLike | None = None,
                dt: float = 0.05, heading: float | None = None) -> Observation:
        """This robot's :class:`Observation`: own position ``x`` and state, the neighbours' broadcasts, sensed
        obstacles, and its limit rows for a cycle of ``dt`` [s] at ``heading`` [rad] (unicycles)."""
        d = self.goal.shape[0]
        la = lb = None
        if self.limits is not None:
            if self.dynamics == "unicycle" and self.limits.omega_max[0] * dt > 1.0:
                raise InvalidInputError(f"the robot turns {self.limits.omega_max[0]:g} rad/s, more than 1 rad per "
                                        f"cycle of dt = {dt:g} s; use a shorter cycle")
            la, lb = (a[0] for a in limit_rows(
                self.limits, self.dynamics, dt, u_prev=self.u_applied[None], pose=self._pose(heading),
                vw_prev=self.vw[None], projection_distance=self.projection_distance or 0.0,
                mapping=self.unicycle_mapping))
        self._sensed = (obstacle_x, obstacle_radius, obstacle_u)
        nb = [b for b in neighbors if not b.pressed]
        risk = [b.risk for b in nb]
        pressed = [b for b in neighbors if b.pressed]  # sensed as moving obstacles (W = 1) with their velocity
        if pressed:
            obstacle_x, obstacle_radius, obstacle_u = _with_pressed(d, pressed, obstacle_x, obstacle_radius,
                                                                    obstacle_u)
        goal = self.goal if self._map is None else self.routed_goal(as_array("x", x, self.goal.shape))
        return Observation(  # the Observation validates and converts every array
            x=x, goal=goal, radius=self.radius, Q=self.Q,  # type: ignore[arg-type]
            u_last=self.u_broadcast,
            neighbor_x=np.array([b.x for b in nb], dtype=float).reshape(-1, d),
            neighbor_radius=np.array([b.radius for b in nb], dtype=float),
            neighbor_u=np.array([b.u for b in nb], dtype=float).reshape(-1, d),
            neighbor_risk=np.array(risk, dtype=float) if nb and np.all(np.isfinite(risk)) else None,
            neighbor_waiting=np.array([b.waiting for b in nb], dtype=float) if nb else None,
            obstacle_x=obstacle_x, obstacle_radius=obstacle_radius, obstacle_u=obstacle_u,  # type: ignore[arg-type]
            limit_A=la, limit_b=lb)

    def _pose(self, heading: float | None) -> Array | None:
        if self.dynamics != "unicycle":
            return None
        if heading is None or not np.isfinite(heading):
            raise InvalidInputError(f"a unicycle agent needs its heading [rad] each cycle. Got heading={heading!r}")
        return np.array([[0.0, 0.0, float(heading)]])  # the limit rows use the heading only

    def step(self, x: ArrayLike, neighbors: Sequence[Broadcast] = (), dt: float = 0.05, *,
             obstacle_x: ArrayLike | None = None, obstacle_radius: ArrayLike | None = None,
             obstacle_u: ArrayLike | None = None, heading: float | None = None) -> Command:
        """This cycle's command from what the robot senses now; then advance its rotation state and broadcast
        velocity by ``dt`` [s] (the command is assumed applied for dt).  A unicycle passes its ``heading`` [rad];
        its (v, ω) for this cycle is then :attr:`vw`."""
        if not (isinstance(dt, (int, float)) and not isinstance(dt, bool) and np.isfinite(dt) and dt > 0):
            raise InvalidInputError(f"dt must be a positive number of seconds. Got dt={dt!r}")
        obs = self.observe(x, neighbors, obstacle_x, obstacle_radius, obstacle_u, float(dt), heading)
        cmd = self.controller.command(obs)
        ctl = self.controller
        self.Q = ctl.formulation.next_rotation(ctl.params, ctl.method, self.Q[None], cmd.omega[None],
                                               np.zeros((1, 3)) if cmd.axis is None else cmd.axis[None],
                                               float(dt))[0]
        self.u_broadcast = self.controller.broadcast_velocity(self.u_broadcast[None], cmd.u[None], float(dt))[0]
        after = ctl.detour_after
        if after > 0.0:  # its own waiting runs its detour clock (as the simulator's)
            own = ObservationBatch.single(obs)
            empty = (np.zeros((0, self.goal.shape[0])), np.zeros(0))
            self._clock, self._detours = detour.step(
                self._clock, self._detours, own, ctl.waiting(own, validate=False), self.goal[None],
                lambda i: self._map or empty, float(dt), after, ctl.params.gamma, ctl.params.stall_speed)
        self.last = cmd
        self.u_applied = cmd.u.copy()
        pose = self._pose(heading)
        if pose is not None:
            from .simulator import unicycle_commands

            self.vw = unicycle_commands(pose, cmd.u[None], float(self.projection_distance),  # type: ignore[arg-type]
                                        float(dt) if self.unicycle_mapping == "exact" else None)[0]
        return cmd

    def warm_up(self, x: ArrayLike, dt: float = 0.05, *, obstacle_x: ArrayLike | None = None,
                obstacle_radius: ArrayLike | None = None, heading: float | None = None) -> None:
        """Compile (or load from numba's cache) every kernel a cycle of this agent can call, by throwaway cycles
        from ``x`` on copies of it (its own state is left as it was): a free one among the obstacles given, an
        infeasible one (discs overlapping it on both sides: the least-violation fallback) and a detour's route
        query.  Call it before the control loop: on a cold cache the first cycle, the first fallback and the first
        detour would each be late by their compilation (about 35 s in all on a 2-core machine)."""
        import copy

        x = as_array("x", x, self.goal.shape)
        r, side = self.radius, np.zeros_like(x)
        side[0] = 1.5 * r
        far = Broadcast(x=x + 1e3 * r, u=np.zeros_like(x), risk=0.0, radius=r)
        copy.deepcopy(self).step(x, neighbors=[far], dt=dt, obstacle_x=obstacle_x, obstacle_radius=obstacle_radius,
                                 heading=heading)
        copy.deepcopy(self).step(x, neighbors=[far], dt=dt, obstacle_x=np.stack([x + side, x - side]),
                                 obstacle_radius=np.full(2, r), heading=heading)
        if self.controller.detour_after > 0.0:
            route_warm_up()

    def broadcast(self, x: ArrayLike, obstacle_x: ArrayLike | None = None, obstacle_radius: ArrayLike | None = None,
                  obstacle_u: ArrayLike | None = None) -> Broadcast:
        """The message for the neighbours: position ``x``, broadcast velocity, risk of the last command, radius,
        whether that command was a least-violation fallback (then ``u`` is the velocity it applied), and how much
        it waits (stalled at ``x`` away from its goal; read from the obstacles it senses at ``x``, or, when none
        are given, from those of its last :meth:`step`)."""
        risk = float("nan") if self.last is None else float(self.last.risk)
        pressed = bool(self.last is not None and self.last.fallback and self.controller.formulation.soft_fallback)
        u = self.u_applied if pressed else self.u_broadcast
        x = as_array("x", x, self.goal.shape)
        if obstacle_x is None and obstacle_radius is None and obstacle_u is None:
            obstacle_x, obstacle_radius, obstacle_u = self._sensed
        own = Observation(x=x, goal=self.routed_goal(x), radius=self.radius, Q=self.Q,
                          u_last=self.u_broadcast, obstacle_x=obstacle_x,  # type: ignore[arg-type]
                          obstacle_radius=obstacle_radius, obstacle_u=obstacle_u)  # type: ignore[arg-type]
        wait = self.controller.waiting(ObservationBatch.single(own), validate=False)  # validated on construction
        return Broadcast(x=x, u=u.copy(), risk=risk, radius=self.radius, pressed=pressed,
                         waiting=0.0 if wait is None else float(wait[0]))


def _static_map(static_map: tuple[ArrayLike, ArrayLike], d: int) -> tuple[Array, Array] | None:
    """(centres (M, d), radii (M,)) of a robot's static map, checked; None for an empty map."""
    if not isinstance(static_map, (tuple, list)) or len(static_map) != 2:
        raise InvalidInputError(f"static_map must be (centres (M, {d}), radii (M,)). Got {static_map!r}")
    ox = as_array("static_map centres", static_map[0], (None, d))
    orad = as_array("static_map radii", static_map[1], (ox.shape[0],))
    if not np.all(orad > 0):
        raise InvalidInputError(f"static_map radii must be > 0. Got {orad[orad <= 0][:3]}")
    return (ox, orad) if len(orad) else None


def _with_pressed(d: int, pressed: Sequence[Broadcast], obstacle_x: ArrayLike | None,
                  obstacle_radius: ArrayLike | None, obstacle_u: ArrayLike | None) -> tuple[Array, Array, Array]:
    """The sensed obstacles followed by the pressed neighbours (as moving obstacles with their velocity)."""
    ox = np.zeros((0, d)) if obstacle_x is None else np.asarray(obstacle_x, dtype=float).reshape(-1, d)
    orad = np.zeros(0) if obstacle_radius is None else np.asarray(obstacle_radius, dtype=float).reshape(-1)
    ou = np.zeros_like(ox) if obstacle_u is None else np.asarray(obstacle_u, dtype=float).reshape(-1, d)
    return (np.vstack([ox, [b.x for b in pressed]]), np.concatenate([orad, [b.radius for b in pressed]]),
            np.vstack([ou, [b.u for b in pressed]]))
