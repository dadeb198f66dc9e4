"""The evidence table of docs/formulation.md: scenario × method × formulation, run as the sweep file
benchmarks/evidence.yaml by the sweep engine (deadlock_cbf.sweep).

    python benchmarks/evidence.py --out docs/evidence [--jobs 2] [--quick] [--work out/evidence-sweep]
    python benchmarks/evidence.py --sweep benchmarks/unseen.yaml --out docs/evidence/unseen --work out/unseen-sweep
    python benchmarks/evidence.py --render docs/evidence/unseen/evidence.json   # the tables again, nothing run

For every case it runs the symmetric start and seeded trials (``Scenario.perturbed``) up to a step budget, stops a
run early once every agent is home or nothing moves (``stop_when_settled``), and reports success rate, collisions,
time to goal (slowest agent, worst trial; every agent's mean, median over trials), path ratio (path length /
straight line, mean over agents and trials), fallbacks, ζ switches (per run, and per agent and second), time with
ζ > ½ and the zig-zag share (median over agents, then trials).  It also checks the efficiency target: where plain
``clf-cbf`` brings every agent home, how much longer ``adaptive`` takes.  Writes
``evidence.json`` and ``evidence.md``.  Where ``pyrvo`` is installed (``pip install -e ".[peers]"``) every 2-D
single-integrator case also runs with ORCA (:mod:`deadlock_cbf.peers`, formulation "peer"), and every row gives its
slowest time to goal over the free-flight one (each agent alone) and the wall time per agent-step.  A method's time
against ORCA's is paired: the median, over the instances on which both bring every agent home, of the ratio of
their slowest agents' times (the issue's "on the same scenarios, where ORCA succeeds"), with how many instances.

The sweep's folder (``--work``) keeps one result per run: an interrupted evidence run resumes where it stopped.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import sys
import time
from pathlib import Path

import numpy as np
import yaml

from deadlock_cbf import METHODS
from deadlock_cbf.peers import available
from deadlock_cbf.sweep import make_executor, parse_sweep, run_sweep

SWEEP = Path(__file__).with_name("evidence.yaml")
#: the sweep's variants under the names of the evidence table
FORMULATIONS = {"roundabout": "roundabout", "roundabout clf_mode=track": "roundabout track", "paper": "paper",
                "peer": "peer", "roundabout route=none": "roundabout no route"}


def load(quick: bool, only: str | None, path: Path = SWEEP):  # noqa: ANN201
    """The evidence sweep (or another sweep file ``path`` of the same shape); ``quick``: the symmetric instance and
    the first seed only; ``only``: cases whose label contains this text."""
    data = yaml.safe_load(path.read_text())
    if quick:
        for block in data["runs"]:
            block["seeds"] = block["seeds"][:1]
    if not available():  # ORCA needs pyrvo (extra peers)
        for block in data["runs"]:
            block["methods"] = [m for m in block["methods"] if m != "orca"]
    sweep = parse_sweep(data, text=yaml.safe_dump(data), base=path.parent, where=str(path))
    if only:
        sweep = dataclasses.replace(sweep, tasks=tuple(t for t in sweep.tasks if only in t.label))
    return sweep


def row_of(r: dict) -> dict:
    """A sweep row under the evidence table's names (another sweep's variants keep their own; without free flight
    the row has none)."""
    return {"label": r["label"], "formulation": FORMULATIONS.get(r["variant"], r["variant"]), "method": r["method"],
            "seed": r["seed"], "reached": r["reached"], "collisions": r["collisions"],
            "min_separation": r["min_separation"], "time": r["time_s"], "mean_time": r["mean_time_s"],
            "path_ratio": r["path_ratio"], "fallbacks": r["fallbacks"], "zeta_switches": r["zeta_switches"],
            "zeta_switch_rate": r["zeta_switch_rate"], "zeta_high_s": r["zeta_high_s"], "steps": r["steps"],
            "budget": r["budget"], "zigzag": r["zigzag"], "free_flight": r.get("free_flight_s"),
            "us_per_agent_step": r["us_per_agent_step"], "wall_s": r["wall_s"]}


def aggregate(rows: list[dict]) -> dict:
    out: dict = {}
    orca = {(r["label"], r["seed"]): r["time"] for r in rows if r["method"] == "orca" and r["time"] is not None}
    for r in rows:
        out.setdefault((r["label"], r["formulation"], r["method"]), []).append(r)
    table = {}
    for key, rs in out.items():
        times = [r["time"] for r in rs if r["time"] is not None]
        table[" | ".join(key)] = {
            "success": sum(r["reached"] for r in rs), "trials": len(rs),
            "collisions": sum(r["collisions"] for r in rs),
            "min_separation": min(r["min_separation"] for r in rs),
            "time_max_s": max(times) if times else None,
            "time_median_s": float(np.median(times)) if times else None,
            "mean_time_median_s": _median_mean_time(rs),
            "path_ratio": float(np.mean([r["path_ratio"] for r in rs])),
            "fallbacks": sum(r["fallbacks"] for r in rs),
            "zeta_switches_mean": float(np.mean([r["zeta_switches"] for r in rs])),
            "zeta_switch_rate_mean": _mean([r.get("zeta_switch_rate") for r in rs]),
            "zeta_high_s_mean": float(np.mean([r["zeta_high_s"] for r in rs])),
            "budget_steps": rs[0]["budget"],
            "zigzag_median": float(np.median([r["zigzag"] for r in rs])),
            "vs_free_flight": _median([r["time"] / r["free_flight"] for r in rs
                                       if r["time"] is not None and r["free_flight"]]),
            "us_per_agent_step": float(np.median([r["us_per_agent_step"] for r in rs])),
            **_vs_orca(rs, orca),
        }
    return table


def _vs_orca(rs: list[dict], orca: dict) -> dict:
    """The paired time against ORCA's of one case's runs ``rs``: the median over the instances (seeds) on which
    both bring every agent home of time / ORCA's time, and their number (none for ORCA itself)."""
    ratios = [r["time"] / orca[(r["label"], r["seed"])] for r in rs
              if r["method"] != "orca" and r["time"] is not None and (r["label"], r["seed"]) in orca]
    return {"vs_orca": _median(ratios), "vs_orca_n": len(ratios)}


