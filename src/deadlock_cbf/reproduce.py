"""``deadlock-cbf reproduce``: every result of the paper's Section V, for the ``paper`` and ``roundabout`` presets.

* Fig. 1a — mean distance to goal over time, the three methods, ``paper-swap``;  Fig. 1b — mean ζ, first 300 steps.
* Fig. 2 — trajectories of ``clf-cbf`` and ``deadlock-resolution``;  Fig. 3 — six snapshots of ``adaptive``.
* Fig. 4 — mean distance to goal at step 500 for N = 4…12 (``circle-swap``), ten seeded trials (seeds 1…10),
  min/max error bars, the three methods; a second row of adaptive against always-on resolution, a third of the
  slowest agent's time to goal.
* the real-robot run in simulation — ``obstacle-swap`` (4 unicycles, one static obstacle), the three methods.

``summary.json`` / ``summary.md`` hold the numbers behind every figure and, per preset, whether each of the paper's
four claims reproduced.
"""

from __future__ import annotations

import contextlib
import json
import os
import tempfile
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from .builtins import builtin
from .controller import METHODS
from .metrics import compute_metrics, distance_to_goal
from .params import preset
from .runner import run
from .simulator import Trajectory
from .sweep import make_executor, parse_sweep, run_sweep

__all__ = ["reproduce", "count_runs", "fig4_sweep", "FIG1_STEPS", "SNAPSHOT_STEPS"]

FIG1_STEPS = (50, 70, 100, 200, 300, 500)
SNAPSHOT_STEPS = (25, 50, 75, 100, 200, 500)
PRESETS = ("paper", "roundabout")


@dataclass(frozen=True)
class Job:
    kind: str  # "swap" or "robot" (Fig. 4's circles are a sweep: fig4_sweep)
    preset: str
    method: str
    steps: int | None = None


def _run_job(job: Job) -> tuple[Job, Trajectory]:
    """A swap or robot run: its trajectory (the figures need it)."""
    sc = builtin("paper-swap" if job.kind == "swap" else "obstacle-swap")
    return job, run(sc, job.method, preset(job.preset), steps=job.steps)


def _jobs(steps: int) -> list[Job]:
    return [Job(kind, p, m, steps=steps if kind == "swap" or steps < 500 else None)
            for p in PRESETS for m in METHODS for kind in ("swap", "robot")]


def count_runs(ns: Sequence[int], trials: int, steps: int) -> int:
    """How many runs :func:`reproduce` makes (its progress total)."""
    return len(_jobs(steps)) + len(ns) * trials * len(METHODS) * len(PRESETS)


def fig4_sweep(ns: Sequence[int], trials: int, steps: int) -> dict[str, Any]:
    """Fig. 4 as a sweep file (``deadlock-cbf sweep``): circle swaps of every N, the three methods, both presets,
    seeds 1…trials simulated together per case (each exactly as alone), ``steps`` steps, not stopped early."""
    return {"name": "reproduce-fig4", "runs": [{
        "scenarios": [{"builtin": "circle-swap", "agents": list(ns)}], "methods": list(METHODS),
        "presets": list(PRESETS), "seeds": list(range(1, trials + 1)), "symmetric": False, "steps": steps,
        "stop_when_settled": False, "batch": trials}]}


def _first_below(curve: np.ndarray, level: float = 0.5) -> int | None:
    idx = np.flatnonzero(curve < level)
    return int(idx[0]) if idx.size else None


def _fig1_numbers(traj: Trajectory) -> dict[str, Any]:
    curve = distance_to_goal(traj).mean(axis=1)
    progress = curve[0] - curve
    done95 = np.flatnonzero(progress >= 0.95 * progress[-1]) if progress[-1] > 0 else np.array([0])
    return {
        "mean_distance": {str(k): float(curve[min(k, len(curve) - 1)]) for k in FIG1_STEPS},
        "first_step_below_0.5": _first_below(curve),
        "step_95pct_progress": int(done95[0]),
        "zeta_switches": compute_metrics(traj)["zeta_switches"],
    }


