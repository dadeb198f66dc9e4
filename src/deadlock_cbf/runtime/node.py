"""One robot's control loop: its own pose and its neighbours' broadcasts in, its command and broadcast out.

:class:`RobotNode` wraps the per-robot :class:`~deadlock_cbf.agent.Agent` — the controller code of the simulator,
unchanged — with what a process on a robot needs:

* a :class:`Backend` (in-process for tests and ``fleet-sim``'s own loop, Zenoh, ROS 2 over ``rmw_zenoh``) that
  delivers the newest own pose and the broadcasts received since the last cycle, and sends the command and the
  broadcast.  Backends never call the controller; the node never blocks on the backend;
* what a robot broadcasts: where its controlled point will be at the next cycle if its command is executed
  (x + dt·u for the exact single-integrator and unicycle maps), stamped with that time; a receiver moves each
  neighbour's position on to its own cycle time with the broadcast velocity (at most one period either way) — in
  lockstep that is exactly where the neighbour is, as in the simulator, so a fleet of nodes reproduces
  :func:`~deadlock_cbf.simulate` (tests check it); clocks of different machines must agree (NTP, chrony) to well
  below a period;
* a :class:`NeighbourTable` with the dropout policy: a neighbour heard within ``stale_after`` cycles is a
  cooperating neighbour (its broadcast velocity, risk, "pressed" flag); one silent for longer, or whose liveliness
  token went (its process died), has stopped — every robot's command watchdog stops it within ``stale_after``
  periods of its last command (:mod:`.fleet`) — somewhere on its way at its broadcast velocity ū, from one period
  before its last broadcast's stamp (it may have stopped before it got there) to w = ``stale_after`` periods after
  it: it is a **static obstacle covering that way**, the disc centred at x + ((w − T)/2)·ū of radius
  r + ((w + T)/2)·‖ū‖ (T the period), until it is heard again — or, with ``forget_after`` set, silent for that
  many cycles (by default it is never forgotten: a robot that died is still where it stopped);
* no motion on an old pose: with its own newest pose older than ``stale_after`` periods it sends a zero command
  and no broadcast (its neighbours take it for stopped, and it is);
* a :class:`Rate` limiter that paces the cycles at the fleet's rate and counts the late ones (a late cycle starts
  the next one at once: no burst of catch-up cycles).

Units: the wire is in metres (:mod:`.wire`), the controller in the fleet file's unit (``length_unit`` [m]).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

from ..agent import Agent, Broadcast
from ..controller import Controller
from ..params import preset
from ..simulator import _unicycle_step, controlled_points, initial_poses
from .fleet import Fleet
from .wire import Pose, Twist

__all__ = ["Backend", "NeighbourTable", "NodeReport", "Rate", "RobotNode", "agent_of", "controller_of", "warm_up"]

Array = NDArray[np.float64]


class Backend(Protocol):
    """What a robot process exchanges with the world; all lengths in metres."""

    def pose(self) -> Pose | None:
        """The newest own pose received (None before the first)."""

    def broadcasts(self) -> list[tuple[str, float, Broadcast]]:
        """The neighbours' broadcasts received since the last call (robot name, stamp [s], message), oldest
        first."""

    def departed(self) -> list[str]:
        """Robots whose liveliness ended since the last call."""

    def send(self, cmd: Twist, broadcast: Broadcast | None, t: float) -> None:
        """Publish this cycle's command and broadcast (stamp ``t`` [s]); ``None``: the command alone."""

    def close(self) -> None:
        """Release everything; never hangs."""


class Rate:
    """Paces a loop at ``hz``: :meth:`sleep` waits for the next tick and says whether this cycle ran late."""

    def __init__(self, hz: float, clock: Callable[[], float] = time.monotonic,
                 sleep: Callable[[float], None] = time.sleep) -> None:
        self.period, self.clock, self._sleep = 1.0 / hz, clock, sleep
        self.next = clock() + self.period
        self.late = 0  #: cycles that overran their period

    def sleep(self) -> bool:
        now = self.clock()
        if now > self.next:
            self.late += 1
            self.next = now + self.period  # start the next cycle now, no catch-up burst
            return True
        self._sleep(self.next - now)
        self.next += self.period
        return False


@dataclass
class _Heard:
    stamp: float
    msg: Broadcast
    age: int = 0  #: cycles since it was heard
    departed: bool = False


