"""What robots send each other, byte for byte: CDR messages, key expressions and ROS 2 ``rmw_zenoh`` attachments.

Messages are CDR (little-endian, 4-byte encapsulation header ``00 01 00 00``) encoded by ``rosbags``' ROS 2 Jazzy
typestore:

* a robot's pose: ``geometry_msgs/msg/PoseStamped`` (position of the robot's body centre [m], yaw as a unit
  quaternion about z);
* its command: ``geometry_msgs/msg/Twist`` or ``TwistStamped`` (linear.x = v [m/s], angular.z = ω [rad/s] for a
  unicycle; linear.x, linear.y [m/s] for a single integrator);
* its broadcast to the neighbours: ``deadlock_cbf_msgs/msg/Broadcast``, the project's own type
  (:data:`BROADCAST_MSG`): header, position of the controlled point [m], broadcast velocity [m/s], risk R_i [1/s],
  safety radius [m], the "pressed" flag and ``waiting`` ∈ [0, 1] (:class:`~deadlock_cbf.agent.Broadcast`).

Keys (:func:`key`):

* plain (default): ``deadlock_cbf/<robot>/pose``, ``…/cmd_vel``, ``…/broadcast``; liveliness tokens
  ``deadlock_cbf/@alive/<robot>`` (up, cycling at the fleet's rate) and ``deadlock_cbf/@starting/<robot>`` (its
  process runs but is still compiling or loading its kernels: up to minutes on a cold cache);
* ROS 2 (``rmw_zenoh`` ≥ 0.2.4, Jazzy and later): ``<domain>/<robot>/<topic>/<pkg>::msg::dds_::<Type>_/RIHS01_<hash>``,
  the type hash from the typestore, with the 33-byte attachment ``<q sequence number, q source time [ns], B 16,
  16-byte GID>`` that ``rmw_zenoh`` subscribers require (:func:`attachment`).  Humble's rmw_zenoh (0.1.x) used
  another attachment and no hash: not covered.
"""

from __future__ import annotations

import math
import struct
from functools import lru_cache
from typing import Any, NamedTuple

import numpy as np

from ..agent import Broadcast

__all__ = ["BROADCAST_MSG", "BROADCAST_TYPE", "PREFIX", "Pose", "Twist", "attachment", "decode_broadcast",
           "decode_pose", "decode_twist", "encode_broadcast", "encode_pose", "encode_twist", "key", "liveliness_key",
           "parse_attachment", "split_stamp", "stamp_seconds", "starting_key", "type_hash", "typestore", "yaw_of"]

BROADCAST_TYPE = "deadlock_cbf_msgs/msg/Broadcast"
#: the broadcast message's definition (ROS 2 .msg syntax)
BROADCAST_MSG = """std_msgs/Header header
geometry_msgs/Point position
geometry_msgs/Vector3 velocity
float64 risk
float64 radius
bool pressed
float64 waiting
"""
PREFIX = "deadlock_cbf"
TOPIC_TYPES = {"pose": "geometry_msgs/msg/PoseStamped", "broadcast": BROADCAST_TYPE}
_ATTACHMENT = struct.Struct("<qqB16s")


class Pose(NamedTuple):
    """A robot's pose: body centre (x, y) [m], yaw φ [rad], and the stamp [s]."""

    t: float
    x: float
    y: float
    yaw: float


class Twist(NamedTuple):
    """A command: linear (x, y) [m/s] and angular z [rad/s]; a unicycle's (v, ω) is (linear_x, angular_z)."""

    linear_x: float
    linear_y: float
    angular_z: float


@lru_cache(maxsize=1)
def typestore() -> Any:
    """The ROS 2 Jazzy typestore of ``rosbags`` with the broadcast type registered."""
    try:
        from rosbags.typesys import Stores, get_types_from_msg, get_typestore
    except ImportError as exc:  # pragma: no cover - the runtime extra
        raise ImportError("the runtime needs rosbags: pip install 'deadlock-cbf[runtime]'") from exc
    ts = get_typestore(Stores.ROS2_JAZZY)
    ts.register(get_types_from_msg(BROADCAST_MSG, BROADCAST_TYPE))
    return ts


def type_hash(msgtype: str) -> str:
    """The RIHS01 type hash ROS 2 (Iron and later) gives ``msgtype``, e.g. ``RIHS01_9c45…`` for Twist."""
    return str(typestore().hash_rihs01(msgtype))


def key(robot: str, topic: str, msgtype: str | None = None, ros2_domain: int | None = None) -> str:
    """The key expression of ``topic`` (pose, cmd_vel, broadcast) of ``robot``: plain, or ``rmw_zenoh``'s for ROS 2
    domain ``ros2_domain`` (then ``msgtype``, e.g. ``geometry_msgs/msg/Twist``, names the type and its hash)."""
    if ros2_domain is None:
        return f"{PREFIX}/{robot}/{topic}"
    msgtype = msgtype or TOPIC_TYPES[topic]
    pkg, _, name = msgtype.split("/")
    return f"{ros2_domain}/{robot.strip('/')}/{topic}/{pkg}::msg::dds_::{name}_/{type_hash(msgtype)}"


def liveliness_key(robot: str) -> str:
    """A robot process's liveliness token: it is up and cycles at the fleet's rate."""
    return f"{PREFIX}/@alive/{robot}"


def starting_key(robot: str) -> str:
    """A robot process's token while it starts (warming up its kernels), before :func:`liveliness_key`'s."""
    return f"{PREFIX}/@starting/{robot}"