def _claims(fig1: dict[str, Any], fig4: dict[str, Any]) -> dict[str, dict[str, Any]]:
    clf, dr, ad = fig1["clf-cbf"], fig1["deadlock-resolution"], fig1["adaptive"]
    c1 = clf["first_step_below_0.5"] is None and 50 <= clf["step_95pct_progress"] <= 100
    c2 = dr["first_step_below_0.5"] is not None and ad["first_step_below_0.5"] is not None
    c3 = c2 and ad["first_step_below_0.5"] < dr["first_step_below_0.5"]
    def cmp(n: int) -> str:  # differences below 0.01 (both agents' CLF tails at the goal) count as ties
        a, b = fig4["adaptive"][n]["mean"], fig4["deadlock-resolution"][n]["mean"]
        return "lower" if a < b - 0.01 else ("tie" if a <= b + 0.01 else "higher")

    lower = {n: cmp(n) for n in fig4["adaptive"]}
    c4 = all(v != "higher" for v in lower.values())
    reached = all(fig4["adaptive"][n]["success"] == fig4["adaptive"][n]["trials"] for n in fig4["adaptive"])
    return {
        "clf_cbf_stalls_near_t70": {
            "held": bool(c1),
            "evidence": f"clf-cbf never below 0.5; 95 % of its progress done by step {clf['step_95pct_progress']}, "
                        f"mean distance {clf['mean_distance']['500']:.2f} at step 500",
        },
        "both_resolutions_reach_goals": {
            "held": bool(c2),
            "evidence": f"first step below 0.5: deadlock-resolution {dr['first_step_below_0.5']}, "
                        f"adaptive {ad['first_step_below_0.5']}; at step 500: {dr['mean_distance']['500']:.2f}, "
                        f"{ad['mean_distance']['500']:.2f}",
        },
        "adaptive_converges_earlier": {
            "held": bool(c3),
            "evidence": f"first step below 0.5: adaptive {ad['first_step_below_0.5']} vs deadlock-resolution "
                        f"{dr['first_step_below_0.5']}",
        },
        "adaptive_lower_distance_up_to_12": {
            "held": bool(c4),
            "evidence": "adaptive vs deadlock-resolution at the last step, N = "
                        + ", ".join(f"{n}: {v}" for n, v in lower.items())
                        + ("; adaptive reached every goal" if reached else "; adaptive did not reach every goal"),
        },
    }


def reproduce(
    out: Path,
    ns: Sequence[int] = tuple(range(4, 13)),
    trials: int = 10,
    steps: int = 500,
    jobs: int | None = None,
    progress: Callable[[int], None] | None = None,
) -> dict[str, Any]:
    """Run every experiment, write the figures, ``summary.json`` and ``summary.md`` into the folder ``out``."""
    from . import plotting

    # the claims are about t = 500 and N = 4…12: a smaller run (--quick) does not judge them
    full = steps >= 500 and set(range(4, 13)) <= set(ns)
    spec = fig4_sweep(ns, trials, steps)
    sweep = parse_sweep(spec, text=yaml.safe_dump(spec, sort_keys=False))
    workers = jobs if jobs is not None else min(2, os.cpu_count() or 1)
    tick = (lambda _row: progress(1)) if progress else None  # noqa: E731
    with tempfile.TemporaryDirectory() as tmp, contextlib.ExitStack() as stack:
        pool = stack.enter_context(make_executor("process", workers)) if workers > 1 else None
        runs = [pool.submit(_run_job, job) for job in _jobs(steps)] if pool else None  # beside the sweep's tasks
        rows = run_sweep(sweep, Path(tmp) / "fig4", pool, progress=False, on_row=tick)
        results = [f.result() for f in runs] if runs is not None else [_run_job(job) for job in _jobs(steps)]
        if progress:
            progress(len(results))
    (out / "fig4.sweep.yaml").write_text(sweep.text)

    summary: dict[str, Any] = {"settings": {"ns": list(ns), "trials": trials, "steps": steps,
                                            "seeds": list(range(1, trials + 1))}, "presets": {}}
    swaps: dict[str, dict[str, Trajectory]] = {p: {} for p in PRESETS}
    robots: dict[str, dict[str, Trajectory]] = {p: {} for p in PRESETS}
    circles: dict[str, dict[str, dict[int, list[dict[str, Any]]]]] = {
        p: {m: {n: [] for n in ns} for m in METHODS} for p in PRESETS}
    for job, res in results:
        (swaps if job.kind == "swap" else robots)[job.preset][job.method] = res
    for r in rows:
        circles[r["preset"]][r["method"]][r["agents"]].append(
            {"final": r["final_distance_mean"], "all_reached": r["reached"], "slowest_time": r["time_s"],
             "collisions": r["collisions"], "min_separation": r["min_separation"], "fallbacks": r["fallbacks"]})

    for p in PRESETS:
        fig1 = {m: _fig1_numbers(swaps[p][m]) for m in METHODS}
        fig4 = {m: {n: _agg(circles[p][m][n]) for n in ns} for m in METHODS}
        robot = {}
        for m in METHODS:
            mt = compute_metrics(robots[p][m])
            robot[m] = {k: mt[k] for k in ("all_reached", "mean_final_distance", "time_to_goal", "min_separation",
                                           "collisions", "fallbacks")}
        summary["presets"][p] = {"params": preset(p).to_dict(), "fig1": fig1,
                                 "fig4": {m: {str(n): v for n, v in rows.items()} for m, rows in fig4.items()},
                                 "robot": robot, "claims": _claims(fig1, fig4) if full else None}
    fig4_rows = {p: {m: {int(n): (v["mean"], v["min"], v["max"]) for n, v in summary["presets"][p]["fig4"][m].items()}
                     for m in METHODS} for p in PRESETS}
    nan = (float("nan"),) * 3
    fig4_times = {p: {m: {int(n): (tuple(v["slowest_time_to_goal"].values()) if v["slowest_time_to_goal"] else nan)
                          for n, v in summary["presets"][p]["fig4"][m].items()} for m in METHODS} for p in PRESETS}
    _figures(plotting, out, swaps, robots, fig4_rows, fig4_times)
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    (out / "summary.md").write_text(summary_markdown(summary))
    return summary