class NeighbourTable:
    """The neighbours a robot has heard, with the dropout policy of the module docstring."""

    def __init__(self, stale_after: int, forget_after: int | None = None) -> None:
        self.stale_after, self.forget_after = stale_after, forget_after
        self.heard: dict[str, _Heard] = {}

    def update(self, received: list[tuple[str, float, Broadcast]], departed: list[str]) -> None:
        """One cycle: everyone ages, the newly heard are fresh, the departed are marked, the long silent go."""
        for h in self.heard.values():
            h.age += 1
        for name, stamp, msg in received:
            old = self.heard.get(name)
            if old is not None and stamp < old.stamp:
                continue  # an older message arriving late
            self.heard[name] = _Heard(stamp, msg, departed=old is not None and old.departed)
        for name in departed:
            if name in self.heard:
                self.heard[name].departed = True
        if self.forget_after is not None:
            self.heard = {n: h for n, h in self.heard.items() if h.age <= self.forget_after}

    def split(self, t: float, period: float) -> tuple[list[Broadcast], list[Broadcast]]:
        """(cooperating neighbours with their positions moved on to time ``t`` [s] by their velocity — back by at
        most one ``period``, on by at most the staleness window w —, silent or departed ones as static discs
        covering their way at their velocity from one period back to w on (module docstring), zero velocity)."""
        live, silent = [], []
        w = self.stale_after * period
        for h in self.heard.values():
            x, u = np.asarray(h.msg.x), np.asarray(h.msg.u)
            if h.age <= self.stale_after and not h.departed:
                lead = min(max(t - h.stamp, -period), w)
                live.append(h.msg._replace(x=x + lead * u))
            else:
                silent.append(h.msg._replace(x=x + 0.5 * (w - period) * u, u=np.zeros_like(u),
                                             radius=h.msg.radius + 0.5 * (w + period) * float(np.linalg.norm(u))))
        return live, silent


@dataclass
class NodeReport:
    """What a robot's run did."""

    name: str
    cycles: int = 0
    late: int = 0  #: cycles that overran the period
    stalled: int = 0  #: cycles skipped by the ``sim.stall`` fault
    no_pose: int = 0  #: cycles without an own pose yet (zero command sent)
    stale_pose: int = 0  #: cycles whose newest own pose was older than the staleness window (zero command sent)
    reached_s: float | None = None  #: time of arrival [s since start]
    compute_ms: list[float] = field(default_factory=list)  #: controller time per cycle [ms]
    #: pose stamp -> command sent, per cycle [ms]: transport, waiting for the cycle, and the cycle's own work
    latency_ms: list[float] = field(default_factory=list)
    fallbacks: int = 0

    def summary(self) -> dict[str, object]:
        c = np.asarray(self.compute_ms) if self.compute_ms else np.zeros(1)
        return {"robot": self.name, "cycles": self.cycles, "late_cycles": self.late, "stalled_cycles": self.stalled,
                "no_pose_cycles": self.no_pose,
                "stale_pose_cycles": self.stale_pose,
                "reached_s": self.reached_s, "fallbacks": self.fallbacks,
                "compute_ms_median": float(np.median(c)), "compute_ms_p99": float(np.percentile(c, 99)),
                "compute_ms_max": float(c.max()), **_percentiles("latency_ms", self.latency_ms)}


def controller_of(fleet: Fleet) -> Controller:
    """The fleet's controller: its method, the scenario's preset and parameter overrides."""
    sc = fleet.scenario
    return Controller(fleet.method, preset(sc.preset or "roundabout").replace(**dict(sc.params)))


def agent_of(fleet: Fleet, i: int, controller: Controller | None = None) -> Agent:
    """Robot i's :class:`~deadlock_cbf.agent.Agent`: its goal, radius, robot profile and static map, in the fleet
    file's unit."""
    sc = fleet.scenario
    unicycle = sc.dynamics == "unicycle"
    robot = sc.robot[i] if isinstance(sc.robot, (list, tuple)) else sc.robot
    return Agent(controller or controller_of(fleet), goal=sc.goals[i], radius=float(sc.control_radii[i]),
                 robot=robot, length_unit=sc.length_unit,
                 projection_distance=sc.projection_distance if unicycle else None, unicycle_mapping=sc.unicycle_mapping,
                 static_map=(sc.obstacles_x, sc.obstacles_r),  # the map it routes on, as the simulator
                 workspace=np.concatenate([sc.starts, sc.goals]))


