"""Logs: every process writes a rosbag2 (MCAP, via ``rosbags``) of what it received and sent; ``fleet-report``
turns a fleet's bags into the simulator's ``metrics.json``, ``trajectory.npz`` and plots.

* an ``agent`` process: ``/<robot>/pose`` received, ``/<robot>/cmd_vel`` and ``/<robot>/broadcast`` sent, and every
  neighbour's ``/<neighbour>/broadcast`` received (:class:`Logged`, a backend wrapper: the node is unchanged);
* ``fleet-sim``: every robot's true pose at each integration step on ``/<robot>/pose_true``.

Bags are written with the log time (ns since the epoch) as the bag timestamp and the message's own stamp inside.
A process that is killed leaves its bag unfinished (no MCAP footer): ``fleet-report`` reads the others and says
which it could not read.
"""

from __future__ import annotations

import math
import time
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..agent import Broadcast
from ..scenarios import Scenario
from ..simulator import controlled_points
from ..trajectory import Trajectory
from .fleet import Fleet
from .wire import (
    BROADCAST_TYPE,
    Pose,
    Twist,
    decode_broadcast,
    decode_pose,
    decode_twist,
    encode_broadcast,
    encode_pose,
    encode_twist,
    typestore,
)

__all__ = ["BagLog", "Logged", "read_bag", "trajectory_from_bags"]

Array = NDArray[np.float64]
POSE, TWIST = "geometry_msgs/msg/PoseStamped", "geometry_msgs/msg/Twist"


class BagLog:
    """A rosbag2 (MCAP) being written at ``path`` (a folder that must not exist yet)."""

    def __init__(self, path: Path) -> None:
        from rosbags.rosbag2 import StoragePlugin, Writer

        path.parent.mkdir(parents=True, exist_ok=True)
        self.writer = Writer(path, version=8, storage_plugin=StoragePlugin.MCAP)
        self.writer.open()
        self.connections: dict[str, Any] = {}
        self.closed = False

    def write(self, topic: str, msgtype: str, raw: bytes, t_ns: int | None = None) -> None:
        conn = self.connections.get(topic)
        if conn is None:
            conn = self.connections[topic] = self.writer.add_connection(topic, msgtype, typestore=typestore())
        self.writer.write(conn, time.time_ns() if t_ns is None else t_ns, raw)

    def close(self) -> None:
        if not self.closed:
            self.closed = True
            self.writer.close()


class Logged:
    """A :class:`~deadlock_cbf.runtime.node.Backend` that logs everything ``inner`` delivers and sends."""

    def __init__(self, inner: Any, log: BagLog, name: str, stamped: bool = False) -> None:
        self.inner, self.log, self.name, self.stamped = inner, log, name, stamped
        self._last_pose: Pose | None = None

    def pose(self) -> Pose | None:
        p = self.inner.pose()
        if p is not None and p != self._last_pose:
            self._last_pose = p
            self.log.write(f"/{self.name}/pose", POSE, encode_pose(p))
        return p

    def broadcasts(self) -> list[tuple[str, float, Broadcast]]:
        got = self.inner.broadcasts()
        for sender, stamp, b in got:
            self.log.write(f"/{sender}/broadcast", BROADCAST_TYPE, encode_broadcast(b, stamp))
        return got

    def departed(self) -> list[str]:
        return list(self.inner.departed())

    def send(self, cmd: Twist, broadcast: Broadcast | None, t: float) -> None:
        self.inner.send(cmd, broadcast, t)
        ctype = "geometry_msgs/msg/TwistStamped" if self.stamped else TWIST
        self.log.write(f"/{self.name}/cmd_vel", ctype, encode_twist(cmd, self.stamped, t))
        if broadcast is not None:
            self.log.write(f"/{self.name}/broadcast", BROADCAST_TYPE, encode_broadcast(broadcast, t))

    def close(self) -> None:
        try:
            self.inner.close()
        finally:
            self.log.close()

    def __getattr__(self, attr: str) -> Any:  # ready(), shutdown_requested() of the inner backend
        return getattr(self.inner, attr)


def read_bag(path: Path) -> dict[str, list[tuple[int, Any]]]:
    """Every message of a bag by topic: (log time [ns], decoded message)."""
    from rosbags.rosbag2 import Reader

    out: dict[str, list[tuple[int, Any]]] = {}
    with Reader(path) as reader:
        for conn, t_ns, raw in reader.messages():
            if conn.msgtype == POSE:
                msg: Any = decode_pose(raw)
            elif conn.msgtype == BROADCAST_TYPE:
                msg = decode_broadcast(raw)
            else:
                msg = decode_twist(raw, stamped=conn.msgtype.endswith("TwistStamped"))
            out.setdefault(conn.topic, []).append((t_ns, msg))
    return out


