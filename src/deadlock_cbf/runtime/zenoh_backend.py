"""The Zenoh transport: a robot's :class:`ZenohBackend`, the ``agent`` process and the ``fleet-sim`` process.

Sessions are Zenoh peers with multicast scouting off (unless the fleet file asks), listening on loopback by default
(``transport.listen``) and connecting to ``transport.hub`` (where ``fleet-sim`` or a router listens); peers find each
other by gossip over that connection.  Subscribers deliver into ring channels that the control loop drains: no
callback calls Zenoh or blocks.  Each robot process declares a token while it starts (:func:`~.wire.starting_key`:
``fleet-sim`` waits for a robot still compiling its kernels) and then its liveliness token
(:func:`~.wire.liveliness_key`); the others see it end when the process dies (within the session lease when it
hangs), and the node's staleness timeout covers the rest.  In ROS 2 mode (``transport.ros2_domain``) every key
and attachment is ``rmw_zenoh``'s (:mod:`.wire`), so a ROS 2 robot on ``rmw_zenoh`` receives ``/<robot>/cmd_vel``
and publishes ``/<robot>/pose``.
"""

from __future__ import annotations

import json
import os
import secrets
import signal
import threading
import time
from pathlib import Path
from typing import Any

from ..agent import Broadcast
from .fleet import Fleet
from .node import NodeReport, Rate, RobotNode
from .sim import Impaired, SimulatedRobots
from .wire import (
    PREFIX,
    Pose,
    Twist,
    attachment,
    decode_broadcast,
    decode_pose,
    decode_twist,
    encode_broadcast,
    encode_pose,
    encode_twist,
    key,
    liveliness_key,
    starting_key,
)

__all__ = ["ZenohBackend", "open_session", "run_agent", "run_fleet_sim", "close_within"]

CLOSE_TIMEOUT_S = 3.0


def _zenoh() -> Any:
    try:
        import zenoh
    except ImportError as exc:  # pragma: no cover - the runtime extra
        raise ImportError("the runtime needs eclipse-zenoh: pip install 'deadlock-cbf[runtime]'") from exc
    return zenoh


def open_session(fleet: Fleet, listen: str | None, connect: str | None) -> Any:
    """A Zenoh peer session on explicit endpoints (multicast scouting off unless the fleet file asks)."""
    zenoh = _zenoh()
    conf = zenoh.Config()
    conf.insert_json5("mode", '"peer"')
    conf.insert_json5("scouting/multicast/enabled", json.dumps(fleet.transport.multicast))
    conf.insert_json5("listen/endpoints", json.dumps([listen] if listen else []))
    conf.insert_json5("connect/endpoints", json.dumps([connect] if connect else []))
    conf.insert_json5("transport/link/tx/lease", str(fleet.transport.lease_ms))
    return zenoh.open(conf)


def close_within(session: Any, timeout_s: float = CLOSE_TIMEOUT_S) -> bool:
    """Close ``session`` in a helper thread; True if it closed within ``timeout_s`` (closing can hang)."""
    t = threading.Thread(target=session.close, daemon=True)
    t.start()
    t.join(timeout_s)
    return not t.is_alive()


class _Publisher:
    """A publisher that adds ``rmw_zenoh``'s attachment in ROS 2 mode."""

    def __init__(self, session: Any, key_expr: str, ros2: bool) -> None:
        self.pub = session.declare_publisher(key_expr)
        self.ros2, self.seq, self.gid = ros2, 0, secrets.token_bytes(16)

    def put(self, payload: bytes) -> None:
        self.seq += 1
        if self.ros2:
            self.pub.put(payload, attachment=attachment(self.seq, time.time_ns(), self.gid))
        else:
            self.pub.put(payload)


