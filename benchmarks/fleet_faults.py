"""Faults on a loopback fleet: examples/fleet.yaml (four ROSbots around a post), one process per robot over Zenoh.

    python benchmarks/fleet_faults.py [--trials 3] [--out docs/evidence/fleet_faults.md]

Per fault (none, 20 % loss, 100 ms delay — both on the poses fleet-sim publishes and on the broadcasts each robot
receives —, 1 cm pose noise, one robot killed at 5 s, every robot's process skipping half its control cycles) and
seeded trial: collisions, the smallest gap between
robot bodies and between controlled discs, robots home and the slowest arrival, late cycles; the same scenario in
the simulator (`simulate`) beside it.
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import numpy as np
import yaml
from _report import write_report  # benchmarks/_report.py, beside this script

from deadlock_cbf import compute_metrics, simulate
from deadlock_cbf.runtime.fleet import fleet_from_mapping
from deadlock_cbf.runtime.launch import free_port, launch
from deadlock_cbf.runtime.node import controller_of

FAULTS = {"none": {}, "message loss 20 %": {"loss": 0.2}, "message delay 100 ms": {"delay_s": 0.1},
          "pose noise 1 cm": {"pose_noise": 0.01}, "one robot killed at 5 s": {"die": {"r1": 5.0}},
          "every process skips half its cycles": {"stall": 0.5}}
EXAMPLE = Path(__file__).parents[1] / "examples" / "fleet.yaml"



def run(fault: str, seed: int) -> dict:
    doc = yaml.safe_load(EXAMPLE.read_text())
    doc["fleet"]["transport"]["hub"] = f"tcp/127.0.0.1:{free_port()}"
    doc["fleet"]["sim"].update(FAULTS[fault], seed=seed)
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "fleet.yaml"
        path.write_text(yaml.safe_dump(doc))
        res = launch(fleet_from_mapping(doc, str(path)), path, Path(tmp) / "run")
    sim, agents = res["sim"] or {}, [a for a in res["agents"] if a]
    return {"collisions": sim.get("collisions"), "gap": sim.get("min_separation_m"),
            "control_gap": sim.get("min_control_separation_m"), "home": len(sim.get("reached_s", {})),
            "live": 4 - len(sim.get("dead", [])), "slowest": max(sim.get("reached_s", {0: np.nan}).values()),
            "late": max((a["late_cycles"] for a in agents), default=0)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trials", type=int, default=3)
    ap.add_argument("--out", default="docs/evidence/fleet_faults.md")
    args = ap.parse_args()
    fleet = fleet_from_mapping(yaml.safe_load(EXAMPLE.read_text()))
    m = compute_metrics(simulate(fleet.scenario, controller_of(fleet), steps=int(fleet.duration_s * fleet.rate_hz),
                                 stop_when_settled=True))
    lines = [f"Loopback fleet `examples/fleet.yaml`, {args.trials} seeded trials per fault; lengths in metres. "
             f"The simulator on the same scenario: all home {m['all_reached']}, slowest "
             f"{max(m['time_to_goal']):.2f} s, smallest controlled-disc gap to a robot or the post "
             f"{m['min_separation'] * 0.1:.3f} m (the gaps below: between robots).", "",
             "| fault | runs | runs with a collision | smallest body gap [m] | smallest controlled-disc gap [m] | "
             "live robots home | slowest arrival [s] (median) | most late cycles of an agent |",
             "|---|---|---|---|---|---|---|---|"]
    for fault in FAULTS:
        rows = [run(fault, seed) for seed in range(1, args.trials + 1)]
        print(fault, rows, flush=True)
        lines.append(f"| {fault} | {len(rows)} | {sum(bool(r['collisions']) for r in rows)} | "
                     f"{min(r['gap'] for r in rows):.3f} | {min(r['control_gap'] for r in rows):.3f} | "
                     f"{sum(r['home'] for r in rows)}/{sum(r['live'] for r in rows)} | "
                     f"{float(np.median([r['slowest'] for r in rows])):.2f} | {max(r['late'] for r in rows)} |")
    write_report(args.out, lines)


if __name__ == "__main__":
    main()
