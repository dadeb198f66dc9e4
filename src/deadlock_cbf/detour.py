"""Detours: an agent that has waited long re-plans its route round the agents at rest beside it.

The route of :mod:`deadlock_cbf.routing` is planned once, on the static map; other agents are not on it, and the
local rules of the default formulation (the rotation, making room, the yield) resolve what they block.  Where those
rules settle in a hold — a travelling agent pressed between a post and a neighbour parked at its goal, the gap
between them narrower than its diameter; a jam at one door of two — the agent stays there.  The detour is the
way out that only a plan sees: an agent i that has been waiting (its broadcast ``waiting_i`` above WAITING) for a
net time of τ_d/γ seconds (``detour_after`` = τ_d; the clock runs up while it waits and down while it does not)
plans its route anew on the map of

* its static map — every obstacle on it, posts too (the route's map keeps only walls: ``routing.walls``), and
* the agents it senses at rest (broadcast speed ‖ū_j‖ < νγr_j, the stall speed) whose surfaces lie within LOCAL
  radii r_i of its own,

a gap between two of them too narrow for its disc closed as on the route's map. It then steers to that plan's
routed goal instead of the route's, until its clock runs up again (it plans anew, from what it senses then), one of
the agents it planned round leaves its place while it is beside that place (it plans anew at once: the gap that
agent held may be open), or it is within one radius of its goal. Where no such plan reaches it — no agent at rest
beside it, its goal sealed from it by them (no cell the plan reaches within REACH radii of it, or one of them on
the goal itself) — it keeps its route. Each agent plans alone from what it senses (decentralized, as the route);
the simulator and :class:`~deadlock_cbf.agent.Agent` share these functions. Queues at a gap, where the only way is
through the gap, keep their route (the gap's occupant closes the plan), and an agent that moves along its route
never waits long enough to plan (docs/formulation.md, *Detours*; docs/liveness.md).

Shapes: agent axis first (x (N, d)), lengths in the scenario's unit, times in seconds.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from .observation import ObservationBatch
from .routing import Router

__all__ = ["WAITING", "LOCAL", "REACH", "LEFT", "Detour", "tick", "at_rest", "plan", "left", "detoured", "step"]

Array = NDArray[np.float64]

#: an agent counts as waiting for the detour's clock while its broadcast ``waiting`` exceeds this
WAITING = 0.5
#: [radii r_i] the agents at rest whose surfaces lie within this of agent i's go on its detour's map
LOCAL = 4.0
#: [radii r_i] a plan reaches agent i where a cell it reaches lies within this of the agent's: it may stand in the
#: mouth of a gap its map closes, within the filler's clearance (≤ 1.5 r_i: routing's way out)
REACH = 2.0
#: [radii r_j] an agent a detour planned round has left its place where no sensed agent's centre lies within this
LEFT = 1.0


@dataclass(frozen=True)
class Detour:
    """An agent's detour: the route of its plan and the agents at rest it planned round, their centres
    ``held_x`` (B, d) and radii ``held_r`` (B,) as sensed when it planned."""

    router: Router
    held_x: Array
    held_r: Array

    def goals(self, x: Array) -> Array:
        """The plan's routed goal (1, d) at x (1, d): :meth:`Router.goals`."""
        return self.router.goals(x)

    def reaches(self, x: Array, within: float = 0.0) -> bool:
        """Whether the plan reaches x (d,): :meth:`Router.reaches`."""
        return self.router.reaches(x, within)


def tick(clock: Array, waiting: Array, dt: float, after: float) -> tuple[Array, NDArray[np.bool_]]:
    """The detour clocks (N,) [s] one step of ``dt`` [s] on — up by dt where waiting (N,) > WAITING, down by dt (to
    0 at least) elsewhere — and which agents plan now (clock ≥ ``after`` [s]; their clocks restart at 0)."""
    clock = np.maximum(clock + np.where(np.asarray(waiting) > WAITING, dt, -dt), 0.0)
    due = clock >= after
    clock[due] = 0.0
    return clock, due


def at_rest(obs: ObservationBatch, i: int, gamma: float, stall_speed: float) -> NDArray[np.bool_]:
    """Which sensed slots (K,) of agent i are agents at rest beside it: an agent (not an obstacle or a pressed
    neighbour), broadcast speed below the stall speed ν γ r_j, its surface within LOCAL r_i of agent i's."""
    agents = obs.mask[i] & ~obs.other_static[i]
    speed = np.linalg.norm(obs.other_u[i], axis=1)
    gap = np.linalg.norm(obs.other_x[i] - obs.x[i], axis=1) - obs.other_radius[i] - obs.radius[i]
    return agents & (speed < stall_speed * gamma * obs.other_radius[i]) & (gap < LOCAL * obs.radius[i])


