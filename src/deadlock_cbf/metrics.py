"""Metrics of a recorded run (``metrics.json``).

* ``reached``: final distance to goal ≤ the scenario's goal tolerance; ``time_to_goal``: first time [s] at which the
  distance drops to the tolerance and stays there until the end (null if never).
* ``min_separation``: minimum over time of centre distance − sum of (control) radii over all agent pairs and
  agent–obstacle pairs (rounding errors above −1e-9 read 0), and split: ``min_separation_agents`` (agent pairs),
  ``min_separation_obstacles`` (agents against obstacles and movers; null without any); ``collisions``: number of
  pairs that ever overlap by more than 1e-6.
* ``deadlocked``: not every agent arrived, and over the last window (max(20, steps/5) steps) the mean distance to
  goal fell by less than 1 % of its initial value — the agents stall (or circle) without progress.
* ``outcome``: ``"failed"`` (a collision or a non-finite state), else ``"reached"``, ``"deadlocked"``, or
  ``"timed out"`` — not every agent arrived but they were still making progress when the run ended (give it more
  steps); ``outcome_reason`` says it in words.
* ``path_ratio``: path length over straight-line start–goal distance per agent; ``zeta_switches``: number of times
  ζ_i crosses ½, summed over agents; ``zeta_switch_rate``: those crossings per agent and second of the run [1/s]
  (comparable across sizes and run lengths); ``time_zeta_high_s``: time with ζ_i > ½, averaged over agents.
* ``smoothness``: per-agent speed and turn-rate extremes, command rates, ω sign changes per second and the
  zig-zag share (:mod:`deadlock_cbf.smoothness`).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from .simulator import Trajectory
from .smoothness import command_smoothness

__all__ = ["distance_to_goal", "separations", "compute_metrics", "COLLISION_TOL"]

Array = NDArray[np.float64]
COLLISION_TOL = 1e-6


def distance_to_goal(traj: Trajectory) -> Array:
    """Distance of every agent to its goal over time (K+1, N)."""
    return np.linalg.norm(traj.x - traj.scenario.goals[None], axis=-1)


def separations(traj: Trajectory) -> tuple[float, int]:
    """(minimum over time of centre distance − radius sum over agent pairs and agent–obstacle pairs (movers
    included), number of such pairs that ever overlap by more than :data:`COLLISION_TOL`)."""
    agents, obstacles, hits = clearances(traj)
    return min(agents, obstacles), hits


def clearances(traj: Trajectory) -> tuple[float, float, int]:
    """(smallest gap between two agents, smallest gap between an agent and an obstacle or mover — inf where there
    is no such pair —, number of pairs that ever overlap by more than :data:`COLLISION_TOL`).

    Each step's candidates come from the grid search (:func:`deadlock_cbf.spatial.within_reach`): O(N·k) per
    step, never all pairs.  The reach starts at twice the largest radius (every pair with a gap up to that radius
    is found) and widens while a kind of pair (agent–agent, agent–obstacle) has none that came that close during
    the run.
    """
    from .spatial import within_reach

    sc = traj.scenario
    r = np.ascontiguousarray(sc.control_radii, dtype=float)
    ox = np.ascontiguousarray(sc.obstacles_x, dtype=float).reshape(-1, sc.dim)
    orad = np.ascontiguousarray(sc.obstacles_r, dtype=float)
    if traj.movers_x is not None:  # the uncommanded agents, where they were at each step
        orad = np.concatenate([orad, [float(m.radius) for m in sc.movers]])
    extent = float(np.ptp(traj.x.reshape(-1, sc.dim), axis=0).max()) + 2.0 * float(r.max())
    reach = 2.0 * float(r.max())
    while True:
        best, hits = [np.inf, np.inf], set()
        for step, xk in enumerate(traj.x):
            xk = np.ascontiguousarray(xk)
            ok = ox if traj.movers_x is None else np.ascontiguousarray(np.concatenate([ox, traj.movers_x[step]]))
            for centres, radii, self_search, tag in ((xk, r, True, 0), (ok, orad, False, 1)):
                if centres.shape[0] == 0 or (self_search and xk.shape[0] < 2):
                    continue
                near = within_reach(xk, centres, radii, reach, self_search)
                i_idx = np.repeat(np.arange(xk.shape[0]), near.shape[1])
                j_idx = near.ravel()
                keep = j_idx >= 0
                i_idx, j_idx = i_idx[keep], j_idx[keep]
                if i_idx.size == 0:
                    continue
                gap = np.linalg.norm(xk[i_idx] - centres[j_idx], axis=-1) - (r[i_idx] + radii[j_idx])
                best[tag] = min(best[tag], float(gap.min()))
                for i, j in zip(i_idx[gap < -COLLISION_TOL], j_idx[gap < -COLLISION_TOL]):
                    hits.add((tag, min(i, j), max(i, j)) if tag == 0 else (tag, i, j))
        present = (sc.n_agents >= 2, orad.size > 0)  # categories that have pairs at all
        if all(np.isfinite(b) or not has for b, has in zip(best, present)) or reach > extent:
            return best[0], best[1], len(hits)
        reach *= 4.0


def _time_to_goal(dist: Array, tol: float, dt: float) -> list[float | None]:
    out: list[float | None] = []
    for col in dist.T:
        outside = np.flatnonzero(col > tol)
        if outside.size == 0:
            out.append(0.0)
        elif outside[-1] == col.size - 1:
            out.append(None)
        else:
            out.append(float((outside[-1] + 1) * dt))
    return out


def compute_metrics(traj: Trajectory, **meta: Any) -> dict[str, Any]:
    """All metrics of ``traj`` as a JSON-serialisable dict; ``meta`` (preset, seed, ...) is merged in."""
    sc = traj.scenario
    dist = distance_to_goal(traj)
    tol = sc.tolerance
    reached = dist[-1] <= tol
    sep_agents, sep_obstacles, collisions = clearances(traj)
    # a rounding error of touching discs (above −1e-9) reads 0, not an overlap
    sep_agents, sep_obstacles = (0.0 if -1e-9 < v < 0.0 else v for v in (sep_agents, sep_obstacles))
    min_sep = min(sep_agents, sep_obstacles)
    mean_dist = dist.mean(axis=1)
    window = min(traj.steps, max(20, traj.steps // 5))
    progress = mean_dist[-window - 1] - mean_dist[-1]
    deadlocked = bool(not reached.all() and progress < 0.01 * max(mean_dist[0], 1e-12))
    path = np.linalg.norm(np.diff(traj.x, axis=0), axis=-1).sum(axis=0)
    straight = np.linalg.norm(sc.goals - sc.starts, axis=-1)
    high = traj.zeta > 0.5
    switches = int(np.abs(np.diff(high.astype(int), axis=0)).sum())
    out: dict[str, Any] = {
        "scenario": sc.name,
        "method": traj.method,
        **meta,
        "steps": traj.steps,
        "dt": sc.dt,
        "n_agents": sc.n_agents,
        "dim": sc.dim,
        "dynamics": sc.dynamics,
        "goal_tolerance": tol,
        "params": traj.params,
        "reached": reached.tolist(),
        "all_reached": bool(reached.all()),
        "time_to_goal": _time_to_goal(dist, tol, sc.dt),
        "final_distance": dist[-1].tolist(),
        "mean_final_distance": float(dist[-1].mean()),
        "min_separation": min_sep,
        "min_separation_agents": sep_agents if np.isfinite(sep_agents) else None,
        "min_separation_obstacles": sep_obstacles if np.isfinite(sep_obstacles) else None,
        "collisions": collisions,
        "deadlocked": deadlocked,
        **_outcome(bool(reached.all()), deadlocked, collisions, bool(np.isfinite(traj.x).all()), int(reached.sum()),
                   sc.n_agents),
        "fallbacks": int(traj.fallback.sum()),
        "path_ratio": (path / np.where(straight > 0, straight, np.nan)).tolist(),
        "zeta_switches": switches,
        "zeta_switch_rate": switches / (sc.n_agents * traj.steps * sc.dt) if traj.steps else 0.0,
        "time_zeta_high_s": float(high.sum(axis=0).mean() * sc.dt),
        "wall_time_s": traj.wall_time_s,
        "warmup_s": traj.warmup_s,
        "faults": traj.faults,
        "smoothness": command_smoothness(traj),
    }
    return _jsonable(out)


def _jsonable(value: Any) -> Any:
    if isinstance(value, dict):
        return {k: _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, float) and not np.isfinite(value):
        return None
    if isinstance(value, np.generic):
        return _jsonable(value.item())
    return value


def _outcome(reached: bool, deadlocked: bool, collisions: int, finite: bool, home: int, n: int) -> dict[str, str]:
    if collisions or not finite:
        why = f"{collisions} colliding pair(s)" if collisions else "a non-finite state"
        return {"outcome": "failed", "outcome_reason": why}
    if reached:
        return {"outcome": "reached", "outcome_reason": f"all {n} agents within the goal tolerance at the end"}
    if deadlocked:
        return {"outcome": "deadlocked", "outcome_reason": f"{home}/{n} home and no progress over the last window"}
    return {"outcome": "timed out", "outcome_reason": f"{home}/{n} home, still progressing: give it more steps"}