def _median(values: list[float]) -> float | None:
    return float(np.median(values)) if values else None


def _median_mean_time(rs: list[dict]) -> float | None:
    """The median over the runs ``rs`` with every agent home of their agents' mean time to goal [s]; None where
    none is home, or where a run predates the field (an evidence file written before it)."""
    if any("mean_time" not in r for r in rs):
        return None
    return _median([r["mean_time"] for r in rs if r["mean_time"] is not None])


def _fmt(value: float | None, spec: str) -> str:
    """``value`` formatted by ``spec``, "—" for None."""
    return "—" if value is None else format(value, spec)


def _mean(values: list[float | None]) -> float | None:
    """The mean of ``values``, None where one is missing (an evidence file written before the field)."""
    return None if any(v is None for v in values) else float(np.mean(values))


def efficiency(rows: list[dict]) -> list[dict]:
    """Per trial where default clf-cbf brings everyone home: adaptive's and deadlock-resolution's time ratio."""
    idx = {(r["label"], r["formulation"], r["method"], r["seed"]): r for r in rows}
    out = []
    for (label, form, method, seed), r in idx.items():
        if form != "roundabout" or method != "clf-cbf" or not r["reached"]:
            continue
        entry = {"case": label, "seed": seed, "clf_cbf_s": r["time"]}
        for m in ("adaptive", "deadlock-resolution"):
            o = idx.get((label, form, m, seed))
            entry[m] = None if o is None or o["time"] is None else o["time"] / max(r["time"], 1e-9)
        out.append(entry)
    return out


def _cell(v: dict | None) -> str:
    """"k/n, median s" of one method on one case (× ORCA's, paired, on how many instances; overlaps for ORCA)."""
    if v is None:
        return "–"
    s = f"{v['success']}/{v['trials']}"
    if v["time_median_s"] is not None:
        s += f", {v['time_median_s']:.1f} s"
        if v.get("vs_orca") is not None:
            s += f" ({v['vs_orca']:.1f}× on {v['vs_orca_n']})"
    if v["collisions"]:
        s += f", {v['collisions']} overlapping pairs (deepest {-v['min_separation']:.2f})"
    return s