def warm_up(fleet: Fleet) -> None:
    """Compile (or load from numba's cache) every kernel a cycle of the fleet's robots may call — once per distinct
    robot profile —, so that no cycle is late by a compilation (seconds on a cold cache; many more with every
    robot's process compiling at once on a small machine).  ``deadlock-cbf fleet`` calls it once before starting
    the processes, which then load the kernels from the cache."""
    sc = fleet.scenario
    robots = list(sc.robot) if isinstance(sc.robot, (list, tuple)) else [sc.robot] * len(fleet.names)
    first: dict[str, int] = {}
    for i, profile in enumerate(robots):
        first.setdefault(repr(profile), i)
    for i in first.values():
        _warm_up_robot(fleet, i, agent_of(fleet, i))


def _warm_up_robot(fleet: Fleet, i: int, agent: Agent) -> None:
    """:meth:`Agent.warm_up <deadlock_cbf.agent.Agent.warm_up>` of robot i at its start, among the fleet's
    obstacles, with its heading there (as the simulator starts it)."""
    sc = fleet.scenario
    poses = initial_poses(sc)
    agent.warm_up(sc.starts[i], fleet.dt, obstacle_x=sc.obstacles_x, obstacle_radius=sc.obstacles_r,
                  heading=None if poses is None else float(poses[i, 2]))


