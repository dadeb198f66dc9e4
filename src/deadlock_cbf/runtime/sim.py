"""Simulated robots for a fleet: what ``fleet-sim`` runs, and an in-process bus for tests.

:class:`SimulatedRobots` integrates every robot of a fleet with the simulator's dynamics (unicycles exactly for
(v, ω) held between commands; single integrators) at ``sim.rate_hz`` from the newest command each robot received,
and produces the poses it publishes — with the fleet file's faults: a uniform position error of at most
``pose_noise`` [m], a delay of ``delay_s``, a loss probability (the same delay and loss apply to the broadcasts
every robot receives: :class:`Impaired`), and robots that die at a given time (they stop,
their commands are ignored, nothing more is published for them; the transport also ends their liveliness).  A robot
with no command for ``sim.command_timeout_s`` stops (as a motor driver's watchdog does).  (The ``stall`` fault —
processes skipping control cycles — is drawn by each :class:`~deadlock_cbf.runtime.node.RobotNode`.)  It records
the true trajectory and reports collisions, the smallest separation and arrivals.

:class:`LocalBus` / :class:`LocalBackend`: the :class:`~deadlock_cbf.runtime.node.Backend` of nodes running in the
same process as the simulated robots (no middleware; deterministic) — tests drive whole fleets with it.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..agent import Broadcast
from ..simulator import _unicycle_step, controlled_points, initial_poses
from .fleet import Fleet
from .wire import Pose, Twist

__all__ = ["FleetReport", "Impaired", "LocalBackend", "LocalBus", "SimulatedRobots", "run_local"]

Array = NDArray[np.float64]


@dataclass
class FleetReport:
    """What the simulated robots went through."""

    t: float = 0.0
    min_separation: float = math.inf  #: smallest gap between two robot discs (body radii) [m]
    #: smallest gap between two controlled discs (controlled points, radius + l) [m] — what the barriers keep ≥ 0
    min_control_separation: float = math.inf
    collisions: int = 0  #: integration steps with an overlapping pair
    reached_s: dict[str, float] = field(default_factory=dict)  #: arrival time of each robot [s]
    dead: list[str] = field(default_factory=list)
    all_home: bool = False  #: every robot that is alive has arrived

    def summary(self) -> dict[str, object]:
        return {"t_s": self.t, "min_separation_m": self.min_separation,
                "min_control_separation_m": self.min_control_separation, "collisions": self.collisions,
                "reached_s": dict(self.reached_s), "dead": list(self.dead), "all_home": self.all_home}


class SimulatedRobots:
    """Every robot of ``fleet`` (lengths in metres here), stepped by :meth:`advance`."""

    def __init__(self, fleet: Fleet) -> None:
        sc = fleet.scenario
        self.fleet, self.names, self.unit = fleet, fleet.names, sc.length_unit
        n = len(self.names)
        self.unicycle = sc.dynamics == "unicycle"
        self.l = sc.projection_distance * self.unit
        poses = initial_poses(sc)
        self.pose = np.column_stack([sc.starts, np.zeros(n)]) if poses is None else poses
        self.pose[:, :2] *= self.unit
        self.radii = sc.radii * self.unit
        self.goals = sc.goals * self.unit
        self.tolerance = float(sc.tolerance) * self.unit
        self.cmd = np.zeros((n, 3))  # (linear_x, linear_y, angular_z) last received
        self.cmd_t = np.full(n, -math.inf)
        self.timeout = fleet.sim.command_timeout_s
        self.alive = np.ones(n, dtype=bool)
        self.rng = np.random.default_rng(fleet.sim.seed)
        self.queue: deque[tuple[float, int, Pose]] = deque()  # poses on their way (delay)
        self.report = FleetReport()

    def command(self, name: str, twist: Twist) -> None:
        i = self.names.index(name)
        self.cmd[i] = twist
        self.cmd_t[i] = self.report.t

    def advance(self, dt: float) -> None:
        """Integrate every robot over ``dt`` [s] with its newest command (zero if stale or dead)."""
        t = self.report.t
        for name, at in self.fleet.sim.die.items():
            i = self.names.index(name)
            if self.alive[i] and t >= at:
                self.alive[i] = False
                self.report.dead.append(name)
        fresh = (t - self.cmd_t <= self.timeout) & self.alive
        c = np.where(fresh[:, None], self.cmd, 0.0)
        if self.unicycle:
            self.pose = _unicycle_step(self.pose, c[:, [0, 2]], dt)
        else:
            self.pose[:, :2] += dt * c[:, :2]
        self.report.t = t = t + dt
        p = self.pose[:, :2]
        gap = np.linalg.norm(p[:, None] - p[None], axis=-1) - (self.radii[:, None] + self.radii[None])
        np.fill_diagonal(gap, math.inf)
        self.report.min_separation = min(self.report.min_separation, float(gap.min()))
        self.report.collisions += int((gap < 0).any())
        point = self.points()
        rc = self.radii + self.l
        gap = np.linalg.norm(point[:, None] - point[None], axis=-1) - (rc[:, None] + rc[None])
        np.fill_diagonal(gap, math.inf)
        self.report.min_control_separation = min(self.report.min_control_separation, float(gap.min()))
        for i, name in enumerate(self.names):
            if name not in self.report.reached_s and np.linalg.norm(point[i] - self.goals[i]) <= self.tolerance:
                self.report.reached_s[name] = t
        self.report.all_home = self.all_home()

    def run_for(self, elapsed: float, h: float) -> None:
        """Integrate ``elapsed`` [s] in equal steps of at most ``h`` [s] (a real-time loop that ran late: the
        robots moved all that time)."""
        k = max(1, math.ceil(elapsed / h - 1e-9))
        for _ in range(k):
            self.advance(elapsed / k)

    def points(self) -> Array:
        """The controlled points [m] (N, 2): body centres, or l ahead of them (unicycles)."""
        return controlled_points(self.pose, self.l) if self.unicycle else self.pose[:, :2].copy()

    def publish(self) -> list[tuple[str, Pose]]:
        """The poses published now — noisy, delayed, some lost, none for dead robots."""
        sim, t = self.fleet.sim, self.report.t
        for i in range(len(self.names)):
            if not self.alive[i] or self.rng.uniform() < sim.loss:
                continue
            x, y, yaw = self.pose[i]
            if sim.pose_noise > 0:
                r, a = sim.pose_noise * math.sqrt(self.rng.uniform()), self.rng.uniform(0, 2 * math.pi)
                x, y = x + r * math.cos(a), y + r * math.sin(a)
            self.queue.append((t + sim.delay_s, i, Pose(t, float(x), float(y), float(yaw))))
        out = []
        while self.queue and self.queue[0][0] <= t + 1e-12:
            _, i, pose = self.queue.popleft()
            out.append((self.names[i], pose))
        return out

    def all_home(self) -> bool:
        return all(n in self.report.reached_s for n, a in zip(self.names, self.alive) if a)


class LocalBus:
    """In-process delivery between :class:`SimulatedRobots` and the nodes' :class:`LocalBackend` s."""

    def __init__(self, names: tuple[str, ...]) -> None:
        self.names = names
        self.backends: dict[str, LocalBackend] = {}
        self.commands: dict[str, Twist] = {}
        self.outbox: list[tuple[str, float, Broadcast]] = []

    def flush(self) -> None:
        """Deliver the broadcasts sent since the last flush (the end of a lockstep cycle)."""
        for sender, t, msg in self.outbox:
            for name, b in self.backends.items():
                if name != sender:
                    b.inbox.append((sender, t, msg))
        self.outbox = []

    def backend(self, name: str) -> LocalBackend:
        b = self.backends[name] = LocalBackend(self, name)
        return b

    def deliver_poses(self, poses: list[tuple[str, Pose]]) -> None:
        for name, pose in poses:
            if name in self.backends:
                self.backends[name].latest = pose

    def depart(self, name: str) -> None:
        """Robot ``name``'s process is gone: the others see its liveliness end."""
        self.backends.pop(name, None)
        for b in self.backends.values():
            b.gone.append(name)