def plan(obs: ObservationBatch, i: int, goal: Array, map_x: Array, map_r: Array, gamma: float,
         stall_speed: float) -> Detour | None:
    """Agent i's detour (module docstring): the route to ``goal`` (d,) on its static map (centres (M, d), radii
    (M,)) with the agents at rest beside it (:func:`at_rest`), or None where it has none or the plan does not reach
    its position."""
    rest = at_rest(obs, i, gamma, stall_speed)
    goal = np.asarray(goal, dtype=float)
    if not rest.any():
        return None
    ox = np.concatenate([np.asarray(map_x, dtype=float).reshape(-1, obs.dim), obs.other_x[i][rest]])
    orad = np.concatenate([np.asarray(map_r, dtype=float).reshape(-1), obs.other_radius[i][rest]])
    x = obs.x[i]
    try:
        router = Router(goal[None], obs.radius[i:i + 1], ox, orad, x[None], posts=True, sealed=True)
    except ValueError:  # the goal sealed by the agents at rest (no zero level set for the fast marching)
        return None
    if not router.reaches(x, REACH * obs.radius[i]):
        return None
    return Detour(router, obs.other_x[i][rest].copy(), obs.other_radius[i][rest].copy())


def left(obs: ObservationBatch, i: int, detour: Detour) -> bool:
    """Whether an agent that agent i's ``detour`` planned round has left its place while agent i is beside it: the
    place (its centre then) within LOCAL r_i of agent i's surface (within sight, as when it planned) and no sensed
    agent's centre within LEFT r_j of it."""
    near = (np.linalg.norm(detour.held_x - obs.x[i], axis=1) - detour.held_r - obs.radius[i]
            < LOCAL * obs.radius[i])
    if not near.any():
        return False
    others = obs.other_x[i][obs.mask[i] & ~obs.other_static[i]]
    for centre, radius in zip(detour.held_x[near], detour.held_r[near]):
        if not len(others) or np.min(np.linalg.norm(others - centre, axis=1)) > LEFT * radius:
            return True
    return False


def detoured(goals: Array, x: Array, detours: tuple[Detour | None, ...]) -> Array:
    """The goals (N, d) agents at x (N, d) steer to: the routed ``goals`` (N, d), those of the agents with a detour
    (``detours``: N entries, or none at all) its routed goal instead."""
    if not any(d is not None for d in detours):
        return goals
    out = np.array(goals, dtype=float)
    for i, router in enumerate(detours):
        if router is not None:
            out[i] = router.goals(x[i:i + 1])[0]
    return out


def step(clock: Array, detours: tuple[Detour | None, ...], obs: ObservationBatch, waiting: Array | None,
         goals: Array, map_of: Callable[[int], tuple[Array, Array]], dt: float, after: float, gamma: float,
         stall_speed: float) -> tuple[Array, tuple[Detour | None, ...]]:
    """The detour clocks (N,) and detours (N entries, or none at all) after one step of ``dt`` [s]: each agent's
    clock ticks by its own ``waiting`` (N,), a due agent plans anew (:func:`plan`, its goal of ``goals`` (N, d)
    on ``map_of(i)``, its static map), so does one beside a place an agent it planned round has left
    (:func:`left`), and an agent within one radius of its goal drops its detour.  ``obs``: what
    each agent senses this step (``waiting`` None: a formulation without the signal, no clock); ``after`` [s] =
    τ_d/γ."""
    if waiting is None:
        return clock, detours
    clock, due = tick(clock, waiting, dt, after)
    if not detours and not due.any():  # the common step: nothing to plan, no detour to end (O(N) array work only)
        return clock, ()
    out: list[Detour | None] = list(detours) if detours else [None] * len(clock)
    replan = set(np.flatnonzero(due).tolist())  # the due agents and those whose plan's premise is gone
    replan.update(k for k, held in enumerate(out) if held is not None and left(obs, k, held))
    for k in sorted(replan):
        out[k] = plan(obs, k, goals[k], *map_of(k), gamma, stall_speed)
    for i in [i for i, d in enumerate(out) if d is not None]:
        if np.linalg.norm(obs.x[i] - goals[i]) < obs.radius[i]:
            out[i] = None
    return clock, tuple(out) if any(r is not None for r in out) else ()
