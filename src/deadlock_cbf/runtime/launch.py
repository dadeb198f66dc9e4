"""``deadlock-cbf fleet``: the simulated robots and one ``agent`` process per robot, started and stopped together.

The launcher starts ``fleet-sim`` (listening on the hub) and then every robot's ``agent`` process (connecting to
it), each a separate Python process exchanging only what the robots broadcast over Zenoh.  Before that it compiles
the controller's kernels once in its own process (:func:`.node.warm_up`; on a cold cache about a minute on 2 cores),
so that the robots' processes load them from numba's cache rather than each compile them at once.  It waits for the
simulator to finish (every live robot home, or the fleet's duration), then stops every process it started:
SIGTERM, and SIGKILL after a grace period.  Each process writes its report into the output folder and its rosbag2
into ``bags/`` (:mod:`.bags`); the launcher returns the reports together.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

from .fleet import Fleet

__all__ = ["free_port", "launch"]

GRACE_S = 5.0


def free_port() -> int:
    """A TCP port free on 127.0.0.1 now (for a loopback hub: ``tcp/127.0.0.1:<port>``)."""
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _cmd(*args: str) -> list[str]:
    return [sys.executable, "-m", "deadlock_cbf.cli", *args]


def _stop(procs: list[subprocess.Popen], grace_s: float = GRACE_S) -> None:
    for p in procs:
        if p.poll() is None:
            p.send_signal(signal.SIGTERM)
    deadline = time.monotonic() + grace_s
    for p in procs:
        try:
            p.wait(timeout=max(0.1, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait(timeout=grace_s)


def launch(fleet: Fleet, fleet_file: Path, out: Path, hub: str | None = None, timeout_s: float | None = None,
           quiet: bool = True) -> dict:
    """Run the whole fleet (module docstring); returns ``{"sim": ..., "agents": [...]}`` from the reports in
    ``out``.  ``hub`` overrides the fleet file's; ``timeout_s`` bounds the whole run (default duration + 60 s)."""
    from .._numba_cache import announce_compilation
    from .node import warm_up

    announce_compilation()  # one line on stderr, on a cold cache only
    warm_up(fleet)  # once here: N processes compiling at once on a small machine miss fleet-sim's wait
    out.mkdir(parents=True, exist_ok=True)
    shutil.copyfile(fleet_file, out / "fleet.yaml")  # what fleet-report reads
    hub_args = ["--hub", hub] if hub else []
    sink = subprocess.DEVNULL if quiet else None
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    wait = str(30 + 3 * len(fleet.names))  # seconds for every robot process to start and warm up
    sim = subprocess.Popen(_cmd("fleet-sim", "--fleet", str(fleet_file), "--out", str(out), "--wait", wait,
                                "--bag", str(out / "bags" / "fleet-sim"), *hub_args),
                           stdout=sink, stderr=sink, env=env)
    agents: list[subprocess.Popen] = []
    try:
        time.sleep(0.5)  # the hub listens before anyone connects (the agents retry anyway)
        for name in fleet.names:
            agents.append(subprocess.Popen(
                _cmd("agent", "--fleet", str(fleet_file), "--id", name, "--out", str(out),
                     "--bag", str(out / "bags" / name), *hub_args),
                stdout=sink, stderr=sink, env=env))
        limit = (fleet.duration_s + 60.0 + 3 * len(fleet.names)) if timeout_s is None else timeout_s
        try:
            sim.wait(timeout=limit)
        except subprocess.TimeoutExpired:
            pass
    finally:
        _stop([*agents, sim])
    reports = {"sim": _read(out / "fleet-sim.json"),
               "agents": [_read(out / f"agent-{n}.json") for n in fleet.names]}
    (out / "fleet.json").write_text(json.dumps(reports, indent=2) + "\n")
    return reports


def _read(path: Path) -> dict | None:
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError):
        return None
