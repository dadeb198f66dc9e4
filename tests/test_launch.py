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
        deadline = time.monotonic() + 60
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
