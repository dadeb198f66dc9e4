"""Built-in scenarios (``deadlock-cbf list``), in the paper's units (metres x 10, r = 2, dt = 0.05 s).

``paper-swap``, ``circle-swap`` and ``obstacle-swap`` are the paper's experiments (Section V); the others are
classic deadlock cases beyond the paper.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from . import classes, layouts
from .errors import ScenarioError
from .scenarios import Scenario

__all__ = ["BUILTINS", "builtin", "builtin_names", "MAX_AGENTS", "random_crossing"]

#: the most agents a built-in scenario is generated with (the batched step is measured up to 10 000)
MAX_AGENTS = 100_000


@dataclass(frozen=True)
class Builtin:
    """A registered scenario generator."""

    description: str
    build: Callable[..., Scenario]  #: (n) -> scenario; seeded builtins take (n, seed)
    default_agents: int
    fixed_agents: bool = False
    seeded: bool = False  #: a random problem: a seed draws a new instance (not a perturbation of one)


def _antipodal(name: str, starts: np.ndarray, r: float = 2.0, steps: int = 500, **kw: object) -> Scenario:
    return Scenario(name=name, starts=starts, goals=-starts, radii=np.full(len(starts), r), steps=steps,
                    **kw)  # type: ignore[arg-type]


def _ring(n: int, radius: float) -> np.ndarray:
    ang = np.pi - 2.0 * np.pi * np.arange(n) / n  # N = 4: (-10,0), (0,10), (10,0), (0,-10)
    pts = radius * np.stack([np.cos(ang), np.sin(ang)], axis=1)
    return np.where(np.abs(pts) < 1e-12, 0.0, pts)


def _paper_swap(n: int) -> Scenario:
    return _antipodal("paper-swap", _ring(4, 10.0), description="the paper's 4-agent position swap (Fig. 1-3)",
                      length_unit=0.1)  # the authors' units: metres × 10 (reference.md)


def _circle_swap(n: int) -> Scenario:
    if n < 2:
        raise ScenarioError(f"circle-swap needs at least 2 agents. Got --agents {n}")
    return _antipodal("circle-swap", _ring(n, max(10.0, float(n))),
                      description=f"{n} agents evenly on a circle of radius max(10, N), antipodal goals (Fig. 4)")


def _obstacle_swap(n: int) -> Scenario:
    starts = _ring(4, 10.0)
    heading = np.arctan2(-starts[:, 1], -starts[:, 0])
    return Scenario(
        name="obstacle-swap", starts=starts, goals=-starts, radii=np.full(4, 1.5),
        obstacles_x=np.zeros((1, 2)), obstacles_r=np.array([2.0]), steps=700, dynamics="unicycle",
        projection_distance=0.5, headings=heading, length_unit=0.1,  # metres × 10, as the authors' code
        description="the real-robot run: 4 unicycles (body 1.5, l = 0.5: control radius 2) swap around a "
                    "static obstacle of radius 2 at the centre",
    )


def _head_on(n: int) -> Scenario:
    return _antipodal("head-on", np.array([[-10.0, 0.0], [10.0, 0.0]]),
                      description="two agents exactly head-on")


def _single_obstacle(n: int) -> Scenario:
    return Scenario(name="single-obstacle", starts=np.array([[-10.0, 0.0]]), goals=np.array([[10.0, 0.0]]),
                    radii=np.array([2.0]), obstacles_x=np.zeros((1, 2)), obstacles_r=np.array([2.0]),
                    description="one agent, a static obstacle exactly between its start and its goal")


def _doorway(n: int) -> Scenario:
    ys = 5.0 * (np.arange(n) - (n - 1) / 2)
    starts = np.stack([np.full(n, -14.0), ys], axis=1)
    goals = np.stack([np.full(n, 14.0), -ys], axis=1)
    return Scenario(
        name="doorway", starts=starts, goals=goals, radii=np.full(n, 2.0),
        obstacles_x=np.array([[0.0, 10.5], [0.0, -10.5]]), obstacles_r=np.array([8.0, 8.0]), steps=800,
        description=f"{n} agents squeeze through a gap of width 5 between two obstacles, crossing sides",
    )


def _crossing(n: int) -> Scenario:
    if n < 2 or n % 2:
        raise ScenarioError(f"crossing needs an even number of agents (two equal groups), at least 2. Got --agents {n}")
    m = n // 2
    lane = 5.0 * (np.arange(m) - (m - 1) / 2)
    a = np.stack([np.full(m, -15.0), lane], axis=1)
    b = np.stack([lane, np.full(m, -15.0)], axis=1)
    starts = np.concatenate([a, b])
    goals = np.concatenate([a * [-1, 1], b * [1, -1]])
    return Scenario(name="crossing", starts=starts, goals=goals, radii=np.full(2 * m, 2.0), steps=600,
                    description=f"two groups of {m} crossing at right angles")


def _random_goals(n: int, seed: int | None = None) -> Scenario:
    rng = np.random.default_rng(12345 if seed is None else seed)
    side = 4.0 * 2.0 * np.sqrt(n) + 10.0

    def sample() -> np.ndarray:
        pts: list[np.ndarray] = []
        for _ in range(1000 * n):
            if len(pts) == n:
                break
            p = rng.uniform(-side / 2, side / 2, 2)
            if all(np.linalg.norm(p - q) > 5.0 for q in pts):
                pts.append(p)
        if len(pts) < n:
            raise ScenarioError(f"random-goals could not place {n} agents")
        return np.array(pts)

    return Scenario(name="random-goals", starts=sample(), goals=sample(), radii=np.full(n, 2.0), steps=600,
                    description=f"{n} agents with random starts and goals in a {side:.0f}-wide box (fixed draw)")


def _far_lanes(n: int) -> Scenario:
    ys = 20.0 * (np.arange(n) - (n - 1) / 2)
    starts = np.stack([np.full(n, -10.0), ys], axis=1)
    goals = np.stack([np.full(n, 10.0), ys], axis=1)
    return Scenario(name="far-lanes", starts=starts, goals=goals, radii=np.full(n, 2.0), steps=300,
                    description=f"{n} agents in parallel lanes 20 apart: nothing to avoid, should go straight")


def _sphere_swap(n: int) -> Scenario:
    if n == 6:
        pts = 10.0 * np.concatenate([np.eye(3), -np.eye(3)])
    else:
        k = np.arange(n) + 0.5
        phi = np.arccos(1 - 2 * k / n)
        th = np.pi * (1 + 5**0.5) * k
        pts = max(10.0, 3.0 * np.sqrt(n)) * np.stack(
            [np.cos(th) * np.sin(phi), np.sin(th) * np.sin(phi), np.cos(phi)], axis=1)
    return _antipodal("sphere-swap", pts, description=f"{n} agents on a sphere swap antipodally (3D)")


BUILTINS: dict[str, Builtin] = {
    "paper-swap": Builtin("the paper's 4-agent position swap (Fig. 1-3)", _paper_swap, 4, fixed_agents=True),
    "circle-swap": Builtin("N agents evenly on a circle, antipodal goals (Fig. 4)", _circle_swap, 4),
    "obstacle-swap": Builtin("4 unicycles swap around a static obstacle (the real-robot run)", _obstacle_swap,
                             4, fixed_agents=True),
    "head-on": Builtin("two agents exactly head-on", _head_on, 2, fixed_agents=True),
    "single-obstacle": Builtin("one agent, an obstacle exactly on its straight path", _single_obstacle, 1,
                               fixed_agents=True),
    "doorway": Builtin("N agents squeeze through a narrow gap between two obstacles", _doorway, 3),
    "crossing": Builtin("two groups crossing at right angles (N = 2m)", _crossing, 6),
    "random-goals": Builtin("N agents, random starts and goals in a box (--seed draws a new problem)", _random_goals,
                            8, seeded=True),
    "far-lanes": Builtin("N agents in far-apart parallel lanes (should go straight)", _far_lanes, 2),
    "sphere-swap": Builtin("N agents on a sphere swap antipodally (3D)", _sphere_swap, 6),
    # seeded classes (deadlock_cbf.classes): --seed draws a new instance
    "gap": Builtin("N agents through a one-agent gap in a wall, from both sides", classes.gap, 4, seeded=True),
    "corridor": Builtin("two-way traffic in a corridor two agents wide", classes.corridor, 8, seeded=True),
    "bent-corridor": Builtin("two-way traffic round a right-angle bend", classes.bent_corridor, 8, seeded=True),
    "intersection": Builtin("four-way intersection, N/4 per arm going straight", classes.intersection, 12,
                            seeded=True),
    "dense-crowd": Builtin("random starts and goals at 20 % area fraction", classes.dense_crowd, 60, seeded=True),
    "mixed-crowd": Builtin("random crowd of radii 0.4-1.0 at 15 % area fraction", classes.mixed_crowd, 40,
                           seeded=True),
    "mixed-circle": Builtin("a circle swap with radii 0.4-1.0, antipodal goals", classes.mixed_circle, 8,
                            seeded=True),
    "platoons": Builtin("two square platoons crossing at right angles", classes.platoons, 18, seeded=True),
    "fence": Builtin("N agents swapping sides of a long wall, round its one end", classes.fence, 8, seeded=True),
    "obstacle-field": Builtin("random starts and goals among posts and short walls", classes.obstacle_field, 20,
                              seeded=True),
    "crowd-3d": Builtin("random 3D crowd at 5 % volume fraction", classes.crowd_3d, 30, seeded=True),
    # seeded layouts (deadlock_cbf.layouts), written after the parameters were fixed: held out from all tuning
    "t-junction": Builtin("three arms of a T-junction, each agent bound for another arm", layouts.t_junction, 12,
                          seeded=True),
    "two-rooms": Builtin("two rooms swapped through two one-agent doors", layouts.two_rooms, 12, seeded=True),
    "warehouse": Builtin("random starts and goals among warehouse aisles", layouts.warehouse, 20, seeded=True),
    "post-swap": Builtin("N agents swap antipodally round a central post", layouts.post_swap, 12, seeded=True),
    "crowd-3d-obstacles": Builtin("random 3D crowd among spherical obstacles", layouts.crowd_3d_obstacles, 20,
                                  seeded=True),
}


def random_crossing(rng: np.random.Generator, n: int, d: int = 2, unicycle: bool = False, obstacle: bool = False,
                    steps: int = 160) -> Scenario:
    """A random test scenario: n agents of radii 0.5–2 scattered in a box, each heading to roughly the antipode
    of its start (so that everyone interacts near the middle), optionally unicycles (2D) and a central obstacle."""
    radii = rng.uniform(0.5, 2.0, n)
    pts: list[np.ndarray] = []
    half = 4.0 * n ** (1.0 / d) + 4.0
    while len(pts) < n:
        p = rng.uniform(-half, half, d)
        if all(np.linalg.norm(p - q) > radii[len(pts)] + radii[k] + 0.8 for k, q in enumerate(pts)) and (
                not obstacle or np.linalg.norm(p) > radii[len(pts)] + 2.8):
            pts.append(p)
    starts = np.array(pts)
    kw: dict = {}
    if obstacle:
        kw.update(obstacles_x=np.zeros((1, d)), obstacles_r=np.array([2.0]))
    if unicycle and d == 2:
        kw.update(dynamics="unicycle", projection_distance=0.3)
    # goals: the antipodes, turned by a random rotation (distances kept: no two goals overlap)
    if d == 2:
        a = rng.uniform(-0.3, 0.3)
        R = np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
    else:
        R = np.linalg.qr(np.eye(3) + 0.3 * rng.normal(size=(3, 3)))[0]
        R *= np.sign(np.linalg.det(R))
    return Scenario(name="random-crossing", starts=starts, goals=-starts @ R.T, radii=radii, steps=steps, **kw)


def builtin_names() -> list[str]:
    return list(BUILTINS)


def builtin(name: str, n_agents: int | None = None, seed: int | None = None) -> Scenario:
    """The built-in scenario ``name`` with ``n_agents`` agents (its default when None).

    ``seed``: for a random problem (``random-goals``) a new instance; for the others a seeded trial of the fixed
    configuration (:meth:`Scenario.perturbed`: random rotation and start jitter).
    """
    if name not in BUILTINS:
        raise ScenarioError(f"unknown scenario {name!r}; built-ins are: {', '.join(BUILTINS)} (or give a YAML path)")
    entry = BUILTINS[name]
    if n_agents is not None:
        if isinstance(n_agents, bool) or not isinstance(n_agents, int) or n_agents < 1:
            raise ScenarioError(f"the number of agents must be a positive integer. Got {n_agents!r}")
        if n_agents > MAX_AGENTS:
            raise ScenarioError(f"{n_agents} agents is more than the {MAX_AGENTS} a built-in scenario may have")
        if entry.fixed_agents and n_agents != entry.default_agents:
            raise ScenarioError(f"{name} has a fixed number of agents ({entry.default_agents}). Got {n_agents}")
    n = n_agents if n_agents is not None else entry.default_agents
    if entry.seeded and seed is not None:
        if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
            raise ScenarioError(f"seed must be a non-negative integer. Got {seed!r}")
        return entry.build(n, seed)
    return entry.build(n).perturbed(seed)