class LocalBackend:
    """A node's :class:`~deadlock_cbf.runtime.node.Backend` on a :class:`LocalBus`."""

    def __init__(self, bus: LocalBus, name: str) -> None:
        self.bus, self.name = bus, name
        self.latest: Pose | None = None
        self.inbox: list[tuple[str, float, Broadcast]] = []
        self.gone: list[str] = []

    def pose(self) -> Pose | None:
        return self.latest

    def broadcasts(self) -> list[tuple[str, float, Broadcast]]:
        out, self.inbox = self.inbox, []
        return out

    def departed(self) -> list[str]:
        out, self.gone = self.gone, []
        return out

    def send(self, cmd: Twist, broadcast: Broadcast | None, t: float) -> None:
        self.bus.commands[self.name] = cmd
        if broadcast is not None:
            self.bus.outbox.append((self.name, t, broadcast))

    def close(self) -> None:
        self.bus.backends.pop(self.name, None)


class Impaired:
    """A backend whose received broadcasts go through the fleet file's network faults: each is lost with
    probability ``sim.loss`` and the others arrive ``sim.delay_s`` late (by ``clock`` [s])."""

    def __init__(self, inner: Any, fleet: Fleet, name: str, clock: Callable[[], float]) -> None:
        self.inner, self.clock = inner, clock
        self.loss, self.delay = fleet.sim.loss, fleet.sim.delay_s
        self.rng = np.random.default_rng([fleet.sim.seed, fleet.index(name)])
        self.queue: deque[tuple[float, tuple[str, float, Broadcast]]] = deque()

    def broadcasts(self) -> list[tuple[str, float, Broadcast]]:
        now = self.clock()
        for msg in self.inner.broadcasts():
            if self.rng.uniform() >= self.loss:
                self.queue.append((now + self.delay, msg))
        out = []
        while self.queue and self.queue[0][0] <= now + 1e-12:
            out.append(self.queue.popleft()[1])
        return out

    def __getattr__(self, attr: str) -> Any:  # pose, departed, send, close, ready, ...
        return getattr(self.inner, attr)