class RobotNode:
    """Robot ``name`` of ``fleet`` on ``backend``: :meth:`cycle` is one control cycle, :meth:`run` the loop."""

    def __init__(self, fleet: Fleet, name: str, backend: Backend, controller: Controller | None = None) -> None:
        self.fleet, self.name, self.backend = fleet, name, backend
        self.i = i = fleet.index(name)
        sc = fleet.scenario
        self.unit = sc.length_unit
        self.unicycle = sc.dynamics == "unicycle"
        self.l = sc.projection_distance if self.unicycle else 0.0
        self.agent = agent_of(fleet, i, controller)
        self.table = NeighbourTable(fleet.stale_after, fleet.forget_after)
        self.report = NodeReport(name)
        self.tolerance = float(sc.tolerance)
        self._stalls = np.random.default_rng([fleet.sim.seed, i, 1])  # the stall fault's draws (reproducible)

    def stalled(self) -> bool:
        """Whether this cycle is skipped by the fleet file's ``sim.stall`` fault (a process starved of CPU: no
        cycle, nothing sent; its robot holds its last command until its watchdog stops it)."""
        return self.fleet.sim.stall > 0 and bool(self._stalls.uniform() < self.fleet.sim.stall)

    def warm_up(self) -> None:
        """Compile (or load) every kernel of its cycle before the first one (:func:`warm_up`)."""
        _warm_up_robot(self.fleet, self.i, self.agent)

    def announce(self, t: float) -> bool:
        """Before the first cycle: broadcast where it stands (zero velocity, no risk yet) and send a zero
        command, so that no neighbour's first command is blind to it.  False without an own pose yet."""
        pose = self.backend.pose()
        if pose is None:
            return False
        sc = self.fleet.scenario
        here = self.agent.broadcast(self.point(pose), sc.obstacles_x, sc.obstacles_r)
        self.backend.send(Twist(0.0, 0.0, 0.0), _scaled(here, self.unit), t)
        return True

    def predicted(self, pose: Pose, t: float) -> Pose:
        """``pose`` moved on from its stamp to ``t`` [s] under the last command (latency compensation: a pose
        that arrives τ late is where the robot was τ ago), by at most the staleness window."""
        tau = min(t - pose.t, self.fleet.window_s)
        if tau <= 0.0:
            return pose
        if self.unicycle:
            px, py, yaw = _unicycle_step(np.array([[pose.x, pose.y, pose.yaw]]),
                                         np.array([[self.agent.vw[0] * self.unit, self.agent.vw[1]]]), tau)[0]
            return Pose(t, float(px), float(py), float(yaw))
        u = self.agent.u_applied * self.unit
        return Pose(t, pose.x + tau * float(u[0]), pose.y + tau * float(u[1]), pose.yaw)

    def point(self, pose: Pose) -> Array:
        """The controlled point [fleet unit] of a pose [m]: the body centre, or l ahead of it (unicycles)."""
        p = np.array([pose.x / self.unit, pose.y / self.unit, pose.yaw])
        return controlled_points(p, self.l) if self.unicycle else p[:2]

    def cycle(self, t: float) -> Twist:
        """One cycle at time ``t`` [s] (the stamp of what it sends): read, decide, send.  Without an own pose
        yet, or with one older than ``stale_after`` periods, it sends a zero command and no broadcast."""
        pose = self.backend.pose()
        self.table.update(self.backend.broadcasts(), self.backend.departed())
        if pose is None:
            self.report.no_pose += 1
            return Twist(0.0, 0.0, 0.0)
        if t - pose.t > self.fleet.window_s:
            # its own pose is older than the staleness window (its pose source or this process stalled): it does
            # not act on it — it stops and stays silent, so that its neighbours take it for the stopped robot it is
            self.report.stale_pose += 1
            self.backend.send(Twist(0.0, 0.0, 0.0), None, t)
            return Twist(0.0, 0.0, 0.0)
        begin, stamp = time.perf_counter(), pose.t
        pose = self.predicted(pose, t)
        x = self.point(pose)
        live, silent = self.table.split(t, self.fleet.dt)
        sc, scale = self.fleet.scenario, 1.0 / self.unit
        nb = [_scaled(b, scale) for b in live]
        rs = self.agent.controller.params.sensing_radius
        if rs is not None:  # as the simulator senses: within rs of the neighbour's disc
            nb = [b for b in nb if np.linalg.norm(b.x - x) <= rs + b.radius]
        ox = [sc.obstacles_x] + [np.asarray(b.x)[None] * scale for b in silent]
        orad = [sc.obstacles_r] + [np.array([b.radius * scale]) for b in silent]
        start = time.perf_counter()
        cmd = self.agent.step(x, neighbors=nb, dt=self.fleet.dt, obstacle_x=np.vstack(ox),
                              obstacle_radius=np.concatenate(orad), heading=pose.yaw if self.unicycle else None)
        self.report.compute_ms.append(1e3 * (time.perf_counter() - start))
        self.report.fallbacks += int(cmd.fallback)
        if self.unicycle:
            v, w = self.agent.vw
            twist = Twist(float(v) * self.unit, 0.0, float(w))
        else:
            twist = Twist(float(cmd.u[0]) * self.unit, float(cmd.u[1]) * self.unit, 0.0)
        dt = self.fleet.dt
        ahead = self.agent.broadcast(x + dt * cmd.u)  # where it will be at t + dt (module docstring)
        self.backend.send(twist, _scaled(ahead, self.unit), t + dt)
        self.report.latency_ms.append(1e3 * (t + time.perf_counter() - begin - stamp))
        if self.report.reached_s is None and np.linalg.norm(x - sc.goals[self.i]) <= self.tolerance:
            self.report.reached_s = t
        return twist

    def run(self, duration_s: float | None = None, stop: Callable[[], bool] = lambda: False,
            clock: Callable[[], float] = time.monotonic, sleep: Callable[[float], None] = time.sleep,
            wall: Callable[[], float] = time.time) -> NodeReport:
        """Cycle at the fleet's rate for ``duration_s`` [s] (default the fleet's) or until ``stop()``; paced by
        the monotonic ``clock``, messages stamped with the ``wall`` clock [s since the epoch] that every robot
        shares; the report's times are from the start of the loop."""
        rate = Rate(self.fleet.rate_hz, clock, sleep)
        t0, w0 = clock(), wall()
        end = t0 + (self.fleet.duration_s if duration_s is None else duration_s)
        max_cycles = int(math.ceil((end - t0) * self.fleet.rate_hz)) + 1  # bounded even with a frozen clock
        for _ in range(max_cycles):
            if clock() >= end or stop():
                break
            if self.stalled():
                self.report.stalled += 1
                rate.sleep()
                continue
            stamp = wall()
            arrived = self.report.reached_s is not None
            self.cycle(stamp)
            if not arrived and self.report.reached_s is not None:
                self.report.reached_s -= w0
            self.report.cycles += 1
            rate.sleep()
        self.report.late = rate.late
        return self.report


def _percentiles(name: str, values: list[float]) -> dict[str, float | None]:
    v = np.asarray(values)
    if not v.size:
        return {f"{name}_median": None, f"{name}_p99": None}
    return {f"{name}_median": float(np.median(v)), f"{name}_p99": float(np.percentile(v, 99))}


def _scaled(b: Broadcast, s: float) -> Broadcast:
    """``b`` with its lengths multiplied by ``s`` (risk is per second: unchanged)."""
    return b._replace(x=np.asarray(b.x) * s, u=np.asarray(b.u) * s, radius=b.radius * s)
