"""The fault campaign of the README's Reliability section: seeded circle swaps under each fault, both presets.

    python benchmarks/faults.py [--trials 20] [--agents 8] [--out docs/evidence/faults.md]

Each trial is ``circle-swap`` with N agents and ``--seed`` (random rotation + start jitter), method ``adaptive``,
800 steps (stopping early once everyone is home); the faults are those of :mod:`deadlock_cbf.faults`, with the
sensing-noise bound and the non-cooperative speed stated in the table.  Reports runs, runs with a collision, the
deepest overlap, fallbacks and runs where every agent arrived.
"""

from __future__ import annotations

import argparse
import os

import numpy as np
from _report import write_report  # benchmarks/_report.py, beside this script

from deadlock_cbf import Controller, builtin, compute_metrics, preset, simulate
from deadlock_cbf.faults import Faults
from deadlock_cbf.sweep import make_executor

FAULTS = {
    "none": {},
    "sensing noise ≤ 1 % r": {"sensing_noise": 0.02},
    "sensing noise ≤ 5 % r": {"sensing_noise": 0.1},
    "broadcast delay 5 steps": {"delay": 5},
    "broadcast loss 30 %": {"loss": 0.3},
    "one robot dies at step 100": {"dropout": {2: 100}},
    "one non-cooperative robot, straight at 1 length/s": {"noncooperative": {3: "straight"}},
    "one runaway robot at 1 length/s": {"noncooperative": {3: "runaway"}},
    "noise 1 % r + one non-cooperative robot": {"sensing_noise": 0.02, "noncooperative": {3: "straight"}},
}


def run_one(job: tuple[str, str, int, int]) -> dict:
    fault, preset_name, n, seed = job
    p = preset(preset_name)
    if preset_name == "paper":
        p = p.replace(psi_width=30.0)
    spec = {**FAULTS[fault], "seed": seed}
    p = p.replace(margin=2.0 * spec.get("sensing_noise", 0.0))  # the margin the stated noise bound needs
    traj = simulate(builtin("circle-swap", n).perturbed(seed), Controller("adaptive", p), steps=800,
                    stop_when_settled=True, faults=Faults.from_mapping(spec))
    m = compute_metrics(traj)
    return {"fault": fault, "preset": preset_name, "seed": seed, "collisions": m["collisions"],
            "min_separation": m["min_separation"], "fallbacks": m["fallbacks"], "reached": m["all_reached"]}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trials", type=int, default=20)
    ap.add_argument("--agents", type=int, default=8)
    ap.add_argument("--out", default="docs/evidence/faults.md")
    ap.add_argument("--jobs", type=int, default=min(2, os.cpu_count() or 1))
    args = ap.parse_args()
    jobs = [(f, p, args.agents, s) for f in FAULTS for p in ("roundabout", "paper") for s in range(1, args.trials + 1)]
    with make_executor("process", args.jobs) as pool:  # spawned, one numba/BLAS thread per worker
        rows = list(pool.map(run_one, jobs, chunksize=4))
    lines = [f"Fault campaign: circle-swap N = {args.agents}, {args.trials} seeded trials per cell, method adaptive, "
             "800 steps (radius 2; lengths in the scenario's unit).", "",
             "| fault | preset | runs | runs with a collision | deepest overlap | fallbacks | all home |",
             "|---|---|---|---|---|---|---|"]
    for f in FAULTS:
        for p in ("roundabout", "paper"):
            cell = [r for r in rows if r["fault"] == f and r["preset"] == p]
            worst = min(r["min_separation"] for r in cell)
            lines.append(f"| {f} | {p} | {len(cell)} | {sum(r['collisions'] > 0 for r in cell)} | "
                         f"{max(0.0, -worst):.3g} | {sum(r['fallbacks'] for r in cell)} | "
                         f"{sum(r['reached'] for r in cell)} |")
    write_report(args.out, lines)


if __name__ == "__main__":
    np.seterr(all="ignore")
    main()
