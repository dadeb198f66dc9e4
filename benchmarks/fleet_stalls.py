"""Starved robot processes: fleets whose processes skip control cycles, with the watchdog the dropout policy needs
and with the one fleet-sim had before.

    python benchmarks/fleet_stalls.py [--sizes 12 24] [--stalls 0 0.3 0.5 0.7] [--seeds 10]
                                      [--out docs/evidence/fleet_stalls.md]

Each run is the circle swap of benchmarks/fleet_latency.py (N ROSbots, 20 Hz, 40 s) in one process, in lockstep
(`runtime.sim.run_local`, deterministic), every robot's process skipping each control cycle with probability
`sim.stall` (its robot holding its last command).  Per size, stall and watchdog (`sim.command_timeout_s`: the
default `stale_after / rate_hz` = 0.25 s, and 0.5 s — fleet-sim's before this version, which a fleet file now
refuses): seeded runs with an overlapping pair of bodies, the smallest body gap (median and smallest over the
runs), the smallest controlled-disc gap (what the barriers keep ≥ 0 when every cycle runs), robots home.
"""

from __future__ import annotations

import argparse
import dataclasses

import numpy as np
from _report import write_report  # benchmarks/_report.py, beside this script
from fleet_latency import fleet_doc

from deadlock_cbf.runtime.fleet import fleet_from_mapping
from deadlock_cbf.runtime.sim import run_local

WATCHDOGS = {"stale_after / rate_hz (0.25 s)": None, "0.5 s (before)": 0.5}


def run(n: int, stall: float, seed: int, timeout: float | None) -> dict:
    doc = fleet_doc(n, 40.0, 7450)
    doc["fleet"]["sim"].update(stall=stall, seed=seed)
    fleet = fleet_from_mapping(doc)
    if timeout is not None:  # past the fleet file's check, on purpose
        fleet = dataclasses.replace(fleet, sim=dataclasses.replace(fleet.sim, command_timeout_s=timeout))
    r = run_local(fleet)
    return {"collided": r.collisions > 0, "gap": r.min_separation, "control_gap": r.min_control_separation,
            "home": len(r.reached_s)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[12, 24])
    ap.add_argument("--stalls", type=float, nargs="+", default=[0.0, 0.3, 0.5, 0.7])
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--out", default="docs/evidence/fleet_stalls.md")
    args = ap.parse_args()
    lines = [f"Circle swaps of N ROSbots (20 Hz, 40 s, in lockstep in one process), every process skipping each "
             f"control cycle with probability *stall*; {args.seeds} seeds per row; gaps in metres.", "",
             "| N | stall | watchdog | runs with a collision | body gap median (smallest) | controlled-disc gap "
             "median (smallest) | robots home (median) |", "|---|---|---|---|---|---|---|"]
    for n in args.sizes:
        for stall in args.stalls:
            for label, timeout in WATCHDOGS.items():
                rs = [run(n, stall, s, timeout) for s in range(args.seeds)]
                gap, cg = np.array([r["gap"] for r in rs]), np.array([r["control_gap"] for r in rs])
                lines.append(f"| {n} | {stall:g} | {label} | {sum(r['collided'] for r in rs)}/{len(rs)} | "
                             f"{np.median(gap):.3f} ({gap.min():.3f}) | {np.median(cg):.3f} ({cg.min():.3f}) | "
                             f"{np.median([r['home'] for r in rs]):g}/{n} |")
                print(lines[-1], flush=True)
    write_report(args.out, lines)


if __name__ == "__main__":
    main()
