"""The dense-crowd part of ``deadlock-cbf bench``: what users run, side by side with ORCA, in one run.

The crowd: N agents on a jittered grid (spacing 1.7, radius 0.5), goals a random permutation of the starts,
sensing radius 3 (≈ 12 neighbours) with the speed bound u_max = 10 it needs (agents never outrun their sensing in
one step), method ``adaptive``, default formulation.  A step's cost is the difference of a 45-step and a 5-step
:func:`~deadlock_cbf.simulate` (the recorder included) over 40, after a warm-up, median of the repeats; ORCA
(:mod:`deadlock_cbf.peers`, when ``pyrvo`` is installed) runs the same starts and goals the same way.  The split
times one step of the crowd at its 45th step, stage by stage: neighbour search, observation gather, rows + solve
(the compiled kernel), and the rest (rotation, integration, broadcast); at that step also the QPs' effort — active
rows and active-set iterations per agent — and the cost of :func:`~deadlock_cbf.compute_metrics` per recorded step.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from .batched import iterations
from .controller import Controller
from .metrics import compute_metrics
from .params import preset
from .scenarios import Scenario
from .sensing import gather, sensed
from .simulator import World, advance, initial_state, simulate

__all__ = ["crowd", "crowd_bench", "format_crowd"]


def crowd(n: int, seed: int = 0) -> Scenario:
    """The dense crowd of N agents (module docstring)."""
    rng = np.random.default_rng(seed)
    side = int(np.ceil(np.sqrt(n)))
    grid = np.stack(np.meshgrid(np.arange(side), np.arange(side)), -1).reshape(-1, 2)[:n] * 1.7
    starts = grid + rng.uniform(-0.15, 0.15, grid.shape)
    goals = starts[rng.permutation(n)] + rng.uniform(-0.05, 0.05, grid.shape)
    return Scenario(name=f"crowd-{n}", starts=starts, goals=goals, radii=np.full(n, 0.5), steps=45)


def _per_step(run: Any, repeat: int) -> float:
    """Median over ``repeat`` of (t(45 steps) − t(5 steps)) / 40 [s]."""
    out = []
    for _ in range(repeat):
        t = time.perf_counter()
        run(5)
        short = time.perf_counter() - t
        t = time.perf_counter()
        run(45)
        out.append((time.perf_counter() - t - short) / 40)
    return float(np.median(out))


def _metrics_cost(sc: Scenario, ctl: Controller) -> float:
    """ms per recorded step of :func:`~deadlock_cbf.compute_metrics` on the crowd's 45-step run (median of 3): what
    a user pays to judge a run, which must grow like N·k, never like N²."""
    traj = simulate(sc, ctl, steps=45)
    times = []
    for _ in range(3):
        t = time.perf_counter()
        compute_metrics(traj)
        times.append(time.perf_counter() - t)
    return float(np.median(times)) / 45 * 1e3


def _effort(obs: Any, ctl: Controller) -> dict[str, float]:
    """Per agent at one step: active rows (all, and barrier rows) of the solved QP, and active-set iterations."""
    cmd = ctl.command_batch(obs, validate=False)
    qp = ctl.build(obs)
    its = iterations(qp.H_diag, qp.f, qp.A, qp.b, qp.present)
    active = cmd.row_active.sum(axis=1)
    barrier = cmd.row_active[:, cmd.layout.cbf].sum(axis=1)
    return {"active_rows_mean": float(active.mean()), "active_rows_max": int(active.max()),
            "active_barriers_mean": float(barrier.mean()), "iterations_mean": float(its.mean()),
            "iterations_max": int(its.max())}


def _split(sc: Scenario, ctl: Controller) -> tuple[dict[str, float], dict[str, float]]:
    """ms of each stage of the 45th step of the crowd (median of 5), and the QPs' effort at that step."""
    world, state = World.of([sc]), initial_state(sc, ctl)
    for _ in range(44):
        state, _ = advance(world, state, ctl)
    p = ctl.params
    stages: dict[str, list[float]] = {"neighbours": [], "gather": [], "rows + solve": [], "rest of the step": []}
    for _ in range(5):
        t0 = time.perf_counter()
        nb, ob = sensed(state.x, world.radii, p.sensing_radius, world.obstacles_x, world.obstacles_r)
        t1 = time.perf_counter()
        obs = gather(state.x, world.goals, world.radii, state.Q, state.u_last, nb, ob, world.obstacles_x,
                     world.obstacles_r)
        t2 = time.perf_counter()
        ctl.command_batch(obs, validate=False)
        t3 = time.perf_counter()
        advance(world, state, ctl)
        t4 = time.perf_counter()
        stages["neighbours"].append(t1 - t0)
        stages["gather"].append(t2 - t1)
        stages["rows + solve"].append(t3 - t2)
        stages["rest of the step"].append(max((t4 - t3) - (t3 - t0), 0.0))
    return {k: float(np.median(v)) * 1e3 for k, v in stages.items()}, _effort(obs, ctl)


