"""`deadlock-cbf fleet` stops every process it started, also when it is itself terminated — SIGTERM inside its output
folder's block raises KeyboardInterrupt, and the launcher stops its processes on the way out (Linux: /proc)."""

from __future__ import annotations

import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

pytest.importorskip("zenoh")
pytest.importorskip("rosbags")
if not Path("/proc/self/cmdline").exists():
    pytest.skip("needs /proc to find the processes", allow_module_level=True)


def _running(marker: str) -> list[int]:
    """PIDs of live processes whose command line holds ``marker``."""
    pids = []
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                cmd = (d / "cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
                state = next(ln for ln in (d / "status").read_text().splitlines() if ln.startswith("State:"))
            except (OSError, StopIteration):
                continue
            if marker in cmd and "Z" not in state.split()[1]:
                pids.append(int(d.name))
    return pids


def test_a_terminated_launcher_stops_fleet_sim_and_every_agent(tmp_path):
    from deadlock_cbf.runtime.launch import free_port

    doc = yaml.safe_load((Path(__file__).parents[1] / "examples" / "fleet.yaml").read_text())
    doc["fleet"]["transport"]["hub"] = f"tcp/127.0.0.1:{free_port()}"
    doc["fleet"]["duration_s"] = 300
    path = tmp_path / "fleet.yaml"
    path.write_text(yaml.safe_dump(doc))
    launcher = subprocess.Popen([sys.executable, "-m", "deadlock_cbf.cli", "fleet", "--fleet", str(path), "--out",
                                 str(tmp_path / "run")], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 180  # the launcher compiles the kernels first on a cold cache
        while len(_running(str(path))) < 6 and time.monotonic() < deadline:  # it, fleet-sim, four agents
            time.sleep(0.2)
        assert len(_running(str(path))) >= 6
        time.sleep(1.0)
        launcher.send_signal(signal.SIGTERM)
        assert launcher.wait(timeout=30) != 0
        deadline = time.monotonic() + 15
        while _running(str(path)) and time.monotonic() < deadline:
            time.sleep(0.2)
        assert _running(str(path)) == []
    finally:
        if launcher.poll() is None:
            launcher.kill()
        for pid in _running(str(path)):
            subprocess.run(["kill", "-9", str(pid)], check=False)


def test_fleet_sim_waits_past_its_wait_for_a_robot_still_starting(tmp_path):
    """fleet-sim with ``--wait 2``: robot r0's process (its real backend) declares its starting token, stays 6 s in
    its warm-up — a cold cache — and then comes up; fleet-sim starts with r0 rather than without it at 2 s, and does
    not wait for r1–r3, which never started."""
    import json
    import socket

    from deadlock_cbf.runtime.fleet import fleet_from_mapping
    from deadlock_cbf.runtime.launch import free_port
    from deadlock_cbf.runtime.zenoh_backend import ZenohBackend, close_within

    port = free_port()
    doc = yaml.safe_load((Path(__file__).parents[1] / "examples" / "fleet.yaml").read_text())
    doc["fleet"]["transport"]["hub"] = f"tcp/127.0.0.1:{port}"
    doc["fleet"]["duration_s"] = 1
    path = tmp_path / "fleet.yaml"
    path.write_text(yaml.safe_dump(doc))
    sim = subprocess.Popen([sys.executable, "-m", "deadlock_cbf.cli", "fleet-sim", "--fleet", str(path), "--wait", "2",
                            "--out", str(tmp_path)], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    backend = None
    try:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:  # fleet-sim's session listens on the hub
            try:
                socket.create_connection(("127.0.0.1", port), timeout=0.2).close()
                break
            except OSError:
                time.sleep(0.1)
        t0 = time.monotonic()
        backend = ZenohBackend(fleet_from_mapping(doc), "r0")  # its starting token
        time.sleep(6.0)  # compiling
        assert sim.poll() is None, "fleet-sim ran without the robot still starting"
        backend.ready()
        assert sim.wait(timeout=60) == 0
        assert time.monotonic() - t0 < 30  # and it did not wait for the robots that never started
        report = json.loads((tmp_path / "fleet-sim.json").read_text())
        assert report["robots_started"] == ["r0"] and report["robots_still_starting"] == []
    finally:
        if sim.poll() is None:
            sim.kill()
            sim.wait(timeout=10)
        if backend is not None:
            close_within(backend.session)
