"""The per-robot runtime: wire formats against ROS 2's published values, fleet files, the rate limiter, in-process
fleets reproducing simulate(), and Zenoh on 127.0.0.1 (the dropout policy: test_dropouts.py)."""

from __future__ import annotations

import math
import struct
import time

import numpy as np
import pytest

pytest.importorskip("zenoh")
pytest.importorskip("rosbags")

from deadlock_cbf import ScenarioError, simulate  # noqa: E402
from deadlock_cbf.agent import Broadcast  # noqa: E402
from deadlock_cbf.runtime import wire  # noqa: E402
from deadlock_cbf.runtime.fleet import fleet_from_mapping  # noqa: E402
from deadlock_cbf.runtime.node import Rate, controller_of  # noqa: E402
from deadlock_cbf.runtime.sim import run_local  # noqa: E402

# Type hashes as ROS 2 Jazzy prints them (`ros2 topic info --verbose`, rosidl-generated sources)
ROS2_HASHES = {
    "geometry_msgs/msg/Twist": "RIHS01_9c45bf16fe0983d80e3cfe750d6835843d265a9a6c46bd2e609fcddde6fb8d2a",
    "geometry_msgs/msg/TwistStamped": "RIHS01_5f0fcd4f81d5d06ad9b4c4c63e3ea51b82d6ae4d0558f1d475229b1121db6f64",
    "geometry_msgs/msg/PoseStamped": "RIHS01_10f3786d7d40fd2b54367835614bff85d4ad3b5dab62bf8bca0cc232d73b4cd8",
    "std_msgs/msg/String": "RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18",
}


def _fleet(**fleet):
    agents = [{"name": "a", "start": [0.0, 0.0], "goal": [12.0, 0.3], "radius": 1.0},
              {"name": "b", "start": [12.0, 0.0], "goal": [0.0, -0.2], "radius": 1.2},
              {"name": "c", "start": [6.0, -7.0], "goal": [6.2, 7.0], "radius": 0.9}]
    doc = {"agents": agents, "length_unit": 0.1, "fleet": {"rate_hz": 20, "duration_s": 30, **fleet}}
    return doc


@pytest.mark.parametrize("msgtype", sorted(ROS2_HASHES))
def test_type_hashes_are_ros2s(msgtype):
    assert wire.type_hash(msgtype) == ROS2_HASHES[msgtype]


def test_keys_plain_and_rmw_zenoh():
    assert wire.key("r1", "cmd_vel") == "deadlock_cbf/r1/cmd_vel"
    assert wire.key("r1", "cmd_vel", "geometry_msgs/msg/Twist", 0) == (
        "0/r1/cmd_vel/geometry_msgs::msg::dds_::Twist_/" + ROS2_HASHES["geometry_msgs/msg/Twist"])
    pose = wire.key("r1", "pose", ros2_domain=42)
    assert pose == "42/r1/pose/geometry_msgs::msg::dds_::PoseStamped_/" + ROS2_HASHES["geometry_msgs/msg/PoseStamped"]
    assert wire.liveliness_key("r1") == "deadlock_cbf/@alive/r1"


def test_cdr_bytes():
    """A Twist is the 4-byte little-endian CDR header and six float64 (52 bytes, as rosbags and ROS 2 write it)."""
    raw = wire.encode_twist(wire.Twist(0.37, -0.11, -0.83))
    assert raw == b"\x00\x01\x00\x00" + struct.pack("<6d", 0.37, -0.11, 0.0, 0.0, 0.0, -0.83)
    assert wire.decode_twist(raw) == wire.Twist(0.37, -0.11, -0.83)
    stamped = wire.encode_twist(wire.Twist(0.5, 0.0, 0.25), stamped=True, t=12.75, frame="base_link")
    # header: stamp (int32 sec, uint32 nanosec), frame_id (uint32 length incl. NUL, chars), padding to 8, 6 doubles
    want = (b"\x00\x01\x00\x00" + struct.pack("<iI", 12, 750_000_000) + struct.pack("<I", 10) + b"base_link\x00"
            + b"\x00\x00" + struct.pack("<6d", 0.5, 0, 0, 0, 0, 0.25))
    assert stamped == want
    assert wire.decode_twist(stamped, stamped=True) == wire.Twist(0.5, 0.0, 0.25)


