"""Simulator behaviour on the built-in scenarios: safety, regression values of the paper preset, records."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from deadlock_cbf import METHODS, Controller, preset
from deadlock_cbf.builtins import BUILTINS, builtin
from deadlock_cbf.metrics import compute_metrics, distance_to_goal
from deadlock_cbf.simulator import simulate, unicycle_commands

# reference.md §5 (exact semantics, paper preset, paper-swap): mean distance at steps 50, 70, 100, 200, 300, 500
PAPER_SWAP = {
    "clf-cbf": [13.91, 13.26, 12.93, 12.83, 12.83, 12.83],
    "deadlock-resolution": [19.41, 19.40, 19.43, 19.67, 19.76, 19.82],
    "adaptive": [15.62, 14.92, 14.98, 15.49, 15.52, 15.52],
}


@pytest.mark.parametrize("method", METHODS)
def test_paper_preset_swap_regression(method):
    traj = simulate(builtin("paper-swap"), Controller(method, preset("paper")))
    curve = distance_to_goal(traj).mean(axis=1)
    np.testing.assert_allclose(curve[[50, 70, 100, 200, 300, 500]], PAPER_SWAP[method], atol=0.006)
    m = compute_metrics(traj)
    assert m["collisions"] == 0 and not m["all_reached"]


@pytest.mark.parametrize("name", list(BUILTINS))
@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("preset_name", ["paper", "roundabout"])
def test_no_collisions_on_builtins(name, method, preset_name):
    sc = builtin(name)
    traj = simulate(sc, Controller(method, preset(preset_name)), steps=min(sc.steps, 300))
    m = compute_metrics(traj)
    assert m["collisions"] == 0, m["min_separation"]
    if sc.dynamics == "single_integrator":
        assert m["min_separation"] >= -1e-6


def test_unicycle_mapping_tracks_single_integrator():
    sc = builtin("obstacle-swap")
    traj = simulate(sc, Controller("clf-cbf", preset("paper")), steps=40)
    assert traj.pose is not None and traj.vw is not None
    # the controlled point sits l ahead of the body
    ahead = traj.pose[:, :, :2] + sc.projection_distance * np.stack(
        [np.cos(traj.pose[:, :, 2]), np.sin(traj.pose[:, :, 2])], axis=-1)
    np.testing.assert_allclose(ahead, traj.x, atol=1e-12)
    # the exact discrete-time diffeomorphism moves the controlled point by exactly dt·u
    np.testing.assert_allclose(np.diff(traj.x, axis=0), sc.dt * traj.u, atol=1e-10)
    np.testing.assert_allclose(unicycle_commands(traj.pose[0], traj.u[0], sc.projection_distance, sc.dt),
                               traj.vw[0])


def test_paper_unicycle_mapping_is_eq21_to_first_order():
    sc = dataclasses.replace(builtin("obstacle-swap"), unicycle_mapping="paper")
    traj = simulate(sc, Controller("clf-cbf", preset("paper")), steps=40)
    c, s = np.cos(traj.pose[0, :, 2]), np.sin(traj.pose[0, :, 2])
    u = traj.u[0]
    np.testing.assert_allclose(traj.vw[0, :, 0], c * u[:, 0] + s * u[:, 1])
    np.testing.assert_allclose(traj.vw[0, :, 1], (-s * u[:, 0] + c * u[:, 1]) / sc.projection_distance)
    exact = unicycle_commands(traj.pose[0], u, sc.projection_distance, 1e-7)
    np.testing.assert_allclose(exact, traj.vw[0], rtol=1e-5, atol=1e-6)


def test_3d_rotations_stay_orthogonal():
    traj = simulate(builtin("sphere-swap"), Controller("deadlock-resolution", preset("paper")), steps=100)
    QtQ = np.einsum("knji,knjl->knil", traj.Q, traj.Q)
    np.testing.assert_allclose(QtQ, np.broadcast_to(np.eye(3), QtQ.shape), atol=1e-10)
    np.testing.assert_allclose(np.linalg.det(traj.Q), 1.0, atol=1e-10)


def test_seeded_trials_are_reproducible_and_distinct():
    sc = builtin("circle-swap", 6)
    a, b, c = sc.perturbed(3), sc.perturbed(3), sc.perturbed(4)
    np.testing.assert_array_equal(a.starts, b.starts)
    assert not np.allclose(a.starts, c.starts)
    assert sc.perturbed(None) is sc
    # rotation keeps the antipodal structure of the goals up to the jitter of the starts
    np.testing.assert_allclose(a.goals, -(a.starts), atol=0.2)
