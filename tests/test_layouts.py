"""The seeded layouts (deadlock_cbf.layouts): valid instances of the class they name, drawn again per seed."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from deadlock_cbf import Controller, simulate
from deadlock_cbf.builtins import builtin
from deadlock_cbf.errors import ScenarioError
from deadlock_cbf.metrics import compute_metrics
from deadlock_cbf.params import preset
from deadlock_cbf.reachability import unreachable_goals
from deadlock_cbf.sweep.tasks import build_scenario
from deadlock_cbf.world import World

LAYOUTS = {"t-junction": [3, 12, 21], "two-rooms": [2, 12, 24], "warehouse": [1, 20, 40], "post-swap": [2, 12, 24],
           "crowd-3d-obstacles": [1, 20, 40]}


def _clear(points, radii, ox, orad):
    """The smallest surface gap among the discs and between them and the obstacles."""
    d = np.linalg.norm(points[:, None] - points[None], axis=-1) - radii[:, None] - radii[None]
    np.fill_diagonal(d, np.inf)
    do = np.linalg.norm(points[:, None] - ox[None], axis=-1) - radii[:, None] - orad[None]
    return min(d.min(), do.min())


def _routed_home(sc):
    """The routes of ``sc`` build (no fast-marching error) and lead each agent at its goal to the goal itself."""
    world = World.of([sc], "geodesic")
    if world.router is not None:
        np.testing.assert_array_equal(world.router.goals(sc.goals), sc.goals)


@pytest.mark.parametrize(("n", "seed"), [(12, 54), (24, 98), (24, 110)])
def test_two_rooms_goals_in_front_of_a_closed_corner_are_routed(n, seed):
    """Instances on which the route's fast marching raised (a goal in front of a room corner whose mouth the map
    closes: no free grid cell bordered it), single integrators and unicycles."""
    for dynamics in ("single_integrator", "unicycle"):
        _routed_home(build_scenario({"builtin": "two-rooms", "agents": n, "dynamics": dynamics}, seed))


@settings(max_examples=25, deadline=None)
@given(name=st.sampled_from(sorted(LAYOUTS)), size=st.integers(0, 2), seed=st.integers(0, 10_000))
def test_instances_are_valid(name, size, seed):
    n = LAYOUTS[name][size]
    sc = builtin(name, n, seed)
    assert sc.starts.shape == sc.goals.shape == (n, 3 if name == "crowd-3d-obstacles" else 2)
    assert len(sc.obstacles_x) >= 1
    # no disc overlaps another or an obstacle at the start or at the goals
    assert _clear(sc.starts, sc.radii, sc.obstacles_x, sc.obstacles_r) > 0
    assert _clear(sc.goals, sc.radii, sc.obstacles_x, sc.obstacles_r) > 0
    if sc.starts.shape[1] == 2:
        assert len(unreachable_goals(sc.starts, sc.goals, sc.radii, sc.obstacles_x, sc.obstacles_r)) == 0
    _routed_home(sc)
    again = builtin(name, n, seed)
    np.testing.assert_array_equal(again.starts, sc.starts)
    np.testing.assert_array_equal(again.goals, sc.goals)
    other = builtin(name, n, seed + 1)
    assert not np.array_equal(other.starts, sc.starts) or not np.array_equal(other.goals, sc.goals)


def test_t_junction_sends_every_agent_to_another_arm():
    sc = builtin("t-junction", 21, 5)

    def arm(p):  # 0 west, 1 east, 2 north
        return np.where(p[:, 1] > 3.1, 2, np.where(p[:, 0] < 0, 0, 1))

    assert np.all(arm(sc.starts) != arm(sc.goals))
    assert np.bincount(arm(sc.starts)).tolist() == [7, 7, 7]


def test_two_rooms_swap_sides_and_walls_close_them():
    sc = builtin("two-rooms", 12, 3)
    assert np.all(np.sign(sc.starts[:, 0]) == -np.sign(sc.goals[:, 0]))
    inside = (np.abs(sc.starts[:, 0]) < 15) & (np.abs(sc.starts[:, 1]) < 9)
    assert inside.all()
    # the dividing wall x = 0 is open at the two doors only, each 2.6 wide for the discs
    wall = sc.obstacles_x[np.abs(sc.obstacles_x[:, 0]) < 1e-9]
    ys = np.sort(wall[:, 1])
    openings = np.diff(ys)[np.diff(ys) > 1.0] - 2 * 0.5
    np.testing.assert_allclose(openings, [2.6, 2.6])


@pytest.mark.parametrize("name,n", [("t-junction", 2), ("two-rooms", 3), ("post-swap", 1), ("warehouse", 300)])
def test_bad_sizes_are_refused_in_one_line(name, n):
    with pytest.raises(ScenarioError) as e:
        builtin(name, n, 1)
    assert "\n" not in str(e.value) and str(n) in str(e.value)


@pytest.mark.parametrize("name", ["t-junction", "two-rooms", "post-swap"])
def test_the_default_method_brings_every_agent_home(name):
    sc = builtin(name, 6 if name != "t-junction" else 6, 2)
    traj = simulate(sc, Controller("adaptive", preset("roundabout")))
    m = compute_metrics(traj)
    assert m["collisions"] == 0 and m["min_separation"] >= -1e-6
    assert m["all_reached"], m