def test_pose_and_broadcast_round_trip():
    pose = wire.Pose(t=3.25, x=-1.5, y=2.25, yaw=-2.9)
    back = wire.decode_pose(wire.encode_pose(pose))
    assert back.t == pytest.approx(3.25) and (back.x, back.y) == (-1.5, 2.25)
    assert back.yaw == pytest.approx(-2.9, abs=1e-12)
    b = Broadcast(x=np.array([1.25, -3.5]), u=np.array([0.3, -0.7]), risk=-0.42, radius=0.35, pressed=True,
                  waiting=0.625)
    t, got = wire.decode_broadcast(wire.encode_broadcast(b, t=7.5))
    assert t == pytest.approx(7.5) and got.pressed and got.risk == -0.42 and got.radius == 0.35
    assert got.waiting == 0.625
    np.testing.assert_array_equal(got.x, b.x)
    np.testing.assert_array_equal(got.u, b.u)


def test_attachment_is_rmw_zenohs_33_bytes():
    gid = bytes(range(16))
    raw = wire.attachment(7, 1_700_000_000_123_456_789, gid)
    assert len(raw) == 33
    assert raw == struct.pack("<q", 7) + struct.pack("<q", 1_700_000_000_123_456_789) + b"\x10" + gid
    assert wire.parse_attachment(raw) == (7, 1_700_000_000_123_456_789, gid)
    with pytest.raises(ValueError, match="33 bytes"):
        wire.parse_attachment(raw[:-1])


@pytest.mark.parametrize("change, words", [
    (lambda d: d["agents"][1].update(name="a"), "unique"),
    (lambda d: d["agents"][0].pop("name"), "agents[0].name"),
    (lambda d: d["agents"][0].update(name="r 1"), "agents[0].name"),
    (lambda d: d["fleet"].update(rate_hz=0), "rate_hz"),
    (lambda d: d["fleet"].update(speed=3), "unknown key"),
    (lambda d: d["fleet"].update(transport={"hub": "7447"}), "endpoint"),
    (lambda d: d["fleet"].update(transport={"cmd_vel": "Odometry"}), "cmd_vel"),
    (lambda d: d["fleet"].update(sim={"die": {"zed": 3.0}}), "unknown key"),
    (lambda d: d["fleet"].update(method="magic"), "fleet.method"),
    (lambda d: d["fleet"].update(sim={"command_timeout_s": 0.3}), "exceeds stale_after / rate_hz = 0.25 s"),
    (lambda d: d["fleet"].update(stale_after=2, sim={"command_timeout_s": 0.25}), "raise fleet.stale_after"),
    (lambda d: d["fleet"].update(sim={"stall": 1.0}), "fleet.sim.stall"),
    (lambda d: d["fleet"].update(sim={"delay_s": 0.25}), "too old to act on"),
    (lambda d: d.update(dt=0.1), "differs from 1 / fleet.rate_hz"),
    (lambda d: d.pop("fleet"), "fleet:"),
    (lambda d: [a.update(start=[*a["start"], 0.0], goal=[*a["goal"], 1.0]) for a in d["agents"]], "planar"),
])
def test_bad_fleet_files(change, words):
    doc = _fleet()
    change(doc)
    with pytest.raises(ScenarioError, match=words.replace("[", r"\[").replace("]", r"\]")):
        fleet_from_mapping(doc)


def test_rate_counts_late_cycles_without_catching_up():
    now = [0.0]
    slept = []

    def sleep(s):
        slept.append(s)
        now[0] += s

    rate = Rate(10.0, clock=lambda: now[0], sleep=sleep)
    now[0] += 0.03
    assert rate.sleep() is False and slept[-1] == pytest.approx(0.07)
    now[0] += 0.25  # a cycle that overran
    assert rate.sleep() is True and rate.late == 1
    now[0] += 0.01
    assert rate.sleep() is False and slept[-1] == pytest.approx(0.09)  # the next one is a full period later


@pytest.mark.parametrize("dynamics", ["single_integrator", "unicycle"])
def test_local_fleet_reproduces_simulate(dynamics):
    """Every robot as its own node, exchanging only broadcasts (in metres on the wire, decimetres in the file),
    in lockstep with the simulated robots: the same trajectories as simulate() of the fleet's scenario."""
    doc = _fleet(sim={"rate_hz": 20})
    doc["params"] = {"alpha": 0.8, "gamma": 1.3, "clf_mode": "track"}
    if dynamics == "unicycle":
        doc.update(dynamics="unicycle", projection_distance=0.3, robot="rosbot2-pro")
    fleet = fleet_from_mapping(doc)
    rec: list = []
    report = run_local(fleet, duration_s=16.0, record=rec)
    traj = simulate(fleet.scenario, controller_of(fleet), steps=len(rec) - 1)
    np.testing.assert_allclose(np.array(rec) / 0.1, traj.x, atol=1e-7)
    assert report.collisions == 0 and report.all_home, report.summary()