class ZenohBackend:
    """Robot ``name``'s :class:`~deadlock_cbf.runtime.node.Backend` over a Zenoh session."""

    def __init__(self, fleet: Fleet, name: str, session: Any | None = None) -> None:
        zenoh = _zenoh()
        tr = fleet.transport
        self.name, self.dom, self.stamped = name, tr.ros2_domain, tr.cmd_vel == "TwistStamped"
        self.session = session or open_session(fleet, tr.listen, tr.hub)
        s, ros2 = self.session, tr.ros2_domain is not None
        ring = zenoh.handlers.RingChannel
        self.pose_sub = s.declare_subscriber(key(name, "pose", ros2_domain=self.dom), ring(4))
        self.bcast_sub = s.declare_subscriber(key("*", "broadcast", ros2_domain=self.dom), ring(64 * len(fleet.names)),
                                              allowed_origin=zenoh.Locality.REMOTE)
        self.alive_sub = s.liveliness().declare_subscriber(liveliness_key("*"), zenoh.handlers.FifoChannel(256),
                                                           history=True)
        self.stop_sub = s.declare_subscriber(f"{PREFIX}/{name}/shutdown", ring(1))
        cmd_type = f"geometry_msgs/msg/{tr.cmd_vel}"
        self.cmd_pub = _Publisher(s, key(name, "cmd_vel", cmd_type, self.dom), ros2)
        self.bcast_pub = _Publisher(s, key(name, "broadcast", ros2_domain=self.dom), ros2)
        self.token: Any = None
        self.latest: Pose | None = None
        self.starting: Any = s.liveliness().declare_token(starting_key(name))  # until ready(): warming up

    def ready(self) -> None:
        """Declare this robot's liveliness token: it is up and will answer at the fleet's rate (and it no longer
        starts)."""
        self.token = self.session.liveliness().declare_token(liveliness_key(self.name))
        self.starting.undeclare()

    def _drain(self, sub: Any) -> list[Any]:
        out = []
        for _ in range(100_000):  # bounded
            sample = sub.try_recv()
            if sample is None:
                break
            out.append(sample)
        return out

    def pose(self) -> Pose | None:
        for sample in self._drain(self.pose_sub):
            self.latest = decode_pose(sample.payload.to_bytes())
        return self.latest

    def broadcasts(self) -> list[tuple[str, float, Broadcast]]:
        out = []
        for sample in self._drain(self.bcast_sub):
            sender = str(sample.key_expr).split("/")[1]  # deadlock_cbf/<robot>/… or <domain>/<robot>/…
            if sender != self.name:
                out.append((sender, *decode_broadcast(sample.payload.to_bytes())))
        return out

    def departed(self) -> list[str]:
        zenoh = _zenoh()
        return [str(s.key_expr).rsplit("/", 1)[-1] for s in self._drain(self.alive_sub)
                if s.kind == zenoh.SampleKind.DELETE]

    def shutdown_requested(self) -> bool:
        return bool(self._drain(self.stop_sub))

    def send(self, cmd: Twist, broadcast: Broadcast | None, t: float) -> None:
        self.cmd_pub.put(encode_twist(cmd, self.stamped, t))
        self.send_broadcast(broadcast, t)

    def send_broadcast(self, broadcast: Broadcast | None, t: float) -> None:
        if broadcast is not None:
            self.bcast_pub.put(encode_broadcast(broadcast, t))

    def close(self) -> None:
        close_within(self.session)


def _stop_flag() -> threading.Event:
    """An event set by SIGTERM / SIGINT (the loop checks it each cycle)."""
    stop = threading.Event()
    for sig in (signal.SIGTERM, signal.SIGINT):
        signal.signal(sig, lambda *_: stop.set())
    return stop


def run_agent(fleet: Fleet, name: str, out: Path | None = None, duration_s: float | None = None,
              bag: Path | None = None, rclpy: bool = False) -> NodeReport:
    """Robot ``name``'s process: its node on Zenoh at the fleet's rate until the duration ends, SIGTERM, or the
    simulator says it died (then it exits at once without closing, as a robot that loses power); ``bag``: the
    rosbag2 (MCAP) folder of everything it received and sent (:mod:`.bags`); ``rclpy``: own pose and command
    through a ROS 2 install (:mod:`.ros2_node`), broadcasts on Zenoh."""
    stop = _stop_flag()
    backend: Any = ZenohBackend(fleet, name)
    if rclpy:
        from .ros2_node import RclpyBackend

        backend = RclpyBackend(fleet, name, backend)
    if fleet.sim.loss > 0 or fleet.sim.delay_s > 0:  # the fleet's network faults on what it receives
        backend = Impaired(backend, fleet, name, time.time)
    if bag is not None:
        from .bags import BagLog, Logged

        backend = Logged(backend, BagLog(bag), name, stamped=fleet.transport.cmd_vel == "TwistStamped")
    node = RobotNode(fleet, name, backend)
    node.warm_up()
    backend.ready()
    t0 = time.monotonic()

    def halt() -> bool:
        if backend.shutdown_requested():
            os._exit(0)  # a robot that dies: no goodbye, its liveliness ends with the connection
        return stop.is_set()

    try:
        # wait (bounded) for the first own pose (the simulator's clock starts once every robot is up), announce
        # where it stands, and give the neighbours a period to hear it before the first command
        for _ in range(int(30 * fleet.rate_hz)):
            if node.announce(time.time()) or stop.is_set():
                break
            time.sleep(fleet.dt)
        time.sleep(fleet.dt)
        # it runs until told to stop; the simulator's clock starts once every robot is up
        report = node.run(fleet.duration_s + 60.0 if duration_s is None else duration_s, stop=halt)
    finally:
        if out is not None:
            out.mkdir(parents=True, exist_ok=True)
            (out / f"agent-{name}.json").write_text(json.dumps(
                {**node.report.summary(), "wall_s": time.monotonic() - t0}, indent=2) + "\n")
        backend.close()
    return report


#: [s] the longest fleet-sim waits past its ``wait_s`` for robots whose processes are still starting
STARTING_LIMIT_S = 600.0


