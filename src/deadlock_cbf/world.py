"""The world a simulation steps: what the dynamics need of one scenario, or of several batched together.

Goals, controller radii, the static obstacles and the movers, the robot limits, a nominal controller (the safety
filter's) and the agents' routes round the static obstacles (``route: geodesic``) — built once per run by
:meth:`World.of` and read by :func:`deadlock_cbf.simulator.advance` every step.

Shapes: agent axis first (goals (N, d), obstacles (M, d)), lengths in the scenario's unit.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from .detour import Detour, detoured
from .errors import ScenarioError
from .limits import Limits
from .movers import Mover, movers_at
from .nominal import Nominal, nominal_from
from .routing import Router
from .scenarios import Scenario

__all__ = ["World"]

Array = NDArray[np.float64]


@dataclass(frozen=True)
class World:
    """What the dynamics need of one scenario, or of several independent ones batched together.

    Agents (and obstacles) carry a group label when several scenarios share the batch: an agent senses only its
    own group, so every scenario evolves exactly as if simulated alone.
    """

    goals: Array  #: (N, d)
    radii: Array  #: (N,) controller radii (body + l for unicycles)
    obstacles_x: Array  #: (M, d)
    obstacles_r: Array  #: (M,)
    dt: float
    dynamics: str
    projection_distance: float
    unicycle_mapping: str
    groups: NDArray[np.int_] | None = None  #: (N,) scenario of each agent, None for one scenario
    obstacle_groups: NDArray[np.int_] | None = None  #: (M,)
    limits: Limits | None = None  #: the agents' robot limits, or None
    movers: tuple[Mover, ...] = ()  #: the uncommanded agents (sensed as moving obstacles)
    mover_groups: NDArray[np.int_] | None = None  #: (P,)
    nominal: Nominal | None = None  #: a nominal controller: commands come from the safety filter
    router: Router | None = None  #: the agents' routes round the static obstacles (``route: geodesic``), or None

    def routed_goals(self, x: Array, detours: tuple[Detour | None, ...] = ()) -> Array:
        """The goals (N, d) the controllers steer to at positions x (N, d): :mod:`deadlock_cbf.routing`, and for
        the agents with a detour (``detours``) :mod:`deadlock_cbf.detour`."""
        return detoured(self.goals if self.router is None else self.router.goals(x), x, detours)

    def static_map(self, i: int) -> tuple[Array, Array]:
        """Agent i's static map: the obstacles (centres (M, d), radii (M,)) of its scenario."""
        if self.groups is None or self.obstacle_groups is None:
            return self.obstacles_x, self.obstacles_r
        own = self.obstacle_groups == self.groups[i]
        return self.obstacles_x[own], self.obstacles_r[own]

    def obstacles_at(self, t: float) -> tuple[Array, Array, Array, NDArray[np.int_] | None]:
        """Static obstacles and movers at time ``t``: centres (M + P, d), radii, velocities, groups."""
        if not self.movers:
            return self.obstacles_x, self.obstacles_r, np.zeros_like(self.obstacles_x), self.obstacle_groups
        mx, mr, mu = movers_at(self.movers, t, self.goals.shape[1])
        groups = None if self.groups is None else np.concatenate([self.obstacle_groups, self.mover_groups])
        return (np.concatenate([self.obstacles_x, mx]), np.concatenate([self.obstacles_r, mr]),
                np.concatenate([np.zeros_like(self.obstacles_x), mu]), groups)

    @classmethod
    def of(cls, scenarios: Sequence[Scenario], route: str = "none") -> World:
        """The world of one scenario, or of several that share dt, dimension and dynamics; ``route``: the
        controller's ``route`` parameter (``geodesic``: the agents route round the static obstacles)."""
        first = scenarios[0]
        same = ("dt", "dynamics", "projection_distance", "unicycle_mapping", "dim", "nominal")
        for sc in scenarios[1:]:
            for attr in same:
                if getattr(sc, attr) != getattr(first, attr):
                    raise ScenarioError(f"scenarios simulated together must share {attr}: {first.name!r} has "
                                        f"{getattr(first, attr)!r}, {sc.name!r} has {getattr(sc, attr)!r}")
        many = len(scenarios) > 1
        world = cls(
            goals=np.concatenate([sc.goals for sc in scenarios]) if many else first.goals,
            radii=np.concatenate([sc.control_radii for sc in scenarios]) if many else first.control_radii,
            obstacles_x=np.concatenate([sc.obstacles_x.reshape(-1, first.dim) for sc in scenarios]),
            obstacles_r=np.concatenate([sc.obstacles_r for sc in scenarios]),
            dt=first.dt, dynamics=first.dynamics, projection_distance=first.projection_distance,
            unicycle_mapping=first.unicycle_mapping,
            groups=np.repeat(np.arange(len(scenarios)), [sc.n_agents for sc in scenarios]) if many else None,
            obstacle_groups=np.repeat(np.arange(len(scenarios)), [len(sc.obstacles_r) for sc in scenarios])
            if many else None,
            limits=_limits(scenarios),
            movers=tuple(m for sc in scenarios for m in sc.movers),
            mover_groups=np.repeat(np.arange(len(scenarios)), [len(sc.movers) for sc in scenarios]) if many else None,
            nominal=nominal_from(first.nominal, first.name),
        )
        if route == "geodesic" and len(world.obstacles_r):
            starts = np.concatenate([sc.starts for sc in scenarios])
            router = Router(world.goals, world.radii, world.obstacles_x, world.obstacles_r, starts, world.groups,
                            world.obstacle_groups, world.groups)
            world = dataclasses.replace(world, router=router if router.active else None)
        return world


def _limits(scenarios: Sequence[Scenario]) -> Limits | None:
    each = [sc.limits() for sc in scenarios]
    if all(lim is None for lim in each):
        return None
    return Limits(*(np.concatenate(parts) for parts in zip(*(
        lim if lim is not None else Limits.of([None] * sc.n_agents) for lim, sc in zip(each, scenarios)))))
