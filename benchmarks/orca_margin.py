"""ORCA made not to overlap: the suite's 2-D seeded classes run with ORCA planning on radii r(1 + m), beside this
library's `adaptive` and `deadlock-resolution` on the same instances (the README's *Side by side with ORCA*).

    python benchmarks/orca_margin.py [--margins 0 0.1 0.2 0.3] [--seeds 1 2 3 4 5] [--jobs 2]
                                     [--out docs/evidence/orca_margin.md]

ORCA keeps the comparison's settings (deadlock_cbf.peers: the same nominal rule and routed goals); only its agents'
radius grows by the fraction m, while the metrics keep the true radii. A run counts as home when every agent reaches
its goal within the class's budget; ORCA's overlapping pairs and deepest overlap (in radii of the smaller disc) are
those of the true discs. Our columns come from the suite's evidence file (``--evidence``, the same instances 1-5).
"""

from __future__ import annotations

import argparse
import json
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np
import yaml
from _report import write_report  # benchmarks/_report.py, beside this script

from deadlock_cbf import compute_metrics
from deadlock_cbf.peers import simulate_orca
from deadlock_cbf.sweep import parse_sweep
from deadlock_cbf.sweep.tasks import build_scenario

HERE = Path(__file__).resolve().parent


def seeded_classes() -> list[tuple[str, int, str, float | None]]:
    """(builtin, N, label, density) of the suite's seeded 2-D single-integrator classes (benchmarks/evidence.yaml):
    the classes block's ORCA tasks as the sweep expands them, so the labels are the evidence file's."""
    spec = yaml.safe_load((HERE / "evidence.yaml").read_text())
    block = next(b for b in spec["runs"] if any(s.get("builtin") == "dense-crowd" for s in b["scenarios"]))
    tasks = parse_sweep({"runs": [dict(block, methods=["orca"])]}, base=HERE).tasks  # ORCA: 2-D single integrators
    cases = {t.label: (t.scenario["builtin"], t.scenario["agents"], t.label, t.scenario.get("density")) for t in tasks}
    return list(cases.values())


def orca_runs(name: str, n: int, seeds: list[int], margin: float, density: float | None = None) -> list[dict]:
    """ORCA's metrics on each seeded instance (a class's ``density`` as the sweep sets it), with radius margin
    ``margin``."""
    out = []
    for seed in seeds:
        sc = build_scenario({"builtin": name, "agents": n, **({} if density is None else {"density": density})}, seed)
        m = compute_metrics(simulate_orca(sc, radius_margin=margin))
        home = bool(m["all_reached"])
        out.append({"home": home, "time": max(m["time_to_goal"]) if home else None, "pairs": int(m["collisions"]),
                    "deepest": max(0.0, -float(m["min_separation"])) / float(np.min(sc.radii))})
    return out


def ours(evidence: Path, label: str, method: str) -> tuple[int, int, float | None]:
    """(home, runs, median slowest time over the runs home) of ``method`` in the suite's evidence file."""
    rows = [r for r in json.loads(evidence.read_text())["rows"]
            if r["label"] == label and r["method"] == method and r["formulation"] == "roundabout"]
    times = [r["time"] for r in rows if r["reached"]]
    return len(times), len(rows), (float(np.median(times)) if times else None)


def _cell(home: int, total: int, t: float | None, extra: str = "") -> str:
    return f"{home}/{total}" + ("" if t is None else f", {t:.1f} s") + extra


def table(classes: list[tuple[str, int, str, float | None]], margins: list[float], seeds: list[int], evidence: Path,
          jobs: int = 2) -> list[str]:
    """The report's Markdown lines: a row per class (builtin, N, label, density), our two methods, then ORCA per
    margin (``jobs`` worker processes; 1: in this process)."""
    cases = [(name, n, margin, density) for name, n, _, density in classes for margin in margins]
    if jobs > 1:
        with ProcessPoolExecutor(jobs) as pool:
            done = dict(zip(cases, pool.map(orca_runs, *zip(*((c[0], c[1], seeds, c[2], c[3]) for c in cases)))))
    else:
        done = {c: orca_runs(c[0], c[1], seeds, c[2], c[3]) for c in cases}
    print(f"orca_margin: {len(done)} cases run", file=sys.stderr)
    head = ["class", "adaptive", "deadlock-resolution", *(f"ORCA, m = {m:g}" for m in margins)]
    lines = ["Home / runs, median time to goal of the slowest agent over the runs home; ORCA: pairs of discs that "
             "overlapped, deepest overlap in radii (instances " + ", ".join(map(str, seeds)) + "):", "",
             "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for name, n, label, density in classes:
        cells = [_cell(*ours(evidence, label, method)) for method in ("adaptive", "deadlock-resolution")]
        for margin in margins:
            runs = done[(name, n, margin, density)]
            times = [r["time"] for r in runs if r["home"]]
            pairs, deepest = sum(r["pairs"] for r in runs), max(r["deepest"] for r in runs)
            extra = f"; {pairs} pairs, {deepest:.2f}" if pairs else "; none overlap"
            cells.append(_cell(len(times), len(runs), float(np.median(times)) if times else None, extra))
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    return lines


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--margins", type=float, nargs="+", default=[0.0, 0.1, 0.2, 0.3])
    ap.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3, 4, 5])
    ap.add_argument("--evidence", type=Path, default=HERE.parent / "docs" / "evidence" / "evidence.json")
    ap.add_argument("--jobs", type=int, default=2, help="worker processes (1: in this process)")
    ap.add_argument("--out", default="docs/evidence/orca_margin.md")
    args = ap.parse_args()
    write_report(args.out, table(seeded_classes(), args.margins, args.seeds, args.evidence, args.jobs))


if __name__ == "__main__":
    main()
