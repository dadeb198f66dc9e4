"""An ``rclpy`` backend for users with a ROS 2 install: the robot's pose and command through ROS 2 topics.

``deadlock-cbf agent --fleet F --id NAME --rclpy`` runs the same node with its own pose from ``/<NAME>/pose``
(``geometry_msgs/msg/PoseStamped``) and its command on ``/<NAME>/cmd_vel`` (``Twist`` or ``TwistStamped``, as the
fleet file says) through ``rclpy`` and whatever RMW the ROS 2 install uses; the broadcasts between robots stay on
Zenoh (:class:`~.zenoh_backend.ZenohBackend`: the project's broadcast type is not a ROS 2 package).  ``rclpy`` is
imported only here.  The subscription callback only stores the newest pose; the control loop spins the node
without blocking (``spin_once(timeout_sec=0)``) at the start of each cycle.
"""

from __future__ import annotations

from typing import Any

from ..agent import Broadcast
from .fleet import Fleet
from .wire import Pose, Twist, split_stamp, stamp_seconds, yaw_of

__all__ = ["RclpyBackend"]


class RclpyBackend:
    """Robot ``name``'s :class:`~deadlock_cbf.runtime.node.Backend`: pose and command over ``rclpy``, broadcasts
    over ``broadcasts`` (a Zenoh backend)."""

    def __init__(self, fleet: Fleet, name: str, broadcasts: Any) -> None:
        try:
            import rclpy
            from geometry_msgs.msg import PoseStamped, TwistStamped
            from geometry_msgs.msg import Twist as RosTwist
        except ImportError as exc:
            raise ImportError("--rclpy needs a sourced ROS 2 install (rclpy, geometry_msgs)") from exc
        self.rclpy, self.name, self.zenoh = rclpy, name, broadcasts
        self.stamped = fleet.transport.cmd_vel == "TwistStamped"
        self._msg = TwistStamped if self.stamped else RosTwist
        if not rclpy.ok():
            rclpy.init()
        self.node = rclpy.create_node(f"deadlock_cbf_{name}")
        self.node.create_subscription(PoseStamped, f"/{name}/pose", self._on_pose, 10)
        self.pub = self.node.create_publisher(self._msg, f"/{name}/cmd_vel", 10)
        self.latest: Pose | None = None

    def _on_pose(self, msg: Any) -> None:  # only stores: no ROS call, no blocking
        p = msg.pose.position
        self.latest = Pose(stamp_seconds(msg.header), float(p.x), float(p.y), yaw_of(msg.pose.orientation))

    def pose(self) -> Pose | None:
        self.rclpy.spin_once(self.node, timeout_sec=0.0)
        return self.latest

    def broadcasts(self) -> list[tuple[str, float, Broadcast]]:
        return list(self.zenoh.broadcasts())

    def departed(self) -> list[str]:
        return list(self.zenoh.departed())

    def send(self, cmd: Twist, broadcast: Broadcast | None, t: float) -> None:
        msg = self._msg()
        twist = msg.twist if self.stamped else msg
        if self.stamped:
            msg.header.stamp.sec, msg.header.stamp.nanosec = split_stamp(t)
            msg.header.frame_id = "base_link"
        twist.linear.x, twist.linear.y, twist.angular.z = cmd.linear_x, cmd.linear_y, cmd.angular_z
        self.pub.publish(msg)
        self.zenoh.send_broadcast(broadcast, t)

    def close(self) -> None:
        try:
            self.node.destroy_node()
        finally:
            self.zenoh.close()

    def __getattr__(self, attr: str) -> Any:  # ready(), shutdown_requested() of the Zenoh side
        return getattr(self.zenoh, attr)
