"""Seeded classes of structured layouts: a T-junction, two rooms joined by two doors, warehouse aisles, a swap
round a central post, and a 3D crowd among spheres.

They were written after every parameter of the controller was fixed, and no parameter was chosen on them: they are
the held-out check that the defaults serve classes they were not tuned on (``benchmarks/layouts.yaml``,
docs/evidence/layouts).  The conventions are those of :mod:`deadlock_cbf.classes`: lengths in agent radii (r = 1),
walls rows of overlapping discs of radius 0.5, dt = 0.05 s, the classes' sensing radius and speed bound, and a
2-D instance whose some goal is sealed off from its start (:mod:`deadlock_cbf.reachability`) drawn again.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from .classes import PARAMS, WALL_R, _rng, _scatter, _walls
from .errors import ScenarioError
from .reachability import unreachable_goals
from .scenarios import Scenario

__all__ = ["t_junction", "two_rooms", "warehouse", "post_swap", "crowd_3d_obstacles"]

LANE = 2.6 + WALL_R  #: centre line to a wall disc's centre of a corridor of free width 5.2 (two discs abreast)
_DRAWS = 100  #: draws of an instance before giving up on one with every goal reachable


def _drawn(name: str, n: int, seed: int | None, draw: Callable[[np.random.Generator], tuple]) -> tuple:
    """``draw(rng) -> (starts, goals, obstacles_x, obstacles_r)`` repeated until every goal is reachable."""
    rng = _rng(seed)
    for _ in range(_DRAWS):
        starts, goals, ox, orad = draw(rng)
        sealed = unreachable_goals(starts, goals, np.ones(n), ox, orad)
        if sealed is None or len(sealed) == 0:
            return starts, goals, ox, orad
    raise ScenarioError(f"{name}: no instance of {n} agents with every goal reachable in {_DRAWS} draws "
                        f"(seed {seed}); use fewer agents")


def t_junction(n: int, seed: int | None = None) -> Scenario:
    """A corridor (along x) with a side branch (north, from x ∈ ±LANE), free width 5.2 everywhere: n/3 agents queue
    in each of the three arms, each bound for a slot in one of the other two arms (drawn), so that the streams
    cross and merge in the junction."""
    if n < 3:
        raise ScenarioError(f"t-junction needs at least 3 agents (one per arm). Got {n}")
    w, far = LANE, 30.0
    ox, orad = _walls(([-far, -w], [far, -w]), ([-far, w], [-w, w]), ([w, w], [far, w]),
                      ([-w, w], [-w, far]), ([w, w], [w, far]))
    arms = [np.array([-1.0, 0.0]), np.array([1.0, 0.0]), np.array([0.0, 1.0])]  # west, east, north

    def place(arm: int, along: np.ndarray, across: np.ndarray) -> np.ndarray:
        d = arms[arm]
        return along[:, None] * d + across[:, None] * np.array([-d[1], d[0]])

    def draw(rng: np.random.Generator) -> tuple:
        origin = np.arange(n) % 3
        target = (origin + rng.integers(1, 3, n)) % 3
        starts, goals = np.empty((n, 2)), np.empty((n, 2))
        for arm in range(3):
            out, into = np.flatnonzero(origin == arm), np.flatnonzero(target == arm)
            starts[out] = place(arm, 7.0 + 2.6 * np.arange(len(out)), rng.uniform(-1.5, 1.5, len(out)))
            goals[into] = place(arm, 7.0 + 2.6 * rng.permutation(len(into)), rng.uniform(-1.5, 1.5, len(into)))
        return starts, goals, ox, orad

    starts, goals, ox, orad = _drawn("t-junction", n, seed, draw)
    return Scenario(name="t-junction", starts=starts, goals=goals, radii=np.ones(n), obstacles_x=ox,
                    obstacles_r=orad, steps=3000, params=dict(PARAMS),
                    description=f"{n} agents crossing a T-junction of corridors two agents wide")


def two_rooms(n: int, seed: int | None = None) -> Scenario:
    """Two closed rooms (14 × 18 each) side by side, joined by two doors that fit one agent at a time (free width
    2.6, at y = ±4.5 in the wall x = 0): n/2 agents scattered in each room, each bound for a random place in the
    other."""
    if n < 2 or n % 2:
        raise ScenarioError(f"two-rooms needs an even number of agents (half in each room). Got {n}")
    half, door = 1.3 + WALL_R, 4.5
    ox, orad = _walls(([-15.0, -9.0], [15.0, -9.0]), ([-15.0, 9.0], [15.0, 9.0]),
                      ([-15.0, -9.0], [-15.0, 9.0]), ([15.0, -9.0], [15.0, 9.0]),
                      ([0.0, -9.0], [0.0, -door - half]), ([0.0, -door + half], [0.0, door - half]),
                      ([0.0, door + half], [0.0, 9.0]))
    m = n // 2
    box = np.array([14.0, 17.0])  # a room's floor inside its walls' discs

    def room(rng: np.random.Generator, centre: list[float]) -> np.ndarray:
        return _scatter(rng, np.ones(m), 1.0, 2, box=box, avoid=(ox - centre, orad)) + centre

    def draw(rng: np.random.Generator) -> tuple:
        left, right = [room(rng, [-7.5, 0.0]) for _ in range(2)], [room(rng, [7.5, 0.0]) for _ in range(2)]
        return np.concatenate([left[0], right[0]]), np.concatenate([right[1], left[1]]), ox, orad

    starts, goals, ox, orad = _drawn("two-rooms", n, seed, draw)
    return Scenario(name="two-rooms", starts=starts, goals=goals, radii=np.ones(n), obstacles_x=ox,
                    obstacles_r=orad, steps=3000, params=dict(PARAMS),
                    description=f"{n} agents swapping two rooms joined by two one-agent doors")


def warehouse(n: int, seed: int | None = None) -> Scenario:
    """Warehouse aisles: 3 × 5 shelves (walls of length 10 along x) with aisles of free width 4.6 between them (two
    agents pass with 0.6 to spare) and cross aisles of the same width; random starts and goals in the aisles and
    round the block."""
    length, pitch = 10.0, 4.6 + 2 * WALL_R
    xs = (np.arange(3) - 1) * (length + pitch)
    ys = (np.arange(5) - 2) * pitch
    ox, orad = _walls(*[([x - length / 2, y], [x + length / 2, y]) for x in xs for y in ys])
    box = np.array([3 * length + 2 * pitch + 6.0, 4 * pitch + 6.0])
    if n * np.pi > 0.15 * box.prod():
        raise ScenarioError(f"warehouse holds at most {int(0.15 * box.prod() / np.pi)} agents (15 % of its floor). "
                            f"Got {n}")

    def draw(rng: np.random.Generator) -> tuple:
        return (_scatter(rng, np.ones(n), 1.0, 2, box=box, avoid=(ox, orad)),
                _scatter(rng, np.ones(n), 1.0, 2, box=box, avoid=(ox, orad)), ox, orad)

    starts, goals, ox, orad = _drawn("warehouse", n, seed, draw)
    return Scenario(name="warehouse", starts=starts, goals=goals, radii=np.ones(n), obstacles_x=ox,
                    obstacles_r=orad, steps=3000, params=dict(PARAMS),
                    description=f"{n} agents with random starts and goals among warehouse aisles")


def post_swap(n: int, seed: int | None = None) -> Scenario:
    """n agents on a circle (radius max(10, 0.9 n)) swap antipodally round a post of a third of that radius at its
    centre; the seed jitters the starts (±0.3 per axis) and moves the post (±1)."""
    if n < 2:
        raise ScenarioError(f"post-swap needs at least 2 agents. Got {n}")
    rng = _rng(seed)
    R = max(10.0, 0.9 * n)
    a = 2 * np.pi * np.arange(n) / n
    ring = R * np.stack([np.cos(a), np.sin(a)], axis=1)
    starts = ring + rng.uniform(-0.3, 0.3, ring.shape)
    return Scenario(name="post-swap", starts=starts, goals=-ring, radii=np.ones(n),
                    obstacles_x=rng.uniform(-1.0, 1.0, (1, 2)), obstacles_r=np.array([R / 3]), steps=3000,
                    params=dict(PARAMS), description=f"{n} agents swap antipodally round a central post")


def crowd_3d_obstacles(n: int, seed: int | None = None) -> Scenario:
    """A random 3D crowd (spheres of radius 1 at a 5 % volume fraction) among n/4 spherical obstacles of radius
    1–2.5 scattered in the same cube (their own 5 % or so; a cube of side 12 at least), any two of them far enough
    apart for an agent to pass between."""
    rng = _rng(seed)
    side = max(12.0, float((2 * n * 4.0 / 3.0 * np.pi / 0.05) ** (1.0 / 3.0)))  # room for the largest sphere
    orad = rng.uniform(1.0, 2.5, max(1, n // 4))
    ox = _scatter(rng, orad, side, 3, gap=2.2)
    starts = _scatter(rng, np.ones(n), side, 3, avoid=(ox, orad))
    goals = _scatter(rng, np.ones(n), side, 3, avoid=(ox, orad))
    return Scenario(name="crowd-3d-obstacles", starts=starts, goals=goals, radii=np.ones(n), obstacles_x=ox,
                    obstacles_r=orad, steps=3000, params=dict(PARAMS),
                    description=f"{n} agents, a random 3D crowd among {len(orad)} spherical obstacles")
