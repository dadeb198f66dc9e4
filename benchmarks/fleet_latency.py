"""End-to-end latency and the largest fleet that holds its rate: `deadlock-cbf fleet` on this machine.

    python benchmarks/fleet_latency.py [--sizes 4 8 12 16 24] [--seconds 20] [--out docs/evidence/fleet.md]

Each size is a circle swap of N unicycles (ROSbot 2 PRO profile, 20 Hz control, fleet-sim at 100 Hz), every robot
its own `agent` process over Zenoh on 127.0.0.1.  Per size: the latency from a pose's stamp (fleet-sim's wall
clock when it published it) to the command computed from it being sent — median and 99th percentile over every
cycle of every robot —, the controller's own time per cycle, late cycles of the agents and of fleet-sim, and
whether the fleet *holds 20 Hz*: at most 1 % late cycles in every process.  Collisions and arrivals are reported
beside them.
"""

from __future__ import annotations

import argparse
import math
import tempfile
from pathlib import Path

import numpy as np
import yaml
from _report import write_report  # benchmarks/_report.py, beside this script

from deadlock_cbf import compute_metrics, simulate
from deadlock_cbf.runtime.fleet import load_fleet
from deadlock_cbf.runtime.launch import free_port, launch
from deadlock_cbf.runtime.node import controller_of


def fleet_doc(n: int, seconds: float, port: int) -> dict:
    radius, r = 1.5, max(10.0, 1.6 * n)  # decimetres; the circle grows with N
    angles = 2 * math.pi * np.arange(n) / n
    agents = [{"name": f"r{i}", "start": [float(r * math.cos(a)), float(r * math.sin(a))],
               "goal": [float(-r * math.cos(a)), float(-r * math.sin(a))], "radius": radius}
              for i, a in enumerate(angles)]
    return {"name": f"circle-{n}", "dynamics": "unicycle", "projection_distance": 0.5, "length_unit": 0.1,
            "robot": "rosbot2-pro", "params": {"clf_mode": "track", "margin": 0.5}, "agents": agents,
            "fleet": {"method": "adaptive", "rate_hz": 20, "duration_s": seconds,
                      "transport": {"hub": f"tcp/127.0.0.1:{port}"}, "sim": {"rate_hz": 100}}}



def run_size(n: int, seconds: float) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "fleet.yaml"
        path.write_text(yaml.safe_dump(fleet_doc(n, seconds, free_port())))
        fleet = load_fleet(path)
        res = launch(fleet, path, Path(tmp) / "run")
    ref = simulate(fleet.scenario, controller_of(fleet), steps=int(seconds * fleet.rate_hz), stop_when_settled=True)
    ttg = [t for t in compute_metrics(ref)["time_to_goal"] if t is not None and math.isfinite(t)]
    sim, agents = res["sim"] or {}, [a for a in res["agents"] if a]
    late = [a["late_cycles"] / max(a["cycles"], 1) for a in agents]
    return {"n": n, "agents_reporting": len(agents),
            "latency_median_ms": float(np.median([a["latency_ms_median"] for a in agents])) if agents else math.nan,
            "latency_p99_ms": float(max(a["latency_ms_p99"] for a in agents)) if agents else math.nan,
            "compute_median_ms": float(np.median([a["compute_ms_median"] for a in agents])) if agents else math.nan,
            "agent_late_max": max(late) if late else math.nan,
            "sim_late": sim.get("late_cycles", 0) / max(1.0, sim.get("t_s", 0.0) * 100.0),
            "collisions": sim.get("collisions"), "home": len(sim.get("reached_s", {})),
            "slowest": max(sim.get("reached_s", {}).values(), default=math.nan),
            "sim_home": len(ttg), "sim_slowest": max(ttg, default=math.nan),
            "holds": bool(agents) and len(agents) == n and max(late) <= 0.01
            and sim.get("late_cycles", 0) <= 0.01 * sim.get("t_s", 0.0) * 100.0}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[4, 8, 12, 16, 24])
    ap.add_argument("--seconds", type=float, default=40.0)
    ap.add_argument("--out", default="docs/evidence/fleet.md")
    args = ap.parse_args()
    rows = []
    for n in args.sizes:
        rows.append(run_size(n, args.seconds))
        print(rows[-1], flush=True)
    lines = [f"Loopback fleets on this machine: N unicycles (ROSbot 2 PRO), 20 Hz control, fleet-sim at 100 Hz, "
             f"one agent process each, {args.seconds:g} s per size.", "",
             "| N | latency median [ms] | latency p99 [ms] | controller median [ms] | worst agent late | fleet-sim "
             "late | holds 20 Hz | home (slowest [s]) | collisions | simulator: home (slowest [s]) |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['n']} | {r['latency_median_ms']:.2f} | {r['latency_p99_ms']:.2f} | "
                     f"{r['compute_median_ms']:.2f} | {100 * r['agent_late_max']:.1f} % | "
                     f"{100 * r['sim_late']:.1f} % | "
                     f"{'yes' if r['holds'] else 'no'} | {r['home']}/{r['n']} ({r['slowest']:.1f}) | "
                     f"{r['collisions']} | {r['sim_home']}/{r['n']} ({r['sim_slowest']:.1f}) |")
    write_report(args.out, lines)


if __name__ == "__main__":
    main()
