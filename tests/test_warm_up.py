"""A robot's warm-up covers every kernel its cycles call: after :func:`deadlock_cbf.runtime.node.warm_up` a fleet
run neither compiles nor loads another one.  A kernel first compiled mid-run is a control cycle late by seconds —
several robots at once when their detours start together, on a machine their processes share; their neighbours
then take them for stopped.  Run in a fresh process (this one has compiled everything already), with the suite's
numba cache, so that it loads rather than compiles: a dispatcher gains a signature when it loads one too."""

from __future__ import annotations

import json
import math
import subprocess
import sys

import yaml

SCRIPT = """
import importlib, json, pkgutil, sys
import deadlock_cbf
from numba.core.registry import CPUDispatcher
from deadlock_cbf.runtime.fleet import load_fleet
from deadlock_cbf.runtime.node import warm_up
from deadlock_cbf.runtime.sim import run_local
for m in pkgutil.walk_packages(deadlock_cbf.__path__, "deadlock_cbf."):
    try:
        importlib.import_module(m.name)
    except ImportError:  # an optional extra not installed
        pass
def signatures():
    return {f"{n}.{k}": len(v.signatures) for n, mod in list(sys.modules.items()) if n.startswith("deadlock_cbf")
            for k, v in vars(mod).items() if isinstance(v, CPUDispatcher)}
fleet = load_fleet(sys.argv[1])
warm_up(fleet)
before = signatures()
report = run_local(fleet)
after = signatures()
print(json.dumps({"new": sorted(k for k in after if after[k] != before.get(k, 0)), "kernels": len(after),
                  "collisions": report.collisions}))
"""


def _circle(n: int, seconds: float) -> dict:
    """n ROSbots swapping across a circle of radius 1.6 n dm in the open: with no map the route's query is never
    called, until agents that wait in the middle plan detours round those at rest beside them."""
    r = 1.6 * n
    angles = [2 * math.pi * k / n for k in range(n)]
    return {"name": f"circle-{n}", "dynamics": "unicycle", "projection_distance": 0.5, "length_unit": 0.1,
            "robot": "rosbot2-pro", "params": {"clf_mode": "track", "margin": 0.5},
            "agents": [{"name": f"r{k}", "start": [r * math.cos(a), r * math.sin(a)],
                        "goal": [-r * math.cos(a), -r * math.sin(a)], "radius": 1.5} for k, a in enumerate(angles)],
            "fleet": {"method": "adaptive", "rate_hz": 20, "duration_s": seconds, "sim": {"rate_hz": 100}}}


def test_after_the_warm_up_a_fleet_run_compiles_no_kernel(tmp_path):
    path = tmp_path / "fleet.yaml"
    path.write_text(yaml.safe_dump(_circle(12, 20.0)))
    done = subprocess.run([sys.executable, "-c", SCRIPT, str(path)], capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-2000:]
    res = json.loads(done.stdout.strip().splitlines()[-1])
    assert res["kernels"] > 20  # the package's dispatchers were found
    assert res["new"] == [], f"compiled or loaded mid-run, after the warm-up: {res['new']}"
    assert res["collisions"] == 0
