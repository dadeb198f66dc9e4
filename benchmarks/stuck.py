"""What the runs not home look like: each agent that is not home at the end of a seeded run, and whether it gets home
alone from where it stands (same map, same method) — a single-agent trap (a routing or controller defect) or a
many-agent one.

    python benchmarks/stuck.py obstacle-field 20 adaptive:232 deadlock-resolution:217 [--preset roundabout]
                               [--dynamics unicycle] [--scale 0.1] [--steps 6000]
    python benchmarks/stuck.py --results out/screen/results.csv [--only "obstacle field"]

The second form goes through every run of a sweep's ``results.csv`` that did not bring every agent home (runs of a
seeded built-in class with no parameter overrides, at any scale and dynamics; others are named and left out), with
the sweep's step budget.

Per run and agent not home: its distance to its goal [radii], how far it moved over the last 30 s [radii] (a limit
cycle moves, a jam does not), the gap from its surface to the nearest obstacle and to the nearest agent [radii],
that agent's distance to its own goal, the agents within one radius, its rotation angle θ [rad] and its distance to
its goal after a run alone from where it stood (``home alone`` when within the goal tolerance; a unicycle from its
pose). Radii are the controller's (a unicycle's body radius plus its projection distance).
"""

from __future__ import annotations

import argparse
import ast
import csv
import dataclasses
from pathlib import Path

import numpy as np

from deadlock_cbf import Controller, simulate
from deadlock_cbf.runner import resolve_params
from deadlock_cbf.scenarios import Scenario
from deadlock_cbf.sweep.tasks import build_scenario

RECENT_S = 30.0  #: the window [s] over which "moved" is measured


def _clear(x: np.ndarray, r: float, sc: Scenario) -> np.ndarray:
    """x (d,) moved out of the obstacles it touches by a rounding error (an overlap below 1e-6 r: the barrier keeps
    h ≥ 0 up to roundoff, and a scenario refuses any overlap at its start)."""
    for c, rc in zip(sc.obstacles_x, sc.obstacles_r):
        away = x - c
        dist = float(np.linalg.norm(away))
        if 0.0 < dist < rc + r and rc + r - dist < 1e-6 * r:
            x = c + away * ((rc + r) * (1.0 + 1e-12) / dist)
    return x


def stuck(name: str, agents: int | None, method: str, seed: int, preset: str, steps: int | None = None,
          dynamics: str | None = None, scale: float = 1.0) -> list[str]:
    """One line per agent not home at the end of the seeded run of the class ``name`` (``steps``: its budget,
    default the class's), as a sweep builds it with ``dynamics`` and ``scale``."""
    entry = {"builtin": name, "agents": agents, "scale": scale, **({"dynamics": dynamics} if dynamics else {})}
    sc = build_scenario(entry, seed)
    params, _ = resolve_params(sc, preset, {})
    traj = simulate(sc, Controller(method, params), steps=steps)
    x, goals, radii = np.asarray(traj.x), sc.goals, sc.control_radii
    dist = np.linalg.norm(x[-1] - goals, axis=1)
    recent = max(1, int(round(RECENT_S / sc.dt)))
    lines = [f"{method} {seed}: {int((dist > sc.tolerance).sum())} of {sc.n_agents} not home"]
    for i in np.flatnonzero(dist > sc.tolerance):
        r = radii[i]
        moved = np.linalg.norm(x[-recent:, i] - x[-1, i], axis=1).max()
        gaps = np.linalg.norm(x[-1] - x[-1, i], axis=1) - radii - r
        gaps[i] = np.inf
        j = int(np.argmin(gaps))
        wall = (np.linalg.norm(sc.obstacles_x - x[-1, i], axis=1) - sc.obstacles_r - r).min() \
            if len(sc.obstacles_r) else np.inf
        if traj.pose is None:
            start, heading = _clear(x[-1, i], r, sc), None
        else:  # a unicycle restarts from its body pose
            start, heading = _clear(traj.pose[-1, i, :2], sc.radii[i], sc), traj.pose[-1, i, 2:3]
        alone = dataclasses.replace(sc, name="alone", starts=start[None], goals=goals[i][None], radii=sc.radii[i:i + 1],
                                    headings=heading, steps=1200, movers=(),
                                    goal_tolerance=sc.tolerance)  # the run's own (¼ of its smallest radius by default)
        end = np.linalg.norm(simulate(alone, Controller(method, params), stop_when_settled=True).x[-1, 0] - goals[i])
        theta = "-" if traj.theta is None else f"{traj.theta[-1, i]:+.2f}"
        lines.append(f"  agent {i}: {dist[i] / r:.2f} from goal, moved {moved / r:.2f} in {RECENT_S:g} s, obstacle "
                     f"{wall / r:.2f}, agent {j} at {gaps[j] / r:.2f} ({dist[j] / radii[j]:.2f} from its goal), "
                     f"within 1 r: {np.flatnonzero(gaps < r).tolist()}, θ {theta}, alone: "
                     + ("home" if end <= sc.tolerance else f"{end / r:.2f} from goal"))
    return lines