def test_local_fleet_with_a_robot_that_dies_and_noisy_poses():
    doc = _fleet(sim={"die": {"c": 1.0}, "pose_noise": 0.002, "rate_hz": 100, "seed": 3})
    doc["params"] = {"margin": 0.1}  # 2 × the noise bound, in the file's unit (decimetres)
    report = run_local(fleet_from_mapping(doc), duration_s=30.0)
    assert report.dead == ["c"] and report.collisions == 0
    assert set(report.reached_s) == {"a", "b"} and report.all_home


def _free_port() -> int:
    from deadlock_cbf.runtime.launch import free_port

    return free_port()


def _session(listen=None, connect=None):
    from deadlock_cbf.runtime.zenoh_backend import open_session

    return open_session(fleet_from_mapping(_fleet(transport={"lease_ms": 500})), listen, connect)


def _wait(cond, timeout=10.0):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if cond():
            return True
        time.sleep(0.02)
    return False


def test_zenoh_backends_exchange_broadcasts_and_see_departures():
    """Two robots' backends on 127.0.0.1: pose in, broadcast across, liveliness gone when one closes."""
    from deadlock_cbf.runtime.zenoh_backend import ZenohBackend, close_within

    port = _free_port()
    hub = _session(listen=f"tcp/127.0.0.1:{port}")
    fleet = fleet_from_mapping(_fleet(transport={"hub": f"tcp/127.0.0.1:{port}", "lease_ms": 500}))
    a, b = ZenohBackend(fleet, "a"), ZenohBackend(fleet, "b")
    try:
        a.ready()
        b.ready()
        pose_pub = hub.declare_publisher(wire.key("a", "pose"))
        msg = Broadcast(x=np.array([0.5, 0.25]), u=np.array([0.1, 0.0]), risk=0.2, radius=0.1)
        got_pose, got_b = [], []

        def exchange():
            pose_pub.put(wire.encode_pose(wire.Pose(1.0, 0.5, 0.25, 0.1)))
            a.send(wire.Twist(0.1, 0.0, 0.2), msg, t=1.0)
            got_pose.append(a.pose())
            got_b.extend(b.broadcasts())
            return got_pose[-1] is not None and got_b

        assert _wait(exchange), "no pose or broadcast within 10 s"
        assert got_b[0][0] == "a" and got_b[0][1] == pytest.approx(1.0)
        assert not [m for m in a.broadcasts() if m[0] == "a"]  # its own broadcast never comes back
        assert got_pose[-1].x == 0.5
        b.departed()
        a.close()
        gone: list = []
        assert _wait(lambda: bool(gone.extend(b.departed()) or "a" in gone)), "departure not seen"
    finally:
        b.close()
        close_within(hub)


def test_ros2_mode_publishes_rmw_zenoh_keys_and_attachments():
    """In ROS 2 mode a robot's cmd_vel goes out on rmw_zenoh's key, as CDR, with the 33-byte attachment."""
    import zenoh

    from deadlock_cbf.runtime.zenoh_backend import ZenohBackend, close_within

    port = _free_port()
    hub = _session(listen=f"tcp/127.0.0.1:{port}")
    fleet = fleet_from_mapping(_fleet(transport={"hub": f"tcp/127.0.0.1:{port}", "ros2_domain": 3,
                                                 "cmd_vel": "TwistStamped"}))
    sub = hub.declare_subscriber("3/a/cmd_vel/**", zenoh.handlers.FifoChannel(16))
    a = ZenohBackend(fleet, "a")
    try:
        msg = Broadcast(x=np.zeros(2), u=np.zeros(2), risk=0.0, radius=0.1)
        samples: list = []

        def got():
            a.send(wire.Twist(0.2, 0.0, -0.4), msg, t=2.5)
            s = sub.try_recv()
            if s is not None:
                samples.append(s)
            return bool(samples)

        assert _wait(got)
        s = samples[0]
        assert str(s.key_expr) == ("3/a/cmd_vel/geometry_msgs::msg::dds_::TwistStamped_/"
                                   + ROS2_HASHES["geometry_msgs/msg/TwistStamped"])
        seq, t_ns, gid = wire.parse_attachment(s.attachment.to_bytes())
        assert seq >= 1 and len(gid) == 16 and abs(t_ns - time.time_ns()) < 60e9
        assert wire.decode_twist(s.payload.to_bytes(), stamped=True) == wire.Twist(0.2, 0.0, -0.4)
    finally:
        a.close()
        close_within(hub)