def _wait_for_robots(zenoh: Any, alive_sub: Any, starting_sub: Any, names: set[str], wait_s: float,
                     stop: threading.Event) -> tuple[set[str], set[str]]:
    """Until every robot of ``names`` is up: at most ``wait_s`` [s], and past it while some robot's process is still
    starting (its starting token stands: compiling its kernels on a cold cache, many at once on a small machine),
    at most :data:`STARTING_LIMIT_S` more.  Returns the robots up and those of ``names`` still starting."""
    alive: set[str] = set()
    starting: set[str] = set()
    t0 = time.monotonic()
    while alive != names and not stop.is_set():
        for sub, got in ((alive_sub, alive), (starting_sub, starting)):
            for _ in range(1000):
                s = sub.try_recv()
                if s is None:
                    break
                name = str(s.key_expr).rsplit("/", 1)[-1]
                if s.kind != zenoh.SampleKind.DELETE:
                    got.add(name)
                elif got is starting:  # its process ended while it started (a robot up stays counted if it dies)
                    starting.discard(name)
        waited = time.monotonic() - t0
        if waited >= wait_s + STARTING_LIMIT_S or (waited >= wait_s and not (starting & names) - alive):
            break
        time.sleep(0.05)
    return alive, (starting & names) - alive


def run_fleet_sim(fleet: Fleet, out: Path | None = None, hub: str | None = None, wait_s: float = 30.0,
                  bag: Path | None = None) -> dict:
    """The simulated robots as one Zenoh peer listening on the hub: it waits (at most ``wait_s``, longer for a robot
    whose process is still starting: :func:`_wait_for_robots`) for every robot process's liveliness, then
    integrates the received commands and publishes poses (stamped with the wall clock when taken: a delayed pose
    arrives with its old stamp) at ``sim.rate_hz`` until every live robot arrived or the fleet's duration ends;
    robots that die are told to exit.  ``bag``: a rosbag2 of the true poses (``/<robot>/pose_true``, stamped with
    the simulated time).
    Returns the summary."""
    zenoh = _zenoh()
    stop = _stop_flag()
    robots = SimulatedRobots(fleet)
    log = None
    if bag is not None:
        from .bags import POSE, BagLog

        log = BagLog(bag)
    session = open_session(fleet, hub or fleet.transport.hub, None)
    dom, names = fleet.transport.ros2_domain, fleet.names
    stamped = fleet.transport.cmd_vel == "TwistStamped"
    cmd_type = f"geometry_msgs/msg/{fleet.transport.cmd_vel}"
    ring = zenoh.handlers.RingChannel
    cmd_subs = {n: session.declare_subscriber(key(n, "cmd_vel", cmd_type, dom), ring(4)) for n in names}
    pose_pubs = {n: _Publisher(session, key(n, "pose", ros2_domain=dom), dom is not None) for n in names}
    stop_pubs = {n: session.declare_publisher(f"{PREFIX}/{n}/shutdown") for n in names}
    alive_sub = session.liveliness().declare_subscriber(liveliness_key("*"), zenoh.handlers.FifoChannel(256),
                                                        history=True)
    starting_sub = session.liveliness().declare_subscriber(starting_key("*"), zenoh.handlers.FifoChannel(256),
                                                           history=True)
    alive, still = _wait_for_robots(zenoh, alive_sub, starting_sub, set(names), wait_s, stop)
    started = sorted(alive)
    told: set[str] = set()
    dt = 1.0 / fleet.sim.rate_hz
    def truth() -> None:
        if log is not None:
            for n, (px, py, yaw) in zip(names, robots.pose):
                log.write(f"/{n}/pose_true", POSE, encode_pose(Pose(robots.report.t, px, py, yaw)))

    rate = Rate(fleet.sim.rate_hz)
    wall0, epoch0 = time.monotonic(), time.time()
    last = wall0
    truth()
    for _ in range(int(fleet.duration_s * fleet.sim.rate_hz) + 1):
        if stop.is_set() or robots.all_home() or robots.report.t >= fleet.duration_s:
            break
        for n, sub in cmd_subs.items():
            for _ in range(64):
                sample = sub.try_recv()
                if sample is None:
                    break
                robots.command(n, decode_twist(sample.payload.to_bytes(), stamped))
        now = time.monotonic()
        robots.run_for(now - last, dt)  # the time that passed: a late cycle does not slow the robots down
        last = now
        truth()
        for n, pose in robots.publish():
            age = robots.report.t - pose.t  # > 0 for a delayed pose: it keeps the stamp of when it was taken
            pose_pubs[n].put(encode_pose(pose._replace(t=time.time() - age)))
        for n in robots.report.dead:
            if n not in told:
                stop_pubs[n].put(b"")
                told.add(n)
        rate.sleep()
    summary = {**robots.report.summary(), "robots_started": started, "robots_still_starting": sorted(still),
               "late_cycles": rate.late,
               "wall_s": time.monotonic() - wall0, "epoch0": epoch0}
    if out is not None:
        out.mkdir(parents=True, exist_ok=True)
        (out / "fleet-sim.json").write_text(json.dumps(summary, indent=2) + "\n")
    if log is not None:
        log.close()
    close_within(session)
    return summary
