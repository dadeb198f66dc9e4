"""Seeded scenario classes beyond the paper: gaps, corridors, intersections, dense and mixed crowds, platoons, 3D.

Every generator is ``(n, seed) -> Scenario``: the seed draws a new instance of the class (jittered positions, random
crowds), so that an evaluation covers the class, not one arrangement.  Lengths are in agent radii (r = 1 unless
mixed); walls are rows of overlapping static discs (radius 0.5, spaced 0.6), the only obstacle shape of the
library.  dt = 0.05 s.  Agents sense what is within 6 radii (walls are many discs) and their speed is bounded by
u_max = 8 per axis, which that sensing radius needs (deadlock_cbf.checks): both are scenario ``params``.
"""

from __future__ import annotations

import numpy as np

from .errors import ScenarioError
from .reachability import unreachable_goals
from .scenarios import Scenario

__all__ = ["gap", "corridor", "bent_corridor", "intersection", "dense_crowd", "mixed_crowd", "mixed_circle", "platoons",
           "crowd_3d", "fence", "obstacle_field", "wall"]

WALL_R = 0.5  #: radius of a wall disc
WALL_STEP = 0.6  #: spacing of wall discs along a wall
#: the scenario parameters of every class (sensing radius [length], speed bound [length/s])
PARAMS = {"sensing_radius": 6.0, "u_max": 8.0}
_DRAWS = 100  #: draws of an obstacle field before giving up on one with every goal reachable


