"""The runtime's dropout policy: what a robot makes of a neighbour it no longer hears, the watchdog that policy
needs, and a fleet whose processes are starved of CPU (most control cycles skipped)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

pytest.importorskip("zenoh")
pytest.importorskip("rosbags")

from deadlock_cbf.agent import Broadcast  # noqa: E402
from deadlock_cbf.runtime.fleet import fleet_from_mapping  # noqa: E402
from deadlock_cbf.runtime.node import NeighbourTable  # noqa: E402
from deadlock_cbf.runtime.sim import run_local  # noqa: E402


def _circle(n: int, seconds: float) -> dict:
    """n ROSbots (decimetres, radius 1.5) swapping across a circle, 20 Hz, as benchmarks/fleet_latency.py."""
    r, a = max(10.0, 1.6 * n), 2 * math.pi * np.arange(n) / n
    agents = [{"name": f"r{i}", "start": [r * math.cos(t), r * math.sin(t)],
               "goal": [-r * math.cos(t), -r * math.sin(t)], "radius": 1.5} for i, t in enumerate(a)]
    return {"dynamics": "unicycle", "projection_distance": 0.5, "length_unit": 0.1, "robot": "rosbot2-pro",
            "params": {"clf_mode": "track", "margin": 0.5}, "agents": agents,
            "fleet": {"rate_hz": 20, "duration_s": seconds, "sim": {"rate_hz": 100}}}


def test_neighbour_table_dropout_policy():
    """Heard within stale_after cycles: a neighbour (moved on to now by its velocity, within limits); silent for
    longer or departed: a static disc over its way at its velocity, from a period back to the staleness window on;
    silent beyond forget_after, where set: gone; by default: never forgotten."""
    table = NeighbourTable(stale_after=2, forget_after=4)
    b = Broadcast(x=np.array([1.0, 2.0]), u=np.array([0.6, -0.8]), risk=0.1, radius=0.3)
    table.update([("n1", 10.0, b)], [])
    live, silent = table.split(10.02, period=0.05)
    assert len(live) == 1 and not silent
    np.testing.assert_allclose(live[0].x, [1.012, 1.984])
    live, _ = table.split(11.0, period=0.05)
    np.testing.assert_allclose(live[0].x, [1.06, 1.92])  # at most the staleness window (2 periods) ahead
    live, _ = table.split(9.0, period=0.05)
    np.testing.assert_allclose(live[0].x, [0.97, 2.04])  # and back by at most one period
    table.update([("n1", 9.0, b._replace(x=np.array([9.0, 9.0])))], [])  # an older message arriving late: ignored
    np.testing.assert_allclose(table.heard["n1"].msg.x, [1.0, 2.0])
    for _ in range(2):
        table.update([], [])
    live, silent = table.split(10.2, 0.05)
    assert not live and len(silent) == 1
    np.testing.assert_allclose(silent[0].x, [1.015, 1.98])  # the middle of its way, −1 to +2 periods at ū
    assert silent[0].radius == pytest.approx(0.3 + 0.075) and not np.any(silent[0].u)
    table.update([], [])
    table.update([], [])
    assert table.split(10.3, 0.05) == ([], [])  # forgotten
    table.update([("n2", 1.0, b)], [])
    table.update([], ["n2"])
    assert table.split(1.0, 0.05)[0] == [] and len(table.split(1.0, 0.05)[1]) == 1  # departed: an obstacle
    keep = NeighbourTable(stale_after=2)
    keep.update([("n1", 0.0, b)], ["n1"])
    for _ in range(10_000):
        keep.update([], [])
    assert len(keep.split(500.0, 0.05)[1]) == 1  # the default: a silent robot may still be there


@settings(max_examples=200, deadline=None)
@given(x=st.tuples(*[st.floats(-50, 50)] * 2), u=st.tuples(*[st.floats(-3, 3)] * 2), r=st.floats(0.05, 5),
       stale=st.integers(1, 20), period=st.floats(0.005, 0.5), frac=st.floats(0, 1))
def test_a_silent_neighbour_is_covered_wherever_its_watchdog_can_stop_it(x, u, r, stale, period, frac):
    """A neighbour goes silent; it stopped somewhere on its way at its broadcast velocity, from one period before
    its last broadcast's stamp (it died before it got there) to stale_after periods after it (its watchdog): its
    disc at every such place is inside the static disc the table gives, including where the last live prediction
    put it (no jump when it turns silent)."""
    table = NeighbourTable(stale_after=stale, forget_after=stale + 5)
    b = Broadcast(x=np.array(x), u=np.array(u), risk=0.0, radius=r)
    table.update([("n", 0.0, b)], [])
    w = stale * period
    last_live = table.split(w, period)[0][0].x
    for _ in range(stale + 1):
        table.update([], [])
    (disc,) = table.split(w, period)[1]
    for at in (np.array(x) + (frac * (w + period) - period) * np.array(u), last_live):
        assert np.linalg.norm(at - disc.x) + r <= disc.radius + 1e-9 * (1 + abs(disc.radius))


def test_a_fleet_whose_processes_skip_most_cycles_does_not_collide():
    """24 ROSbots on a circle whose processes skip 70 % of their control cycles (``sim.stall``: starved of CPU,
    their robots holding their last commands), 20 s: with each robot's watchdog stopping it within stale_after
    periods of its last command — when its neighbours take it for a stopped one — no two bodies overlap.  With a
    watchdog twice as slow (0.5 s, what fleet-sim had; a fleet file now refuses it) the same run collides."""
    doc = _circle(24, 20.0)
    doc["fleet"]["sim"].update(stall=0.7, seed=2)
    fleet = fleet_from_mapping(doc)
    assert fleet.sim.command_timeout_s == pytest.approx(fleet.stale_after / fleet.rate_hz)
    report = run_local(fleet)
    assert report.collisions == 0 and report.min_separation > 0, report.summary()
    slow = dataclasses.replace(fleet, sim=dataclasses.replace(fleet.sim, command_timeout_s=0.5))
    assert run_local(slow).collisions > 0


def test_a_robot_whose_own_pose_is_older_than_the_window_stops_and_stays_silent():
    """Its pose source (or its own process) stalled: a pose older than stale_after periods is not acted on — a
    zero command, no broadcast (its neighbours then take it for the stopped robot it is); a fresh pose, and it
    drives and broadcasts again."""
    from deadlock_cbf.runtime.node import RobotNode
    from deadlock_cbf.runtime.sim import LocalBus
    from deadlock_cbf.runtime.wire import Pose

    doc = _circle(4, 10.0)
    doc["fleet"]["stale_after"] = 3
    fleet = fleet_from_mapping(doc)
    bus = LocalBus(fleet.names)
    node = RobotNode(fleet, "r0", bus.backend("r0"))
    x, y = (float(v) * 0.1 for v in fleet.scenario.starts[0])
    bus.deliver_poses([("r0", Pose(0.0, x, y, math.pi))])
    window = 3 / 20
    assert node.cycle(window - 1e-3) != (0.0, 0.0, 0.0) and len(bus.outbox) == 1
    assert node.cycle(window + 1e-3) == (0.0, 0.0, 0.0) and len(bus.outbox) == 1  # nothing more broadcast
    assert bus.commands["r0"] == (0.0, 0.0, 0.0) and node.report.stale_pose == 1
    bus.deliver_poses([("r0", Pose(1.0, x, y, math.pi))])
    assert node.cycle(1.01) != (0.0, 0.0, 0.0) and len(bus.outbox) == 2
