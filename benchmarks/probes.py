"""Probes of giving way that the evidence suite does not hold: agents parked at their goals in another's way.

    python benchmarks/probes.py [--seeds 4] [--out docs/evidence/probes.md]

* ``parked row m``: m agents parked at their goals in a row across the way (centres 2.1 apart, radius 1, so no gap
  fits), one agent crossing from x = −8 to x = +8 (starts and goals jittered by the seed);
* ``parked in a gap``: the `gap` class's wall, one agent parked at its goal inside the one-agent gap, another
  crossing from x = −8 or −12;
* ``doorway 5``: the built-in doorway with 5 agents (seeds 1…k: a rotated, jittered instance each), 3 000 steps;
* ``bend, queues inverted``: the `bent-corridor` class (N = 8, seeds 1…k) with each queue's goals reversed — the
  back of each queue goes farthest, past the agents parked ahead of it in a corridor two agents wide (the parked
  agents must step aside).

Each probe runs the default formulation's two resolution methods and plain ``clf-cbf``; it reports the instances
with every agent home, collisions, and how far the parked agents moved from their goals.
"""

from __future__ import annotations

import argparse
import dataclasses

import numpy as np
from _report import write_report  # benchmarks/_report.py, beside this script

from deadlock_cbf import Controller, builtin, compute_metrics
from deadlock_cbf.classes import gap
from deadlock_cbf.params import Params
from deadlock_cbf.scenarios import Scenario
from deadlock_cbf.simulator import simulate_many

METHODS = ("adaptive", "deadlock-resolution", "clf-cbf")


def parked_row(m: int, seed: int) -> Scenario:
    rng = np.random.default_rng(seed)
    ys = (np.arange(m) - (m - 1) / 2) * 2.1
    parked = np.stack([np.zeros(m), ys], axis=1) + rng.normal(0.0, 0.02, (m, 2))
    mover, goal = np.array([[-8.0, rng.uniform(-1, 1)]]), np.array([[8.0, rng.uniform(-1, 1)]])
    return Scenario(name=f"parked-row-{m}", starts=np.concatenate([mover, parked]),
                    goals=np.concatenate([goal, parked]), radii=np.ones(m + 1), steps=2000)


def parked_in_gap(seed: int) -> Scenario:
    rng = np.random.default_rng(seed)
    base = gap(2, seed=None)
    start = [-8.0 - 4.0 * (seed % 2), rng.uniform(-0.5, 0.5)]
    return dataclasses.replace(base, starts=np.array([[0.0, 0.0], start]), goals=np.array([[0.0, 0.0], [10.0, 0.0]]),
                               radii=np.ones(2), steps=3000)


def inverted_bend(seed: int) -> Scenario:
    base = builtin("bent-corridor", 8, seed)
    goals = np.concatenate([base.goals[:4][::-1], base.goals[4:][::-1]])  # the back of each queue goes farthest
    return dataclasses.replace(base, goals=goals)


def run(name: str, scenarios: list[Scenario], parked: slice) -> list[str]:
    lines = []
    for method in METHODS:
        ctl = Controller(method, Params().replace(**scenarios[0].params))
        trajs = simulate_many(scenarios, ctl, stop_when_settled=True)
        home = sum(compute_metrics(t)["all_reached"] for t in trajs)
        coll = sum(compute_metrics(t)["collisions"] for t in trajs)
        moved = max((float(np.max(np.linalg.norm(t.x[:, parked] - t.scenario.goals[None, parked], axis=2)))
                     for t in trajs), default=0.0) if parked.stop else float("nan")
        lines.append(f"| {name} | {method} | {home}/{len(trajs)} | {coll} | "
                     f"{'–' if np.isnan(moved) else format(moved, '.2f')} |")
    return lines


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=4)
    ap.add_argument("--out", default="docs/evidence/probes.md")
    args = ap.parse_args()
    seeds = range(args.seeds)
    lines = [__doc__.split("\n\n")[0].strip(), "",
             "| probe | method | every agent home | collisions | parked agents' largest distance from their goals |",
             "|---|---|---|---|---|"]
    for m in (5, 9):
        lines += run(f"parked row {m}", [parked_row(m, s) for s in seeds], slice(1, m + 1))
    lines += run("parked in a gap", [parked_in_gap(s) for s in seeds], slice(0, 1))
    lines += run("doorway 5", [dataclasses.replace(builtin("doorway", 5, s + 1), steps=3000) for s in seeds],
                 slice(0, 0))
    lines += run("bend, queues inverted", [inverted_bend(s + 1) for s in seeds], slice(0, 0))
    write_report(args.out, lines)


if __name__ == "__main__":
    main()