FLEET_FAULTS = {"none": {}, "loss 20 %": {"loss": 0.2}, "delay 100 ms": {"delay_s": 0.1},
                "pose noise 1 cm": {"pose_noise": 0.01}, "r1 killed at 5 s": {"die": {"r1": 5.0}},
                "half the cycles skipped": {"stall": 0.5}}


@pytest.mark.parametrize("fault", sorted(FLEET_FAULTS))
def test_fleet_of_processes_over_zenoh(tmp_path, fault):
    """`deadlock-cbf fleet` on examples/fleet.yaml (four ROSbots swapping around a post): fleet-sim and one agent
    process per robot over Zenoh on 127.0.0.1, under each fault (message loss and delay on poses and broadcasts,
    pose noise, a robot whose process is killed mid-run); every live robot home, no collision, every bag of a
    process that was not killed readable, and `fleet-report` turns them into the simulator's outputs."""
    import json
    from pathlib import Path

    import yaml

    from deadlock_cbf.cli import main

    doc = yaml.safe_load((Path(__file__).parents[1] / "examples" / "fleet.yaml").read_text())
    doc["fleet"]["transport"].update(hub=f"tcp/127.0.0.1:{_free_port()}", lease_ms=500)
    doc["fleet"]["sim"].update(FLEET_FAULTS[fault], seed=5)
    path = tmp_path / "fleet.yaml"
    path.write_text(yaml.safe_dump(doc))
    t0 = time.monotonic()
    assert main(["fleet", "--fleet", str(path), "--out", str(tmp_path / "run")]) == 0
    assert time.monotonic() - t0 < 150
    res = json.loads((tmp_path / "run" / "fleet.json").read_text())
    sim = res["sim"]
    dead = list(FLEET_FAULTS[fault].get("die", {}))
    assert sim["robots_started"] == ["r0", "r1", "r2", "r3"] and sim["dead"] == dead
    assert sim["collisions"] == 0 and sim["min_separation_m"] > 0 and sim["all_home"], sim
    agents = {a["robot"]: a for a in res["agents"] if a}
    assert set(agents) == {"r0", "r1", "r2", "r3"} - set(dead)  # a killed process writes no report
    assert all(a["reached_s"] is not None and a["late_cycles"] <= 5 for a in agents.values()), agents
    assert main(["fleet-report", str(tmp_path / "run"), "--out", str(tmp_path / "report")]) == 0
    m = json.loads((tmp_path / "report" / "metrics.json").read_text())
    assert m["unreadable_bags"] == dead and m["collisions"] == 0 and m["n_agents"] == 4
    assert math.isfinite(m["min_separation"])


def test_runtime_command_line_errors_and_local_fleet(tmp_path, capsys):
    import json
    from pathlib import Path

    from deadlock_cbf.cli import main

    example = str(Path(__file__).parents[1] / "examples" / "fleet.yaml")
    assert main(["agent", "--fleet", str(tmp_path / "nope.yaml"), "--id", "r0"]) == 2
    assert "fleet file not found" in capsys.readouterr().err
    assert main(["agent", "--fleet", example, "--id", "r9"]) == 2
    assert "no robot named 'r9'" in capsys.readouterr().err
    assert main(["fleet", "--fleet", example, "--hub", "7450", "--out", str(tmp_path / "x")]) == 2
    assert "--hub must be a Zenoh endpoint" in capsys.readouterr().err
    assert main(["fleet-report", str(tmp_path), "--out", str(tmp_path / "r")]) == 2
    assert "not the output of 'deadlock-cbf fleet'" in capsys.readouterr().err
    assert main(["fleet", "--fleet", example, "--local", "--out", str(tmp_path / "local")]) == 0
    res = json.loads((tmp_path / "local" / "fleet.json").read_text())["sim"]
    assert res["all_home"] and res["collisions"] == 0 and res["min_control_separation_m"] > 0


