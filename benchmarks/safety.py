"""The safety campaign of the README's Reliability section: random crossing scenarios, both presets.

    python benchmarks/safety.py [--runs 300] [--out docs/evidence/safety.md]

Seed s gives ``random_crossing`` with 2–7 agents of radii 0.5–2, in 3D when s % 3 == 0, unicycles when s is even
(2D), a central obstacle when s % 4 == 1, and a sensing radius (r_max + 4, with the speed bound it needs) when
s % 5 == 0; method ``clf-cbf``, ``deadlock-resolution``, ``adaptive`` by s % 3; 160 steps; both presets.
"""

from __future__ import annotations

import argparse

import numpy as np
from _report import write_report  # benchmarks/_report.py, beside this script

from deadlock_cbf import METHODS, Controller, compute_metrics, preset, simulate
from deadlock_cbf.builtins import random_crossing


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=300)
    ap.add_argument("--out", default="docs/evidence/safety.md")
    args = ap.parse_args()
    stats = {p: [0, 0, 0.0, 0] for p in ("roundabout", "paper")}  # runs, with collision, deepest, NaN
    for seed in range(args.runs):
        rng = np.random.default_rng(seed)
        d = 3 if seed % 3 == 0 else 2
        sc = random_crossing(rng, int(rng.integers(2, 8)), d, seed % 2 == 0, seed % 4 == 1)
        for name in stats:
            p = preset(name).replace(psi_width=30.0) if name == "paper" else preset(name)
            if seed % 5 == 0:
                r_max = float(sc.control_radii.max())
                p = p.replace(sensing_radius=r_max + 4.0, u_max=0.99 * 4.0 / (2 * np.sqrt(d) * sc.dt))
            traj = simulate(sc, Controller(METHODS[seed % 3], p))
            m = compute_metrics(traj)
            s = stats[name]
            s[0] += 1
            s[1] += m["collisions"] > 0
            s[2] = max(s[2], -min(0.0, m["min_separation"]))
            s[3] += not np.all(np.isfinite(traj.x))
    lines = ["| preset | runs | runs with a collision | deepest overlap | runs with NaN |", "|---|---|---|---|---|"]
    lines += [f"| {p} | {s[0]} | {s[1]} | {s[2]:.3g} | {s[3]} |" for p, s in stats.items()]
    write_report(args.out, lines)


if __name__ == "__main__":
    main()