def side_by_side(table: dict) -> list[str]:
    """One row per case: the default formulation's three methods, its `track` variant and ORCA — instances with
    every agent home, the median of the slowest agent's time to goal, and its paired ratio to ORCA's."""
    cases = dict.fromkeys(k.split(" | ")[0] for k in table)
    lines = ["| case | adaptive | deadlock-resolution | clf-cbf | adaptive, `clf_mode: track` | ORCA | "
             "adaptive / deadlock-resolution, `route: none` |", "|---|---|---|---|---|---|---|"]
    for c in cases:
        cells = [_cell(table.get(f"{c} | roundabout | {m}")) for m in reversed(METHODS)]
        plain = [table.get(f"{c} | roundabout no route | {m}") for m in ("adaptive", "deadlock-resolution")]
        unrouted = " / ".join(_cell(v) for v in plain) if any(plain) else "–"
        lines.append(f"| {c} | " + " | ".join([*cells, _cell(table.get(f"{c} | roundabout track | adaptive")),
                                                _cell(table.get(f"{c} | peer | orca")), unrouted]) + " |")
    return lines


def _formulations(table: dict) -> list[str]:
    """The formulations (variants) of the table's runs, in order of appearance."""
    return list(dict.fromkeys(k.split(" | ")[1] for k in table))


def by_variant(table: dict) -> list[str]:
    """Another sweep's variants (a parameter grid: "roundabout alpha=6.0") side by side, one row per case: each
    variant's methods and ORCA, as :func:`side_by_side`; no lines where the sweep has none."""
    keys = [k.split(" | ") for k in table]
    variants = [v for v in _formulations(table) if v not in FORMULATIONS.values()]
    if not variants:
        return []
    methods = [m for m in reversed(METHODS) if any(f in variants and mm == m for _, f, mm in keys)]
    heads = [f"{m}, {v}" for v in variants for m in methods]
    lines = ["By variant (as above):", "", "| case | " + " | ".join([*heads, "ORCA"]) + " |",
             "|---" * (len(heads) + 2) + "|"]
    for c in dict.fromkeys(k[0] for k in keys):
        cells = [_cell(table.get(f"{c} | {v} | {m}")) for v in variants for m in methods]
        lines.append(f"| {c} | " + " | ".join([*cells, _cell(table.get(f"{c} | peer | orca"))]) + " |")
    return [*lines, ""]


