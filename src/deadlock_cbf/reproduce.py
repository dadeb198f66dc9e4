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

import json
import multiprocessing
import os
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .builtins import builtin
from .controller import METHODS, Controller
from .metrics import compute_metrics, distance_to_goal
from .params import preset
from .runner import run
from .simulator import Trajectory, simulate_many

__all__ = ["reproduce", "FIG1_STEPS", "SNAPSHOT_STEPS"]

FIG1_STEPS = (50, 70, 100, 200, 300, 500)
SNAPSHOT_STEPS = (25, 50, 75, 100, 200, 500)
PRESETS = ("paper", "roundabout")


@dataclass(frozen=True)
class Job:
    kind: str  # "swap", "circle" or "robot"
    preset: str
    method: str
    n: int = 4
    seeds: tuple[int, ...] = ()
    steps: int | None = None


def _run_job(job: Job) -> tuple[Job, Any]:
    """A swap or robot run (its trajectory), or all seeded circle trials of one N (their metrics, seed order).

    The trials of one N are simulated together (:func:`~deadlock_cbf.simulator.simulate_many`): each evolves
    exactly as alone, and the per-step overhead is shared.
    """
    if job.kind != "circle":
        sc = builtin("paper-swap" if job.kind == "swap" else "obstacle-swap")
        return job, run(sc, job.method, preset(job.preset), steps=job.steps)
    scenarios = [builtin("circle-swap", job.n).perturbed(s) for s in job.seeds]
    rows = []
    for traj in simulate_many(scenarios, Controller(job.method, preset(job.preset)), steps=job.steps):
        m = compute_metrics(traj)
        times = m["time_to_goal"]
        rows.append({"final": m["mean_final_distance"], "all_reached": m["all_reached"],
                     "slowest_time": max(times) if m["all_reached"] else None,
                     "collisions": m["collisions"], "min_separation": m["min_separation"],
                     "fallbacks": m["fallbacks"]})
    return job, rows


def _jobs(ns: Sequence[int], trials: int, steps: int) -> list[Job]:
    jobs: list[Job] = []
    for p in PRESETS:
        for m in METHODS:
            jobs.append(Job("swap", p, m, steps=steps))
            jobs.append(Job("robot", p, m, steps=None if steps >= 500 else steps))
            for n in ns:
                jobs.append(Job("circle", p, m, n=n, seeds=tuple(range(1, trials + 1)), steps=steps))
    return jobs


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
    work = sorted(_jobs(ns, trials, steps), key=lambda j: -j.n * max(len(j.seeds), 1))  # longest first
    workers = jobs if jobs is not None else min(2, os.cpu_count() or 1)
    results: list[tuple[Job, Any]] = []
    if workers > 1:
        # spawned, not forked: a fork after numba's OpenMP threads started (any earlier parallel run in this
        # process) is terminated by OpenMP
        with ProcessPoolExecutor(max_workers=workers, mp_context=multiprocessing.get_context("spawn")) as pool:
            for res in pool.map(_run_job, work, chunksize=1):
                results.append(res)
                if progress:
                    progress(1)
    else:
        for job in work:
            results.append(_run_job(job))
            if progress:
                progress(1)

    summary: dict[str, Any] = {"settings": {"ns": list(ns), "trials": trials, "steps": steps,
                                            "seeds": list(range(1, trials + 1))}, "presets": {}}
    swaps: dict[str, dict[str, Trajectory]] = {p: {} for p in PRESETS}
    robots: dict[str, dict[str, Trajectory]] = {p: {} for p in PRESETS}
    circles: dict[str, dict[str, dict[int, list[dict[str, Any]]]]] = {
        p: {m: {n: [] for n in ns} for m in METHODS} for p in PRESETS}
    for job, res in results:
        if job.kind == "swap":
            swaps[job.preset][job.method] = res
        elif job.kind == "robot":
            robots[job.preset][job.method] = res
        else:
            circles[job.preset][job.method][job.n].extend(res)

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