def _held(times: Array, values: Array, grid: Array, fill: float | None = np.nan) -> Array:
    """Zero-order hold of ``values`` (K, ...) logged at ``times`` onto ``grid``; ``fill`` before the first (None:
    the first value)."""
    idx = np.searchsorted(times, grid, side="right") - 1
    if fill is None:
        return values[np.maximum(idx, 0)]
    return np.where((idx >= 0).reshape(-1, *([1] * (values.ndim - 1))), values[np.maximum(idx, 0)], fill)


def trajectory_from_bags(fleet: Fleet, folder: Path) -> tuple[Trajectory, list[str]]:
    """The fleet's run as a :class:`~deadlock_cbf.trajectory.Trajectory` on the control rate's grid, from the bags
    in ``folder`` (``fleet-sim`` for the true poses; each agent's for its commands, risk and "pressed" flag).
    Returns it and the robots whose bag could not be read.  Fields no bag carries (ζ, δ, the rotation state) are
    NaN / identity."""
    sc: Scenario = fleet.scenario
    truth = read_bag(folder / "fleet-sim")
    n, unit, dt = len(fleet.names), sc.length_unit, fleet.dt
    series = [truth.get(f"/{name}/pose_true", []) for name in fleet.names]
    t_all = np.array([p.t for s in series for _, p in s])
    if t_all.size == 0:
        raise ValueError(f"{folder / 'fleet-sim'}: no poses logged")
    first_ns, first = series[0][0]
    epoch0 = first_ns * 1e-9 - first.t  # the wall clock [s] at the simulated time 0
    grid = np.arange(0.0, t_all.max() + dt - 1e-9, dt)  # the last point at or after the last pose
    k = grid.size
    pose = np.zeros((k, n, 3))
    for i, s in enumerate(series):
        t = np.array([p.t for _, p in s])
        v = np.array([[p.x, p.y, p.yaw] for _, p in s])
        pose[:, i] = _held(t, v, grid, fill=None)  # the start pose until the first step
    l_ = sc.projection_distance * unit if sc.dynamics == "unicycle" else 0.0
    x = controlled_points(pose, l_) / unit
    u = np.diff(x, axis=0) / dt
    risk, pressed = np.full((k - 1, n), np.nan), np.zeros((k - 1, n), dtype=bool)
    vw = np.zeros((k - 1, n, 2))
    unread: list[str] = []
    for i, name in enumerate(fleet.names):
        try:
            log = read_bag(folder / name)
        except Exception:  # noqa: BLE001 - an unfinished bag (a killed process) is reported, not fatal
            unread.append(name)
            continue
        own = log.get(f"/{name}/broadcast", [])
        if own:
            t = np.array([s for _, (s, _b) in own]) - dt - epoch0  # stamped a period ahead (node docstring)
            risk[:, i] = _held(t, np.array([b.risk for _, (_s, b) in own]), grid[:-1])
            pressed[:, i] = _held(t, np.array([b.pressed for _, (_s, b) in own], dtype=float), grid[:-1], 0.0) > 0
        cmds = log.get(f"/{name}/cmd_vel", [])
        if cmds:
            t = np.array([tn for tn, _ in cmds]) * 1e-9 - epoch0
            vw[:, i] = _held(t, np.array([[c.linear_x / unit, c.angular_z] for _, c in cmds]), grid[:-1], 0.0)
    d = 2
    traj = Trajectory(
        scenario=sc, method=fleet.method, params={}, t=grid, x=x, u=u, u_broadcast=np.full_like(u, np.nan),
        Q=np.broadcast_to(np.eye(d), (k, n, d, d)).copy(), theta=np.zeros((k, n)), omega=np.zeros((k - 1, n, 1)),
        delta=np.full((k - 1, n), np.nan), zeta=np.full((k - 1, n), np.nan), risk=risk, fallback=pressed,
        pose=np.concatenate([pose[:, :, :2] / unit, pose[:, :, 2:]], axis=-1) if sc.dynamics == "unicycle" else None,
        vw=vw if sc.dynamics == "unicycle" else None, wall_time_s=float(grid[-1]) if math.isfinite(grid[-1]) else 0.0)
    return traj, unread