def markdown(table: dict, eff: list[dict], rows: list[dict], wall: float | None, rendered: bool = False) -> str:
    """The tables of ``evidence.md``; ``wall``: the run's wall time [s] (None: not known), ``rendered``: written
    again from an evidence.json (``--render``), nothing run."""
    lines = ["Side by side (instances with every agent home, median time to goal of the slowest agent; × ORCA's: the "
             "median over the instances on which both bring every agent home of the ratio of the two times, on that "
             "many instances):",
             "", *(side_by_side(table) if set(_formulations(table)) & (set(FORMULATIONS.values()) - {"peer"})
                   else ["(no run of the default formulation's names)"]),
             "", *by_variant(table), "Every case, formulation and method:", "",
             "| case | formulation | method | success | collisions | min sep. | time to goal (max / median, s) | "
             "mean time to goal (median, s) | path ratio | fallbacks | ζ switches | ζ switches /agent/s | "
             "time ζ>½ (s) | zig-zag | vs free flight | µs/agent-step |",
             "|---" * 16 + "|"]
    for key, v in table.items():
        label, form, method = key.split(" | ")
        t = "—" if v["time_max_s"] is None else f"{v['time_max_s']:.1f} / {v['time_median_s']:.1f}"
        lines.append(f"| {label} | {form} | {method} | {v['success']}/{v['trials']} | {v['collisions']} | "
                     f"{v['min_separation']:.3g} | {t} | {_fmt(v.get('mean_time_median_s'), '.1f')} | "
                     f"{v['path_ratio']:.2f} | {v['fallbacks']} | "
                     f"{v['zeta_switches_mean']:.1f} | {_fmt(v.get('zeta_switch_rate_mean'), '.2f')} | "
                     f"{v['zeta_high_s_mean']:.1f} | {v['zigzag_median']:.3f} | "
                     f"{_fmt(v['vs_free_flight'], '.2f')} | "
                     f"{v['us_per_agent_step']:.1f} |")
    lines += ["", "Efficiency where plain `clf-cbf` (default formulation) brings every agent home — time of the "
              "slowest agent relative to `clf-cbf`:", "",
              "| case | seed | clf-cbf (s) | adaptive | deadlock-resolution |",
              "|---|---|---|---|---|"]
    for e in eff:
        f = lambda v: "fails" if v is None else f"{v:.3f}"  # noqa: E731
        lines.append(f"| {e['case']} | {e['seed']} | {e['clf_cbf_s']:.2f} | {f(e['adaptive'])} | "
                     f"{f(e['deadlock-resolution'])} |")
    took = "" if wall is None else f"{wall:.0f} s of wall time"
    how = (f"re-rendered from evidence.json, nothing run{'; the run: ' + took if took else ''}" if rendered else
           f"this invocation: {took}; runs already in the sweep folder are reused")
    lines += ["", f"Simulation time summed over the runs: {sum(r['wall_s'] for r in rows):.0f} s ({how})."]
    return "\n".join(lines) + "\n"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="docs/evidence")
    ap.add_argument("--work", default="out/evidence-sweep", help="the sweep folder (resumable)")
    ap.add_argument("--jobs", type=int, default=min(2, os.cpu_count() or 1))
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--only", default=None, help="run only the cases whose label contains this text")
    ap.add_argument("--sweep", type=Path, default=SWEEP,
                    help="another sweep file of the same shape, e.g. benchmarks/unseen.yaml (give it its own --work)")
    ap.add_argument("--render", type=Path, default=None, metavar="EVIDENCE_JSON",
                    help="write the tables of an evidence.json again from its rows, beside it; nothing is run")
    args = ap.parse_args()
    if args.render is not None:
        render(args.render, ap)
        return
    if not args.sweep.is_file():
        ap.error(f"--sweep {args.sweep}: no such file; give a sweep file such as benchmarks/unseen.yaml")
    sweep = load(args.quick, args.only, args.sweep)
    t0 = time.perf_counter()
    with make_executor("process", args.jobs) as pool:
        rows = [row_of(r) for r in run_sweep(sweep, Path(args.work), pool, args.jobs)]
    wall = time.perf_counter() - t0
    order = {label: i for i, label in enumerate(dict.fromkeys(t.label for t in sweep.tasks))}
    forms = list(dict.fromkeys([*FORMULATIONS.values(), *(r["formulation"] for r in rows)]))  # another sweep's last
    rows.sort(key=lambda r: (order[r["label"]], forms.index(r["formulation"]), [*METHODS, "orca"].index(r["method"])))
    write(Path(args.out), rows, wall)
    print(f"evidence: {len(rows)} runs in {wall:.0f} s", file=sys.stderr)


def write(out: Path, rows: list[dict], wall: float | None, rendered: bool = False) -> None:
    """``evidence.json`` and ``evidence.md`` of ``rows`` into the folder ``out`` (``wall``: the run's wall time [s])."""
    table, eff = aggregate(rows), efficiency(rows)
    out.mkdir(parents=True, exist_ok=True)
    text = markdown(table, eff, rows, wall, rendered)
    (out / "evidence.json").write_text(json.dumps({"rows": rows, "table": table, "efficiency": eff, "wall_s": wall},
                                                  indent=1) + "\n")
    (out / "evidence.md").write_text(text)
    print(text)


def render(path: Path, ap: argparse.ArgumentParser) -> None:
    """The tables of the evidence.json ``path`` written again from its rows (``--render``)."""
    try:
        data = json.loads(path.read_text())
        rows, wall = data["rows"], data.get("wall_s")
    except (OSError, ValueError, KeyError, TypeError, AttributeError) as e:
        ap.error(f"--render {path}: not a readable evidence.json with rows ({e!r}); give one that evidence.py wrote")
    write(path.parent, rows, wall, rendered=True)


if __name__ == "__main__":
    main()