def crowd_bench(ns: tuple[int, ...] = (1000, 10000), repeat: int = 3) -> dict[str, Any]:
    """Per-step ms of the dense crowd for each N, ours and ORCA's, the split and the growth exponents."""
    from .peers import available, simulate_orca

    ctl = Controller("adaptive", preset("roundabout").replace(sensing_radius=3.0, u_max=10.0))
    out: dict[str, Any] = {"orca": available()}
    for n in ns:
        sc = crowd(n)
        simulate(sc, ctl, steps=2)  # warm-up
        row: dict[str, Any] = {"ours_ms": _per_step(lambda k, sc=sc: simulate(sc, ctl, steps=k), repeat) * 1e3}
        row["orca_ms"] = (_per_step(lambda k, sc=sc: simulate_orca(sc, steps=k), repeat) * 1e3 if out["orca"]
                          else None)
        row["split_ms"], row["effort"] = _split(sc, ctl)
        row["metrics_ms_per_step"] = _metrics_cost(sc, ctl)
        obs_k = sensed(sc.starts, sc.radii, 3.0)[0]
        row["neighbours_mean"] = float((obs_k >= 0).sum(axis=1).mean())
        out[str(n)] = row
    if len(ns) >= 2:
        for who in ("ours_ms", "orca_ms"):
            t = [out[str(n)][who] for n in ns]
            if all(v is not None for v in t):
                out[f"exponent_{who[:-3]}"] = float(np.polyfit(np.log(ns), np.log(t), 1)[0])
    return out


def format_crowd(res: dict[str, Any]) -> list[str]:
    """The report's lines for :func:`crowd_bench`'s result."""
    lines = ["", "Dense crowd (jittered grid, spacing 1.7, r = 0.5, goals permuted, sensing radius 3, adaptive), "
             "per step from a 45-step minus a 5-step run (recorder included), median ms:",
             "| N | neighbours (mean) | deadlock-cbf | ORCA (RVO2) | ratio | split: neighbours / gather / "
             "rows + solve / rest |", "|---|---|---|---|---|---|"]
    for key, row in res.items():
        if not key.isdigit():
            continue
        s = row["split_ms"]
        orca = "skipped (pip install 'deadlock-cbf[peers]')" if row["orca_ms"] is None else f"{row['orca_ms']:.2f}"
        ratio = "–" if row["orca_ms"] is None else f"{row['ours_ms'] / row['orca_ms']:.2f}×"
        lines.append(f"| {key} | {row['neighbours_mean']:.1f} | {row['ours_ms']:.2f} | {orca} | {ratio} | "
                     f"{s['neighbours']:.2f} / {s['gather']:.2f} / {s['rows + solve']:.2f} / "
                     f"{s['rest of the step']:.2f} |")
    for who in ("ours", "orca"):
        if f"exponent_{who}" in res:
            lines.append(f"\nGrowth exponent, {who}: {res[f'exponent_{who}']:.2f}")
    lines += ["", "The QPs at the 45th step, per agent (mean / max); the recorder (a simulate step minus the stages "
              "above: recording, bookkeeping) and compute_metrics per recorded step:",
              "| N | active rows | active barrier rows (mean) | active-set iterations | recorder ms/step | "
              "metrics ms/step | metrics µs per agent-step |", "|---|---|---|---|---|---|---|"]
    for key, row in res.items():
        if key.isdigit():
            e, mt = row["effort"], row["metrics_ms_per_step"]
            recorder = max(row["ours_ms"] - sum(row["split_ms"].values()), 0.0)  # the run's step minus its stages
            lines.append(f"| {key} | {e['active_rows_mean']:.2f} / {e['active_rows_max']} | "
                         f"{e['active_barriers_mean']:.2f} | {e['iterations_mean']:.2f} / {e['iterations_max']} | "
                         f"{recorder:.2f} | {mt:.3f} | {1e3 * mt / int(key):.2f} |")
    return lines