def _agg(rows: list[dict[str, Any]]) -> dict[str, Any]:
    vals = np.array([r["final"] for r in rows])
    times = [r["slowest_time"] for r in rows if r["slowest_time"] is not None]
    return {"mean": float(vals.mean()), "min": float(vals.min()), "max": float(vals.max()),
            "slowest_time_to_goal": ({"mean": float(np.mean(times)), "min": float(min(times)),
                                      "max": float(max(times))} if times else None),
            "success": int(sum(r["all_reached"] for r in rows)), "trials": len(rows),
            "collisions": int(sum(r["collisions"] for r in rows)),
            "min_separation": float(min(r["min_separation"] for r in rows)),
            "fallbacks": int(sum(r["fallbacks"] for r in rows))}


def _figures(plotting: Any, out: Path, swaps: dict[str, dict[str, Trajectory]],
             robots: dict[str, dict[str, Trajectory]], fig4: dict[str, Any], fig4_times: dict[str, Any]) -> None:
    plt = plotting.plt
    specs: list[tuple[str, Callable[[Any, str], None]]] = [
        ("fig1a_distance.png", lambda ax, p: plotting.plot_distance(swaps[p], ax=ax)),
        ("fig1b_zeta.png", lambda ax, p: plotting.plot_zeta(swaps[p]["adaptive"], ax=ax)),
        ("fig4_final_distance.png", lambda ax, p: plotting.plot_final_distance(fig4[p], ax=ax)),
    ]
    for name, draw in specs:
        # fig 4: a second row without clf-cbf, whose scale hides the rest, and a third of the time to goal
        rows = 3 if name.startswith("fig4") else 1
        fig, axes = plt.subplots(rows, len(PRESETS), figsize=(6 * len(PRESETS), 4 * rows), squeeze=False)
        for ax, p in zip(axes[0], PRESETS):
            draw(ax, p)
            ax.set_title(f"{ax.get_title()} [{p} preset]".strip())
        for ax, p in zip(axes[1] if rows == 3 else [], PRESETS):
            plotting.plot_final_distance(fig4[p], ax=ax, methods=("deadlock-resolution", "adaptive"))
            ax.set_title(f"adaptive vs always-on resolution [{p} preset]")
        for ax, p in zip(axes[2] if rows == 3 else [], PRESETS):
            plotting.plot_time_to_goal(fig4_times[p], ax=ax)
            ax.set_title(f"time to goal [{p} preset]")
        fig.tight_layout()
        fig.savefig(out / name, dpi=110)
        plt.close(fig)
    for p in PRESETS:
        fig, axes = plt.subplots(1, 2, figsize=(10, 5))
        for ax, m in zip(axes, ("clf-cbf", "deadlock-resolution")):
            plotting.plot_trajectories(swaps[p][m], ax=ax, title=f"{m} [{p}]")
        fig.tight_layout()
        fig.savefig(out / f"fig2_trajectories_{p}.png", dpi=110)
        plt.close(fig)
        axes = plotting.plot_snapshots(swaps[p]["adaptive"], SNAPSHOT_STEPS)
        axes[0].figure.suptitle(f"adaptive [{p} preset]")
        axes[0].figure.tight_layout()
        axes[0].figure.savefig(out / f"fig3_snapshots_{p}.png", dpi=90)
        plt.close(axes[0].figure)
        fig, axes = plt.subplots(1, 3, figsize=(15, 5))
        for ax, m in zip(axes, METHODS):
            plotting.plot_trajectories(robots[p][m], ax=ax, title=f"obstacle-swap, {m} [{p}]")
        fig.tight_layout()
        fig.savefig(out / f"robot_obstacle_swap_{p}.png", dpi=100)
        plt.close(fig)


