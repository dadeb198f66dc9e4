"""Sweep engine scaling on this machine: tasks per minute for 1 and 2 workers and the overhead per task.

    python benchmarks/sweep_scaling.py [--out docs/evidence/sweep_scaling.md] [--repeats 3]

Workload: circle swaps N = 4…6, the three methods, 8 seeded trials, 1 500 steps each (72 tasks, not stopped early),
run fresh into a new folder per measurement (the kernels already compiled).  Overhead per task: the same sweep with
1-step tasks, whose wall time is all engine (expansion, result files, scheduling).  Medians over ``--repeats``.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

from deadlock_cbf.sweep import make_executor, parse_sweep, run_sweep


def spec(steps: int) -> dict:
    return {"name": "scaling", "runs": [{"scenarios": [{"builtin": "circle-swap", "agents": [4, 5, 6]}],
                                         "methods": ["adaptive", "deadlock-resolution", "clf-cbf"], "trials": 8,
                                         "stop_when_settled": False,
                                         "steps": steps}]}


def timed(kind: str, jobs: int, steps: int) -> tuple[float, int]:
    sweep = parse_sweep(spec(steps))
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        if kind == "inline":
            run_sweep(sweep, Path(tmp) / "s", progress=False)
        else:
            with make_executor(kind, jobs) as pool:
                run_sweep(sweep, Path(tmp) / "s", pool, progress=False)
        return time.perf_counter() - t0, len(sweep.tasks)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="docs/evidence/sweep_scaling.md")
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    timed("inline", 1, 5)  # compile once
    configs = [("inline", 1), ("process", 1), ("process", 2), ("dask", 2), ("ray", 2)]
    lines = ["| executor | workers | tasks | wall (s, median) | tasks per minute | overhead per task (ms, 1-step "
             "tasks) |", "|---|---|---|---|---|---|"]
    for kind, jobs in configs:
        try:
            walls = [timed(kind, jobs, 1500) for _ in range(args.repeats)]
            nulls = [timed(kind, jobs, 1) for _ in range(args.repeats)]
        except Exception as e:  # noqa: BLE001 - an executor not installed: say so in the table
            lines.append(f"| {kind} | {jobs} | — | not run: {e} | | |")
            continue
        wall, n = statistics.median(w for w, _ in walls), walls[0][1]
        over = statistics.median(w for w, _ in nulls) / nulls[0][1]
        lines.append(f"| {kind} | {jobs} | {n} | {wall:.1f} | {60 * n / wall:.0f} | {1e3 * over:.0f} |")
        print(lines[-1], file=sys.stderr, flush=True)
    text = "\n".join(lines) + "\n"
    Path(args.out).write_text(f"# Sweep engine scaling\n\n`python benchmarks/sweep_scaling.py` on this 2-core "
                              f"machine; {args.repeats} repeats, medians; the wall time includes starting the "
                              f"workers (and, for Dask and Ray, the local cluster).\n\n" + text)
    print(text)


if __name__ == "__main__":
    main()
