"""The robot-realistic campaign of the README: the same scenarios without and with a robot profile.

    python benchmarks/robots.py [--trials 5] [--out docs/evidence/robots.md]

Cases (method ``adaptive``, default formulation — each also with ``clf_mode: track`` — seeded trials: random
rotation + start jitter):

* ``obstacle-swap`` — the paper's robot run (4 unicycles, l = 0.5, metres × 10) — without a profile and with the
  built-in ``rosbot2-pro`` (v ≤ 1 m/s, |ω| ≤ 3.14 rad/s, 1 m/s², 4 rad/s²);
* ``circle-swap`` N = 6 as unicycles (body 1.5, l = 0.5, ×10 units) without / with ``rosbot2-pro``;
* ``paper-swap`` (single integrators) without / with a holonomic profile of the same speed and acceleration
  (1 m/s, 1 m/s², metres × 10);
* ``circle-swap`` N = 4 with one person walking a straight path through the middle at 0.8 length/s (a mover).

Reports, over the trials: runs where every agent arrived, runs with a collision, fallbacks, limit violations,
the largest |v| and |ω|, the median over agents of ω sign changes per second and of the zig-zag share, and the
median slowest time to goal.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
from pathlib import Path

import numpy as np

from deadlock_cbf import Controller, builtin, compute_metrics, preset, simulate
from deadlock_cbf.movers import Mover
from deadlock_cbf.robots import RobotProfile
from deadlock_cbf.sweep import make_executor

HOLONOMIC = RobotProfile("holonomic 1 m/s", v_max=1.0, a_max=1.0, source="ROSbot 2 PRO speed and acceleration")


def _case(name: str, seed: int):  # noqa: ANN202
    if name.startswith("obstacle-swap"):
        sc = builtin("obstacle-swap").perturbed(seed)
        return dataclasses.replace(sc, robot="rosbot2-pro" if "rosbot" in name else None)
    if name.startswith("unicycle circle"):
        base = builtin("circle-swap", 6).perturbed(seed)
        sc = dataclasses.replace(base, radii=np.full(6, 1.5), dynamics="unicycle", projection_distance=0.5,
                                 length_unit=0.1, steps=900)
        return dataclasses.replace(sc, robot="rosbot2-pro" if "rosbot" in name else None)
    if name.startswith("paper-swap"):
        sc = builtin("paper-swap").perturbed(seed)
        return dataclasses.replace(sc, robot=HOLONOMIC if "holonomic" in name else None, steps=700)
    base = builtin("circle-swap", 4).perturbed(seed)
    rng = np.random.default_rng(seed)
    walker = Mover(start=[-16.0, rng.uniform(-2, 2)], radius=1.0, velocity=[0.8, 0.0])
    return dataclasses.replace(base, movers=(walker,), steps=800)


CASES = ("obstacle-swap", "obstacle-swap + rosbot2-pro", "obstacle-swap + rosbot2-pro, clf_mode track",
         "unicycle circle N=6", "unicycle circle N=6 + rosbot2-pro",
         "unicycle circle N=6 + rosbot2-pro, clf_mode track",
         "paper-swap", "paper-swap, clf_mode track", "paper-swap + holonomic 1 m/s",
         "paper-swap + holonomic 1 m/s, clf_mode track", "circle N=4 + a walker",
         "circle N=4 + a walker, clf_mode track")


def run_one(job: tuple[str, int]) -> dict:
    name, seed = job
    params = preset("roundabout").replace(clf_mode="track" if "track" in name else "slack")
    m = compute_metrics(simulate(_case(name, seed), Controller("adaptive", params)))
    sm = m["smoothness"]
    ttg = [np.inf if t is None else t for t in m["time_to_goal"]]
    return {"case": name, "reached": m["all_reached"], "collisions": m["collisions"], "fallbacks": m["fallbacks"],
            "violations": sm["limit_violations"] or 0, "v": max(sm["v_max"]),
            "w": None if sm["omega_max"] is None else max(sm["omega_max"]),
            "wsign": None if sm["omega_sign_changes_per_s"] is None
            else float(np.median(sm["omega_sign_changes_per_s"])),
            "zz": float(np.median([z for z in sm["zigzag_share"] if z is not None] or [0.0])), "ttg": max(ttg)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trials", type=int, default=5)
    ap.add_argument("--out", default="docs/evidence/robots.md")
    ap.add_argument("--jobs", type=int, default=min(2, os.cpu_count() or 1))
    args = ap.parse_args()
    jobs = [(c, s) for c in CASES for s in range(1, args.trials + 1)]
    with make_executor("process", args.jobs) as pool:  # spawned, one numba/BLAS thread per worker
        rows = list(pool.map(run_one, jobs))
    lines = [f"Robot-realistic campaign: {args.trials} seeded trials per case, method adaptive, default formulation "
             "(lengths in the scenario's unit; the ×10 scenarios: 10 units = 1 m).", "",
             "| case | all home | runs with a collision | fallbacks | limit violations | max v | max \\|ω\\| [rad/s] "
             "| ω sign changes /s (median) | zig-zag share (median) | slowest time to goal [s] (median) |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for case in CASES:
        rs = [r for r in rows if r["case"] == case]
        w = [r["w"] for r in rs if r["w"] is not None]
        ws = [r["wsign"] for r in rs if r["wsign"] is not None]
        cells = [case, f"{sum(r['reached'] for r in rs)}/{len(rs)}", str(sum(r["collisions"] > 0 for r in rs)),
                 str(sum(r["fallbacks"] for r in rs)), str(sum(r["violations"] for r in rs)),
                 f"{max(r['v'] for r in rs):.2f}", f"{max(w):.2f}" if w else "–",
                 f"{np.median(ws):.2f}" if ws else "–", f"{np.median([r['zz'] for r in rs]):.3f}",
                 f"{np.median([r['ttg'] for r in rs]):.2f}"]
        lines.append("| " + " | ".join(cells) + " |")
    Path(args.out).write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