def _fmt(v: Any) -> str:
    if v is None:
        return "never"
    if isinstance(v, float):
        return f"{v:.2f}"
    return str(v)


def summary_markdown(summary: dict[str, Any]) -> str:
    """The summary as Markdown tables."""
    lines = ["# Reproduction of Section V", ""]
    s = summary["settings"]
    lines.append(f"Fig. 4: N = {s['ns'][0]}…{s['ns'][-1]}, {s['trials']} trials (seeds {s['seeds'][0]}…"
                 f"{s['seeds'][-1]}), {s['steps']} steps of 0.05 s.")
    for p, res in summary["presets"].items():
        lines += ["", f"## `{p}` preset", "", "### Fig. 1 — mean distance to goal, paper-swap", ""]
        lines.append("| method | " + " | ".join(f"step {k}" for k in FIG1_STEPS) + " | first below 0.5 | ζ switches |")
        lines.append("|---" * (len(FIG1_STEPS) + 3) + "|")
        for m, row in res["fig1"].items():
            vals = " | ".join(_fmt(row["mean_distance"][str(k)]) for k in FIG1_STEPS)
            lines.append(f"| {m} | {vals} | {_fmt(row['first_step_below_0.5'])} | {row['zeta_switches']} |")
        lines += ["", "### Fig. 4 — mean distance at the last step (mean [min, max]; successes/trials)", ""]
        ns = list(next(iter(res["fig4"].values())).keys())
        lines.append("| method | " + " | ".join(f"N={n}" for n in ns) + " |")
        lines.append("|---" * (len(ns) + 1) + "|")
        for m, rows in res["fig4"].items():
            cells = [f"{v['mean']:.2f} [{v['min']:.2f}, {v['max']:.2f}]; {v['success']}/{v['trials']}"
                     for v in rows.values()]
            lines.append(f"| {m} | " + " | ".join(cells) + " |")
        lines += ["", "### Fig. 4, time to goal — the slowest agent's [s], over the trials that reached every goal "
                  "(mean [min, max]; that many trials)", ""]
        lines.append("| method | " + " | ".join(f"N={n}" for n in ns) + " |")
        lines.append("|---" * (len(ns) + 1) + "|")
        for m, rows in res["fig4"].items():
            cells = [(f"{t['mean']:.2f} [{t['min']:.2f}, {t['max']:.2f}]; {v['success']}"
                      if (t := v["slowest_time_to_goal"]) else "never") for v in rows.values()]
            lines.append(f"| {m} | " + " | ".join(cells) + " |")
        collisions = sum(v["collisions"] for rows in res["fig4"].values() for v in rows.values())
        lines += ["", f"Collisions over all Fig. 4 runs: {collisions}.", "",
                  "### Real-robot run in simulation (obstacle-swap, unicycles)", "",
                  "| method | all reached | mean final distance | min separation | collisions | fallbacks |",
                  "|---|---|---|---|---|---|"]
        for m, r in res["robot"].items():
            lines.append(f"| {m} | {r['all_reached']} | {_fmt(r['mean_final_distance'])} | "
                         f"{r['min_separation']:.3g} | {r['collisions']} | {r['fallbacks']} |")
        if res["claims"] is None:
            lines += ["", "The paper's claims (t = 500, N = 4…12) are judged by the full run only."]
            continue
        lines += ["", "### The paper's claims", "", "| claim | reproduced | evidence |", "|---|---|---|"]
        for name, c in res["claims"].items():
            lines.append(f"| {name} | {'yes' if c['held'] else '**no**'} | {c['evidence']} |")
    return "\n".join(lines) + "\n"