def test_rclpy_backend_against_a_stand_in_rclpy(monkeypatch):
    """The rclpy backend's wiring, against stand-ins with rclpy's and geometry_msgs' interfaces (no ROS here):
    the pose callback only stores; pose() spins without blocking; send() publishes the command on
    /<robot>/cmd_vel and the broadcast on the Zenoh side."""
    import sys
    import types
    from types import SimpleNamespace as NS

    def vec():
        return NS(x=0.0, y=0.0, z=0.0)

    class TwistMsg:
        def __init__(self):
            self.linear, self.angular = vec(), vec()

    class TwistStampedMsg:
        def __init__(self):
            self.header, self.twist = NS(stamp=NS(sec=0, nanosec=0), frame_id=""), TwistMsg()

    log: dict = {"spins": [], "published": []}

    class Node:
        def create_subscription(self, msgtype, topic, callback, depth):
            log["sub"] = (msgtype.__name__, topic)
            log["callback"] = callback

        def create_publisher(self, msgtype, topic, depth):
            log["pub"] = (msgtype.__name__, topic)
            return NS(publish=log["published"].append)

        def destroy_node(self):
            log["destroyed"] = True

    rclpy = types.ModuleType("rclpy")
    rclpy.ok, rclpy.init = (lambda: False), (lambda: log.setdefault("init", True))
    rclpy.create_node = lambda name: (log.setdefault("node", name), Node())[1]
    rclpy.spin_once = lambda node, timeout_sec: log["spins"].append(timeout_sec)
    gm = types.ModuleType("geometry_msgs")
    gm.msg = types.ModuleType("geometry_msgs.msg")
    gm.msg.PoseStamped, gm.msg.Twist, gm.msg.TwistStamped = type("PoseStamped", (), {}), TwistMsg, TwistStampedMsg
    for mod, obj in (("rclpy", rclpy), ("geometry_msgs", gm), ("geometry_msgs.msg", gm.msg)):
        monkeypatch.setitem(sys.modules, mod, obj)
    from deadlock_cbf.runtime.ros2_node import RclpyBackend

    sent: list = []
    zen = NS(broadcasts=lambda: [], departed=lambda: [], send_broadcast=lambda b, t: sent.append((b, t)),
             close=lambda: log.setdefault("zenoh_closed", True), ready=lambda: log.setdefault("ready", True))
    fleet = fleet_from_mapping(_fleet(transport={"cmd_vel": "TwistStamped"}))
    be = RclpyBackend(fleet, "b", zen)
    assert log["sub"] == ("PoseStamped", "/b/pose") and log["pub"] == ("TwistStampedMsg", "/b/cmd_vel")
    assert be.pose() is None and log["spins"] == [0.0]
    yaw = 0.7
    log["callback"](NS(header=NS(stamp=NS(sec=3, nanosec=250_000_000)),
                       pose=NS(position=NS(x=1.5, y=-2.0, z=0.0),
                               orientation=NS(x=0.0, y=0.0, z=math.sin(yaw / 2), w=math.cos(yaw / 2)))))
    p = be.pose()
    assert (p.t, p.x, p.y) == (3.25, 1.5, -2.0) and p.yaw == pytest.approx(yaw)
    b = Broadcast(x=np.zeros(2), u=np.zeros(2), risk=0.0, radius=0.1)
    be.send(wire.Twist(0.4, 0.0, -0.9), b, t=5.5)
    msg = log["published"][0]
    assert (msg.twist.linear.x, msg.twist.angular.z) == (0.4, -0.9)
    assert (msg.header.stamp.sec, msg.header.stamp.nanosec) == (5, 500_000_000) and sent == [(b, 5.5)]
    be.ready()
    be.close()
    assert log["ready"] and log["destroyed"] and log["zenoh_closed"]


def test_agent_and_fleet_sim_never_overwrite(tmp_path, capsys):
    from pathlib import Path

    from deadlock_cbf.cli import main

    example = str(Path(__file__).parents[1] / "examples" / "fleet.yaml")
    (tmp_path / "agent-r0.json").write_text("mine")
    assert main(["agent", "--fleet", example, "--id", "r0", "--out", str(tmp_path)]) == 2
    assert "exists" in capsys.readouterr().err and (tmp_path / "agent-r0.json").read_text() == "mine"
    (tmp_path / "bag").mkdir()
    assert main(["fleet-sim", "--fleet", example, "--bag", str(tmp_path / "bag")]) == 2
    assert "exists" in capsys.readouterr().err