def wall(a: np.ndarray | list[float], b: np.ndarray | list[float]) -> np.ndarray:
    """Centres (M, 2) of the discs of a straight wall from a to b."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    count = max(2, int(np.ceil(np.linalg.norm(b - a) / WALL_STEP)) + 1)
    return a + np.linspace(0.0, 1.0, count)[:, None] * (b - a)


def _walls(*segments: tuple[np.ndarray | list[float], np.ndarray | list[float]]) -> tuple[np.ndarray, np.ndarray]:
    x = np.concatenate([wall(a, b) for a, b in segments])
    return x, np.full(len(x), WALL_R)


def _rng(seed: int | None) -> np.random.Generator:
    return np.random.default_rng(0 if seed is None else seed)


def _column(n: int, x: float, rng: np.random.Generator, spacing: float = 2.6, direction: float = -1.0,
            width: float = 2.0) -> np.ndarray:
    """n points in a queue starting at x and extending in ``direction``, jittered across a lane of ``width``."""
    k = np.arange(n)
    return np.stack([x + direction * spacing * k, rng.uniform(-width / 2, width / 2, n)], axis=1)


def _queue_goals(starts: np.ndarray, shift: float, rng: np.random.Generator, width: float) -> np.ndarray:
    """Goals of a queue moved ``shift`` along x, order kept (the front agent goes farthest), lanes re-drawn."""
    goals = starts.copy()
    goals[:, 0] = starts[::-1, 0] + shift
    goals[:, 0] = np.sort(goals[:, 0])[::-1] if shift > 0 else np.sort(goals[:, 0])
    goals[:, 1] = rng.uniform(-width / 2, width / 2, len(starts))
    return goals


def _opposing(name: str, n: int, seed: int | None, walls: list, x0: float, shift: float, width: float,
              description: str) -> Scenario:
    """Two queues facing each other along x (starting at ∓x0, lanes ``width`` wide), each going ``shift`` across."""
    rng = _rng(seed)
    ox, orad = _walls(*walls)
    first, second = (n + 1) // 2, n // 2
    a = _column(first, -x0, rng, direction=-1.0, width=width)
    b = _column(second, x0, rng, direction=1.0, width=width)
    goals = np.concatenate([_queue_goals(a, shift, rng, width), _queue_goals(b, -shift, rng, width)])
    return Scenario(name=name, starts=np.concatenate([a, b]), goals=goals, radii=np.ones(n), obstacles_x=ox,
                    obstacles_r=orad, steps=3000, params=dict(PARAMS), description=description)


def gap(n: int, seed: int | None = None) -> Scenario:
    """A wall with a gap that fits one agent at a time (width 2.6 for discs of radius 1), agents from both sides."""
    if n < 1:
        raise ScenarioError("gap needs at least one agent")
    half = 1.3 + WALL_R
    return _opposing("gap", n, seed, [([0.0, half], [0.0, 16.0]), ([0.0, -half], [0.0, -16.0])], 5.0,
                     10.0 + 2.6 * ((n + 1) // 2 - 1), 2.0,
                     f"{n} agents through a one-agent gap in a wall, from both sides")


def corridor(n: int, seed: int | None = None) -> Scenario:
    """Two-way traffic in a straight corridor of width 5.2 (room for two discs of radius 1 side by side)."""
    w = 2.6 + WALL_R
    return _opposing("corridor", n, seed, [([-25.0, w], [25.0, w]), ([-25.0, -w], [25.0, -w])], 8.0, 28.0, 3.0,
                     f"{n} agents, two-way traffic in a corridor two agents wide")


def bent_corridor(n: int, seed: int | None = None) -> Scenario:
    """Two-way traffic round a right-angle bend of a corridor of width 5.2 (east leg, then north leg)."""
    rng = _rng(seed)
    w = 2.6 + WALL_R
    ox, orad = _walls(([-25.0, w], [-w, w]), ([-w, w], [-w, 25.0]),          # inner corner
                      ([-25.0, -w], [w, -w]), ([w, -w], [w, 25.0]))          # outer corner
    a, b = (n + 1) // 2, n // 2
    east = _column(a, -8.0, rng, width=3.0)                                  # along the east leg, then up
    north = _column(b, 8.0, rng, direction=1.0, width=3.0)[:, ::-1]          # down the north leg, then west
    goals_a = _column(a, 20.0, rng, direction=-1.0, width=3.0)[:, ::-1]
    goals_b = _column(b, -20.0, rng, direction=1.0, width=3.0)
    starts = np.concatenate([east, north])
    goals = np.concatenate([goals_a, goals_b])  # the front of each queue goes farthest: no one overtakes
    return Scenario(name="bent-corridor", starts=starts, goals=goals, radii=np.ones(n), obstacles_x=ox,
                    obstacles_r=orad, steps=3000, params=dict(PARAMS),
                    description=f"{n} agents, two-way traffic round a bend")


def intersection(n: int, seed: int | None = None) -> Scenario:
    """A four-way intersection of corridors of width 5.2; n/4 agents per arm (n a multiple of 4) go straight."""
    if n < 4 or n % 4:
        raise ScenarioError(f"intersection needs a multiple of 4 agents (one group per arm). Got {n}")
    rng = _rng(seed)
    w, far, m = 2.6 + WALL_R, 25.0, n // 4
    segments = []
    for sx, sy in ((1, 1), (1, -1), (-1, 1), (-1, -1)):  # the four corners, two walls each
        segments += [([sx * w, sy * w], [sx * far, sy * w]), ([sx * w, sy * w], [sx * w, sy * far])]
    ox, orad = _walls(*segments)
    starts, goals = [], []
    for angle in (0.0, 0.5 * np.pi, np.pi, 1.5 * np.pi):
        R = np.array([[np.cos(angle), -np.sin(angle)], [np.sin(angle), np.cos(angle)]])
        arm = _column(m, -8.0, rng, width=0.6) - [0.0, 1.2]  # keeping to the right of its arm
        starts.append(arm @ R.T)
        g = _queue_goals(arm, 16.0 + 2.6 * (m - 1), rng, 0.6) - [0.0, 1.2]  # across, still keeping right
        goals.append(g @ R.T)
    return Scenario(name="intersection", starts=np.concatenate(starts), goals=np.concatenate(goals),
                    radii=np.ones(n), obstacles_x=ox, obstacles_r=orad, steps=3000, params=dict(PARAMS),
                    description=f"a four-way intersection, {m} agents per arm going straight across")


def _scatter(rng: np.random.Generator, radii: np.ndarray, side: float, d: int, gap: float = 0.2,
             box: np.ndarray | None = None, avoid: tuple[np.ndarray, np.ndarray] | None = None) -> np.ndarray:
    """Non-overlapping centres (N, d) for discs of ``radii`` in a cube of ``side`` (or a box of sides ``box``),
    clear of the discs ``avoid`` = (centres, radii) by ``gap`` (rejection sampling)."""
    pts = np.empty((len(radii), d))
    half = np.full(d, side / 2) if box is None else np.asarray(box) / 2
    for i, r in enumerate(radii):
        for _ in range(20000):
            p = rng.uniform(-half + r, half - r)
            if avoid is not None and np.any(np.linalg.norm(avoid[0] - p, axis=1) < avoid[1] + r + gap):
                continue
            if i == 0 or np.all(np.linalg.norm(pts[:i] - p, axis=1) > radii[:i] + r + gap):
                pts[i] = p
                break
        else:
            raise ScenarioError(f"could not place {len(radii)} agents in a box of side {side:.1f}; lower the density")
    return pts


def _crowd(name: str, radii: np.ndarray, fraction: float, seed: int | None, d: int = 2) -> Scenario:
    rng = _rng(seed)
    volume = np.sum(np.pi * radii**2) if d == 2 else np.sum(4.0 / 3.0 * np.pi * radii**3)
    side = float((volume / fraction) ** (1.0 / d))
    return Scenario(name=name, starts=_scatter(rng, radii, side, d), goals=_scatter(rng, radii, side, d),
                    radii=radii, steps=3000, params=dict(PARAMS),
                    description=f"{len(radii)} agents, random starts and goals, {100 * fraction:.0f} % "
                                f"{'area' if d == 2 else 'volume'} fraction")


def dense_crowd(n: int, seed: int | None = None, fraction: float = 0.2) -> Scenario:
    """A random crowd of discs of radius 1 at an area fraction of 20 % (random starts and goals)."""
    return _crowd("dense-crowd", np.ones(n), fraction, seed)


def mixed_crowd(n: int, seed: int | None = None) -> Scenario:
    """A random crowd of radii 0.4–1.0 at an area fraction of 15 %."""
    return _crowd("mixed-crowd", _rng(None if seed is None else seed + 7).uniform(0.4, 1.0, n), 0.15, seed)


def mixed_circle(n: int, seed: int | None = None) -> Scenario:
    """A circle swap with mixed radii: N agents of radii 0.4–1.0 evenly on a circle, each bound for the antipodal
    point.  The seed draws the radii and the ring's rotation; the circle's radius is the circle swap's max(10, N),
    and at least 1.25/sin(π/N), so that two discs of the largest radius fit side by side on it with a gap of half a
    radius."""
    if n < 2:
        raise ScenarioError(f"mixed-circle needs at least 2 agents. Got --agents {n}")
    rng = _rng(seed)
    radii = rng.uniform(0.4, 1.0, n)
    ring = max(10.0, float(n), 1.25 / np.sin(np.pi / n))
    angle = rng.uniform(0.0, 2.0 * np.pi) + 2.0 * np.pi * np.arange(n) / n
    starts = ring * np.stack([np.cos(angle), np.sin(angle)], axis=1)
    return Scenario(name="mixed-circle", starts=starts, goals=-starts, radii=radii, steps=3000, params=dict(PARAMS),
                    description=f"{n} agents of radii 0.4-1.0 on a circle of radius {ring:.1f}, antipodal goals")


def crowd_3d(n: int, seed: int | None = None) -> Scenario:
    """A random 3D crowd of spheres of radius 1 at a volume fraction of 5 %."""
    return _crowd("crowd-3d", np.ones(n), 0.05, seed, d=3)


def platoons(n: int, seed: int | None = None) -> Scenario:
    """Two square platoons (n/2 each, spacing 3) crossing at right angles."""
    if n < 2 or n % 2:
        raise ScenarioError(f"platoons needs an even number of agents. Got {n}")
    rng = _rng(seed)
    m = n // 2
    k = int(np.ceil(np.sqrt(m)))
    grid = (np.stack(np.meshgrid(np.arange(k), np.arange(k)), -1).reshape(-1, 2)[:m] - (k - 1) / 2) * 3.0
    grid = grid + rng.uniform(-0.2, 0.2, grid.shape)
    a = grid + [-12.0 - 1.5 * k, 0.0]
    b = grid + [0.0, -12.0 - 1.5 * k]
    starts = np.concatenate([a, b])
    goals = np.concatenate([a * [-1, 1], b * [1, -1]])
    return Scenario(name="platoons", starts=starts, goals=goals, radii=np.ones(n), steps=3000, params=dict(PARAMS),
                    description=f"two platoons of {m} crossing at right angles")


def fence(n: int, seed: int | None = None) -> Scenario:
    """A long wall (x = 0, from y = −30 to y = 4) with the way round its top end only: n/2 agents on each side, every
    goal on the other side below the wall's end — behind the wall, where the straight-line CLF stops."""
    if n < 2 or n % 2:
        raise ScenarioError(f"fence needs an even number of agents (half on each side). Got {n}")
    rng = _rng(seed)
    ox, orad = _walls(([0.0, -30.0], [0.0, 4.0]))
    m = n // 2
    box = np.array([12.0, 16.0])
    left = _scatter(rng, np.ones(m), 1.0, 2, box=box) + [-9.0, -6.0]
    right = _scatter(rng, np.ones(m), 1.0, 2, box=box) + [9.0, -6.0]
    goals_l = _scatter(rng, np.ones(m), 1.0, 2, box=box) + [9.0, -6.0]
    goals_r = _scatter(rng, np.ones(m), 1.0, 2, box=box) + [-9.0, -6.0]
    return Scenario(name="fence", starts=np.concatenate([left, right]), goals=np.concatenate([goals_l, goals_r]),
                    radii=np.ones(n), obstacles_x=ox, obstacles_r=orad, steps=3000, params=dict(PARAMS),
                    description=f"{n} agents swapping sides of a long wall, round its one end")


