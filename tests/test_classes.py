"""The seeded scenario classes: valid for any seed and size, a new instance per seed, clear errors."""

from __future__ import annotations

import numpy as np
import pytest

from deadlock_cbf import Controller, builtin, compute_metrics, preset, simulate
from deadlock_cbf.errors import ScenarioError

CLASSES = {"gap": (2, 7), "corridor": (2, 9), "bent-corridor": (3, 8), "intersection": (4, 12),
           "dense-crowd": (10, 40), "mixed-crowd": (10, 30), "mixed-circle": (2, 13), "platoons": (2, 18),
           "crowd-3d": (5, 20),
           "fence": (2, 10), "obstacle-field": (6, 30)}


@pytest.mark.parametrize("name", CLASSES)
@pytest.mark.parametrize("seed", [0, 5])
def test_classes_are_valid_for_sizes_and_seeds(name, seed):
    for n in CLASSES[name]:
        sc = builtin(name, n, seed)  # the Scenario validates: no overlap at the start, goals apart, params known
        assert sc.n_agents == n
        other = builtin(name, n, seed + 1)
        assert not np.allclose(sc.starts, other.starts) or not np.allclose(sc.goals, other.goals)


@pytest.mark.parametrize("name", ["gap", "intersection", "dense-crowd", "obstacle-field"])
def test_classes_run_safely(name):
    sc = builtin(name, None, 3)
    traj = simulate(sc, Controller("adaptive", preset("roundabout").replace(**sc.params)), steps=60)
    assert compute_metrics(traj)["collisions"] == 0


def test_class_errors():
    with pytest.raises(ScenarioError, match="multiple of 4"):
        builtin("intersection", 6, 1)
    with pytest.raises(ScenarioError, match="even number"):
        builtin("platoons", 5, 1)
    with pytest.raises(ScenarioError, match="even number"):
        builtin("fence", 3, 1)
    with pytest.raises(ScenarioError, match="at least 2 agents"):
        builtin("mixed-circle", 1, 1)
    with pytest.raises(ScenarioError, match="lower the density"):
        from deadlock_cbf.classes import dense_crowd

        dense_crowd(50, 1, fraction=0.9)


def test_agents_start_and_end_clear_of_the_obstacle_field():
    for seed in range(4):
        sc = builtin("obstacle-field", 12, seed)
        for pts in (sc.starts, sc.goals):
            gaps = np.linalg.norm(pts[:, None] - sc.obstacles_x[None], axis=-1) - sc.obstacles_r - sc.radii[:, None]
            assert gaps.min() > 0.1


@pytest.mark.parametrize("seed", [0, 3, 8])
def test_queues_keep_their_order_round_the_bend(seed):
    """The front of each bent-corridor queue goes farthest (no agent must overtake a parked one in a corridor two
    agents wide): along the east leg the starts' x order is the goals' y order, down the north leg the starts' y
    order is the goals' −x order."""
    sc = builtin("bent-corridor", 7, seed)
    east, north = slice(0, 4), slice(4, 7)
    assert list(np.argsort(-sc.starts[east, 0])) == list(np.argsort(-sc.goals[east, 1]))
    assert list(np.argsort(sc.starts[north, 1])) == list(np.argsort(sc.goals[north, 0]))


@pytest.mark.parametrize("seed", [0, 4])
def test_a_mixed_circle_swaps_antipodally_with_mixed_radii(seed):
    sc = builtin("mixed-circle", 9, seed)
    assert np.allclose(sc.goals, -sc.starts) and np.ptp(np.linalg.norm(sc.starts, axis=1)) < 1e-9
    assert sc.radii.min() >= 0.4 and sc.radii.max() <= 1.0 and np.ptp(sc.radii) > 0.05
    gaps = np.linalg.norm(sc.starts[:, None] - sc.starts[None], axis=-1) - sc.radii[:, None] - sc.radii[None]
    assert gaps[~np.eye(9, dtype=bool)].min() >= 0.5 - 1e-9  # the ring fits the two largest discs side by side
