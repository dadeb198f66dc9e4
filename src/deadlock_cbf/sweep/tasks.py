"""Running sweep tasks: build the scenario, simulate (or run the ORCA peer), measure, write the result atomically.

A worker gets a list of tasks (the seeded trials of one case, simulated together when the sweep says ``batch``),
writes one ``tasks/<id>.json`` per task — and ``trajectories/<id>.npz`` when asked — into the sweep folder through
a temporary file renamed into place, and returns only the small result rows: trajectories never travel back to
the driver.  A file present is a finished task; a half-written one never exists under the final name.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import json
import os
import tempfile
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from .spec import DENSITY_CLASSES, Task

__all__ = ["build_scenario", "run_tasks", "result_row", "write_atomic", "code_fingerprint"]

#: bumped when a result row changes meaning (a rerun of an older sweep folder refuses to mix the two)
RESULT_VERSION = 2


@functools.lru_cache(maxsize=1)
def code_fingerprint() -> str:
    """A hash of this installation's deadlock_cbf sources (every ``.py`` file of the package, path and bytes).

    Each result row carries it, and a rerun counts a row of other code as unfinished: a sweep folder resumed after
    the controllers changed reruns every task instead of mixing the old code's results with the new one's."""
    root = Path(__file__).resolve().parents[1]
    h = hashlib.sha256()
    for f in sorted(root.rglob("*.py")):
        h.update(f.relative_to(root).as_posix().encode() + b"\0" + f.read_bytes() + b"\0")
    return h.hexdigest()[:16]


def build_scenario(entry: Mapping[str, Any], seed: int | None, base: str | Path = ".") -> Any:
    """The scenario of a sweep entry: a built-in (with N, a class's density) or a file, seeded, re-timed to another
    dynamics, scaled."""
    from ..builtins import BUILTINS, builtin
    from ..scenario_file import load_scenario

    if "builtin" in entry:
        name = entry["builtin"]
        n = entry.get("agents")
        if name in DENSITY_CLASSES and "density" in entry:
            from .. import classes

            sc = classes.dense_crowd(n if n is not None else BUILTINS[name].default_agents, seed, entry["density"])
        else:
            sc = builtin(name, n, seed)
    else:
        path = Path(entry["file"])
        sc = load_scenario(path if path.is_absolute() else Path(base) / path).perturbed(seed)
    dyn = entry.get("dynamics")
    if dyn is not None and dyn != sc.dynamics:
        sc = dataclasses.replace(sc, dynamics=dyn, headings=sc.headings if dyn == "unicycle" else None)
    scale = entry.get("scale", 1.0)
    return sc.scaled(scale) if scale != 1.0 else sc


def run_tasks(tasks: Sequence[Task], out: str | Path | None, save_trajectories: bool = False) -> list[dict[str, Any]]:
    """Run ``tasks`` (one case's seeded trials, batched when there is more than one) and return their rows; with
    ``out`` write each row (and trajectory) into that sweep folder as it is done.

    A task that raises does not stop the sweep: its row is ``{"id", "label", "method", "seed", "error"}``, kept out
    of ``tasks/`` (so a rerun tries it again) — a failing batch is retried task by task first."""
    try:
        return _run(tasks, out, save_trajectories)
    except Exception as e:  # noqa: BLE001 - reported per task, with the message
        if len(tasks) > 1:
            return [row for t in tasks for row in run_tasks([t], out, save_trajectories)]
        t = tasks[0]
        return [{"id": t.id, "label": t.label, "method": t.method, "seed": t.seed,
                 "error": f"{type(e).__name__}: {e}".splitlines()[0]}]


def _run(tasks: Sequence[Task], out: str | Path | None, save_trajectories: bool) -> list[dict[str, Any]]:
    from ..controller import Controller
    from ..params import preset
    from ..peers import simulate_orca
    from ..simulator import simulate, simulate_many

    first = tasks[0]
    scenarios = [build_scenario(t.scenario, t.seed, t.base) for t in tasks]
    if first.method == "orca":
        trajs = [simulate_orca(sc, steps=t.steps) for sc, t in zip(scenarios, tasks)]
    else:
        # one case: one controller serves every trial (a scenario's own params: are the same for all its seeds)
        ctl = Controller(first.method, preset(first.preset or "").replace(**{**scenarios[0].params, **first.params}))
        if len(tasks) == 1:
            trajs = [simulate(scenarios[0], ctl, steps=first.steps, stop_when_settled=first.stop_when_settled)]
        else:
            trajs = simulate_many(scenarios, ctl, steps=first.steps or max(sc.steps for sc in scenarios),
                                  stop_when_settled=first.stop_when_settled)
    rows = []
    for task, sc, traj in zip(tasks, scenarios, trajs):
        row = result_row(task, traj)
        if task.free_flight:
            row["free_flight_s"] = free_flight(sc, task.steps or sc.steps)
            row["vs_free_flight"] = (None if row["time_s"] is None or not row["free_flight_s"]
                                     else row["time_s"] / row["free_flight_s"])
        if out is not None:
            if save_trajectories:
                write_atomic(Path(out) / "trajectories" / f"{task.id}.npz", lambda f, t=traj: np.savez_compressed(
                    f, **t.arrays()))
            write_atomic(Path(out) / "tasks" / f"{task.id}.json",
                         lambda f, r=row: f.write(json.dumps(r, indent=1).encode() + b"\n"))
        rows.append(row)
    return rows


def result_row(task: Task, traj: Any) -> dict[str, Any]:
    """What the summary needs of one run (no trajectory): outcome, times, safety, effort."""
    from ..metrics import compute_metrics

    m = compute_metrics(traj)
    ttg = m["time_to_goal"]
    done = [t for t in ttg if t is not None]
    zz = [z for z in m["smoothness"]["zigzag_share"] if z is not None]
    n = traj.scenario.n_agents
    return {
        "version": RESULT_VERSION, "code": code_fingerprint(), "id": task.id, "label": task.label,
        "scenario": dict(task.scenario), "agents": n, "method": task.method, "preset": task.preset,
        "variant": task.variant,
        "params": dict(task.params), "seed": task.seed, "trial": task.trial, "budget": task.steps,
        "outcome": m["outcome"], "reached": m["all_reached"], "reached_share": len(done) / n,
        "collisions": m["collisions"], "min_separation": m["min_separation"],
        "time_s": max(ttg) if len(done) == n else None,
        "mean_time_s": float(np.mean(done)) if len(done) == n else None,
        "final_distance_mean": m["mean_final_distance"],
        "path_ratio": float(np.nanmean(np.array(m["path_ratio"], dtype=float))),
        "fallbacks": m["fallbacks"], "zeta_switches": m["zeta_switches"], "zeta_switch_rate": m["zeta_switch_rate"],
        "zeta_high_s": m["time_zeta_high_s"],
        "zigzag": float(np.median(zz)) if zz else 0.0, "steps": m["steps"],
        "wall_s": traj.wall_time_s, "us_per_agent_step": 1e6 * traj.wall_time_s / max(1, traj.steps * n),
    }


def free_flight(sc: Any, budget: int) -> float | None:
    """The slowest agent's time to goal with every agent alone (no neighbours, no obstacles), default CLF-QP."""
    from ..controller import Controller
    from ..metrics import compute_metrics
    from ..params import preset
    from ..simulator import simulate_many

    alone = [dataclasses.replace(sc, name=f"{sc.name}-{i}", starts=sc.starts[i:i + 1], goals=sc.goals[i:i + 1],
                                 radii=sc.radii[i:i + 1], obstacles_x=np.zeros((0, sc.dim)), obstacles_r=np.zeros(0),
                                 headings=None if sc.headings is None else sc.headings[i:i + 1],
                                 goal_tolerance=sc.tolerance)
             for i in range(sc.n_agents)]
    ctl = Controller("clf-cbf", preset("roundabout").replace(**sc.params))
    times = [compute_metrics(t)["time_to_goal"][0] for t in simulate_many(alone, ctl, steps=budget)]
    return None if any(t is None for t in times) else max(times)


def write_atomic(path: Path, write: Any) -> None:
    """Write a file through a temporary one in the same folder, renamed into place (never half-written)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".part")
    try:
        with os.fdopen(fd, "wb") as f:
            write(f)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