def obstacle_field(n: int, seed: int | None = None) -> Scenario:
    """Random starts and goals among random obstacles: posts of radius 0.5–1.5 and short walls (length 4–10,
    any orientation) in a square holding the agents at a 10 % area fraction.  An instance that seals some agent's
    goal off from its start (a pocket whose every way in is narrower than the agent, :mod:`deadlock_cbf.reachability`)
    is drawn again from the same generator: no controller could solve it (a field for more than about 250 agents,
    over 4·10⁶ cells of 0.05 radii, is not checked)."""
    rng = _rng(seed)
    side = float(np.sqrt(n * np.pi / 0.10))
    for _ in range(_DRAWS):
        walls_ = []
        for _ in range(max(1, n // 6)):
            a = rng.uniform(-side / 2, side / 2, 2)
            angle, length = rng.uniform(0, np.pi), rng.uniform(4.0, 10.0)
            walls_.append((a, a + length * np.array([np.cos(angle), np.sin(angle)])))
        wx, wr = _walls(*walls_)
        posts = rng.uniform(-side / 2, side / 2, (max(1, n // 3), 2))
        prad = rng.uniform(0.5, 1.5, len(posts))
        ox, orad = np.concatenate([wx, posts]), np.concatenate([wr, prad])
        starts = _scatter(rng, np.ones(n), side, 2, avoid=(ox, orad))
        goals = _scatter(rng, np.ones(n), side, 2, avoid=(ox, orad))
        sealed = unreachable_goals(starts, goals, np.ones(n), ox, orad)
        if sealed is None or len(sealed) == 0:  # None: a field too large to check
            break
    else:
        raise ScenarioError(f"obstacle-field: no instance of {n} agents with every goal reachable in {_DRAWS} draws "
                            f"(seed {seed}); use fewer agents")
    return Scenario(name="obstacle-field", starts=starts, goals=goals, radii=np.ones(n), obstacles_x=ox,
                    obstacles_r=orad, steps=3000, params=dict(PARAMS),
                    description=f"{n} agents, random starts and goals among posts and short walls")