def run_local(fleet: Fleet, duration_s: float | None = None, record: list[Array] | None = None,
              phases: Sequence[int] | None = None) -> FleetReport:
    """Every robot of ``fleet`` as a :class:`~deadlock_cbf.runtime.node.RobotNode` in this process with
    :class:`SimulatedRobots` integrating at ``sim.rate_hz`` (rounded to a whole number of integration steps per
    control period), for ``duration_s`` [s] of simulated time (default the fleet's) or until every live robot
    arrived.  ``phases``: each robot's cycle offset in integration steps (default all 0: lockstep, where a fleet
    reproduces :func:`~deadlock_cbf.simulate`; other offsets emulate unsynchronised robots deterministically).
    ``record``: a list that receives the controlled points [m] (N, 2) once per control period."""
    from .node import RobotNode

    robots, bus = SimulatedRobots(fleet), LocalBus(fleet.names)
    faulty = fleet.sim.loss > 0 or fleet.sim.delay_s > 0
    nodes = [RobotNode(fleet, name, Impaired(bus.backend(name), fleet, name, lambda: robots.report.t)
                       if faulty else bus.backend(name)) for name in fleet.names]
    sub = max(1, round(fleet.sim.rate_hz / fleet.rate_hz))
    h = fleet.dt / sub
    offset = np.zeros(len(nodes), dtype=np.int64) if phases is None else np.asarray(phases, dtype=np.int64) % sub
    steps = int(math.ceil((fleet.duration_s if duration_s is None else duration_s) * fleet.rate_hz)) * sub
    bus.deliver_poses(robots.publish())
    for node in nodes:
        node.announce(0.0)
    bus.flush()
    for j in range(steps):
        bus.deliver_poses(robots.publish())
        for name in robots.report.dead:
            if name in bus.backends:
                bus.depart(name)  # its process is gone with it
        if record is not None and j % sub == 0:
            record.append(robots.points())
        for node, off in zip(nodes, offset):
            if (j - off) % sub == 0 and node.name in bus.backends and not node.stalled():
                robots.command(node.name, node.cycle(j * h))
        bus.flush()
        robots.advance(h)
        if robots.all_home():
            break
    return robots.report