def attachment(sequence: int, t_ns: int, gid: bytes) -> bytes:
    """``rmw_zenoh``'s per-sample attachment: sequence number, source timestamp [ns], GID length 16, 16-byte GID."""
    if len(gid) != 16:
        raise ValueError(f"a GID has 16 bytes. Got {len(gid)}")
    return _ATTACHMENT.pack(sequence, t_ns, 16, gid)


def parse_attachment(raw: bytes) -> tuple[int, int, bytes]:
    """(sequence number, source timestamp [ns], GID) of an ``rmw_zenoh`` attachment."""
    if len(raw) != _ATTACHMENT.size:
        raise ValueError(f"an rmw_zenoh attachment has {_ATTACHMENT.size} bytes. Got {len(raw)}")
    seq, t_ns, n, gid = _ATTACHMENT.unpack(raw)
    if n != 16:
        raise ValueError(f"an rmw_zenoh attachment's GID length is 16. Got {n}")
    return seq, t_ns, gid


def split_stamp(t: float) -> tuple[int, int]:
    """A time [s] as ROS 2's (sec, nanosec)."""
    sec = math.floor(t)
    return sec, min(int(round((t - sec) * 1e9)), 999_999_999)


def stamp_seconds(header: Any) -> float:
    """The time [s] of a ROS 2 header's stamp."""
    return float(header.stamp.sec) + 1e-9 * float(header.stamp.nanosec)


def yaw_of(q: Any) -> float:
    """The rotation about z [rad] of a unit quaternion (x, y, z, w)."""
    return math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))


def _header(t: float, frame: str) -> Any:
    ts = typestore()
    sec, nanosec = split_stamp(t)
    return ts.types["std_msgs/msg/Header"](stamp=ts.types["builtin_interfaces/msg/Time"](sec=sec, nanosec=nanosec),
                                           frame_id=frame)


def encode_pose(pose: Pose, frame: str = "map") -> bytes:
    ts = typestore()
    half = 0.5 * pose.yaw
    body = ts.types["geometry_msgs/msg/Pose"](
        position=ts.types["geometry_msgs/msg/Point"](x=pose.x, y=pose.y, z=0.0),
        orientation=ts.types["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=math.sin(half), w=math.cos(half)))
    msg = ts.types["geometry_msgs/msg/PoseStamped"](header=_header(pose.t, frame), pose=body)
    return bytes(ts.serialize_cdr(msg, "geometry_msgs/msg/PoseStamped"))


def decode_pose(raw: bytes) -> Pose:
    msg = typestore().deserialize_cdr(raw, "geometry_msgs/msg/PoseStamped")
    p = msg.pose.position
    return Pose(stamp_seconds(msg.header), float(p.x), float(p.y), yaw_of(msg.pose.orientation))


def encode_twist(cmd: Twist, stamped: bool = False, t: float = 0.0, frame: str = "base_link") -> bytes:
    ts = typestore()
    v3 = ts.types["geometry_msgs/msg/Vector3"]
    twist = ts.types["geometry_msgs/msg/Twist"](linear=v3(x=cmd.linear_x, y=cmd.linear_y, z=0.0),
                                                  angular=v3(x=0.0, y=0.0, z=cmd.angular_z))
    if not stamped:
        return bytes(ts.serialize_cdr(twist, "geometry_msgs/msg/Twist"))
    msg = ts.types["geometry_msgs/msg/TwistStamped"](header=_header(t, frame), twist=twist)
    return bytes(ts.serialize_cdr(msg, "geometry_msgs/msg/TwistStamped"))


def decode_twist(raw: bytes, stamped: bool = False) -> Twist:
    ts = typestore()
    if stamped:
        tw = ts.deserialize_cdr(raw, "geometry_msgs/msg/TwistStamped").twist
    else:
        tw = ts.deserialize_cdr(raw, "geometry_msgs/msg/Twist")
    return Twist(float(tw.linear.x), float(tw.linear.y), float(tw.angular.z))


def encode_broadcast(b: Broadcast, t: float, frame: str = "map") -> bytes:
    """A :class:`~deadlock_cbf.agent.Broadcast` (lengths in metres, 2-D or 3-D) as the project's CDR message."""
    ts = typestore()
    x, u = np.zeros(3), np.zeros(3)
    x[: b.x.shape[0]], u[: b.u.shape[0]] = b.x, b.u
    msg = ts.types[BROADCAST_TYPE](
        header=_header(t, frame), position=ts.types["geometry_msgs/msg/Point"](x=x[0], y=x[1], z=x[2]),
        velocity=ts.types["geometry_msgs/msg/Vector3"](x=u[0], y=u[1], z=u[2]), risk=float(b.risk),
        radius=float(b.radius), pressed=bool(b.pressed), waiting=float(b.waiting))
    return bytes(ts.serialize_cdr(msg, BROADCAST_TYPE))


def decode_broadcast(raw: bytes, dim: int = 2) -> tuple[float, Broadcast]:
    """(stamp [s], the :class:`~deadlock_cbf.agent.Broadcast` in ``dim`` dimensions) of a broadcast message."""
    msg = typestore().deserialize_cdr(raw, BROADCAST_TYPE)
    p, v = msg.position, msg.velocity
    x, u = np.array([p.x, p.y, p.z])[:dim], np.array([v.x, v.y, v.z])[:dim]
    return stamp_seconds(msg.header), Broadcast(x=x, u=u, risk=float(msg.risk), radius=float(msg.radius),
                                         pressed=bool(msg.pressed), waiting=float(msg.waiting))