def from_results(path: Path, only: str | None) -> list[str]:
    """Every run of a sweep's results.csv not home (label containing ``only``), as :func:`stuck` reports it."""
    lines = []
    with path.open(newline="") as fh:
        for row in csv.DictReader(fh):
            if row["reached"] == "True" or (only and only not in row["label"]):
                continue
            spec, overrides = ast.literal_eval(row["scenario"]), ast.literal_eval(row["params"] or "{}")
            if set(spec) - {"builtin", "agents", "dynamics", "scale"} or overrides or row["seed"] in ("", "None"):
                lines.append(f"{row['label']} {row['method']} {row['seed']}: left out (not a seeded class with "
                             f"defaults: {spec}, {overrides})")
                continue
            lines.append(f"== {row['label']}")
            lines += stuck(spec["builtin"], int(spec.get("agents", 0)) or None, row["method"], int(row["seed"]),
                           row["preset"], int(row["budget"]), spec.get("dynamics"), float(spec.get("scale", 1.0)))
    return lines


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("scenario", nargs="?", help="a seeded built-in class, e.g. obstacle-field")
    ap.add_argument("agents", nargs="?", type=int)
    ap.add_argument("runs", nargs="*", help="METHOD:SEED, e.g. adaptive:232")
    ap.add_argument("--preset", default="roundabout")
    ap.add_argument("--dynamics", choices=["single_integrator", "unicycle"], help="re-time the class's agents")
    ap.add_argument("--scale", type=float, default=1.0, help="every length × this (positive)")
    ap.add_argument("--steps", type=int, help="the step budget of each run (default: the class's)")
    ap.add_argument("--results", type=Path, help="a sweep's results.csv: every run in it not home")
    ap.add_argument("--only", help="with --results: the runs whose label contains this text")
    args = ap.parse_args()
    if not 0 < args.scale < np.inf:
        ap.error(f"--scale must be a finite number > 0. Got {args.scale!r}")
    if args.steps is not None and args.steps < 1:
        ap.error(f"--steps must be a whole number ≥ 1 (the step budget). Got {args.steps}")
    if args.results is not None:
        if args.scenario is not None or args.steps is not None:
            ap.error("give either --results (its runs keep the sweep's budget) or SCENARIO AGENTS METHOD:SEED … "
                     "[--steps N], not both")
        if not args.results.is_file():
            ap.error(f"--results {str(args.results)!r} is not a file (a sweep folder's results.csv)")
        print("\n".join(from_results(args.results, args.only)), flush=True)
        return
    if args.scenario is None or args.agents is None or not args.runs:
        ap.error("give SCENARIO AGENTS METHOD:SEED … (e.g. obstacle-field 20 adaptive:232) or --results FILE")
    for run in args.runs:
        method, _, seed = run.rpartition(":")
        if not method or not seed.isdigit():
            ap.error(f"a run is METHOD:SEED (e.g. adaptive:232). Got {run!r}")
        print("\n".join(stuck(args.scenario, args.agents, method, int(seed), args.preset, steps=args.steps,
                               dynamics=args.dynamics, scale=args.scale)), flush=True)


if __name__ == "__main__":
    main()
