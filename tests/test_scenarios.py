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


# --- scaling a scenario: every length, its own settings' too --------------------------------------------------------

from hypothesis import example, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

from deadlock_cbf.errors import ScenarioError  # noqa: E402
from deadlock_cbf.params import LENGTH_POWER, PARAM_DOCS, scaled_params  # noqa: E402
from deadlock_cbf.runner import resolve_params  # noqa: E402
from deadlock_cbf.scenarios import Scenario  # noqa: E402


def _motion(sc, method, steps, **over):
    params, _ = resolve_params(sc, None, over)
    return simulate(sc, Controller(method, params), steps=steps)


@settings(max_examples=6, deadline=None)
@example(name="gap", seed=106, scale=1.625, method="adaptive")  # the routed field differs at 10⁻³ there
@given(name=st.sampled_from(["gap", "obstacle-field", "dense-crowd", "crowd-3d", "intersection"]),
       seed=st.integers(1, 10_000), scale=st.floats(0.05, 20.0), method=st.sampled_from(["adaptive",
                                                                                           "deadlock-resolution"]))
def test_a_seeded_class_scaled_makes_the_same_motion_scaled(name, seed, scale, method):
    """The seeded classes carry a sensing radius [length] and a speed bound [length/s] in their params: scaled with
    the scenario (sensing 6 radii stays 6 radii), the run is the same motion × scale — over the first 40 steps, before
    the chaotic closed loop's round-off grows (tests/test_formulation.py) — and the same ζ. Among walls without the
    route: scikit-fmm's second-order fast marching falls back to first order where a discriminant is zero up to
    round-off, so a routed goal differs between scales by up to ≈ 10⁻³ of its distance (gap, instance 106, × 1.625)."""
    sc = builtin(name, None, seed)
    small = sc.scaled(scale)
    assert small.params["sensing_radius"] == pytest.approx(6.0 * scale)
    assert small.params["u_max"] == pytest.approx(8.0 * scale)
    over = {"route": "none"} if sc.obstacles_x is not None and len(sc.obstacles_x) else {}
    a, b = _motion(sc, method, 40, **over), _motion(small, method, 40, **over)
    np.testing.assert_allclose(b.x, scale * a.x, rtol=0, atol=1e-6 * scale * np.abs(a.x).max())
    np.testing.assert_allclose(b.zeta, a.zeta, atol=1e-6)


#: every parameter with a length in its unit, each a distinct value, per formulation
_OWN = {
    "paper": {"formulation": "paper", "gamma": 0.9, "alpha": 1.3, "beta": 0.7, "p": 0.6, "q": 7.0, "epsilon": 40.0,
              "psi_width": 30.0, "phi": 1500.0, "c": 1200.0, "steepness": 0.02, "sensing_radius": 25.0,
              "u_max": 6.0, "margin": 0.15, "rotation_center": [0.4, -0.3]},
    "roundabout": {"formulation": "roundabout", "gamma": 0.9, "alpha": 1.3, "p": 0.6, "q": 7.0, "c": -0.8,
                   "steepness": 3.5, "sensing_radius": 25.0, "u_max": 6.0, "margin": 0.15},
}


@pytest.mark.parametrize("formulation", sorted(_OWN))
def test_a_formulation_scaled_with_its_parameters_makes_the_same_motion_scaled(formulation):
    """Every parameter with a length in its unit given in the scenario, each a distinct value, two agents close
    head-on (the paper's auxiliary rows and ψ(h) in play): scaled by the power of length in each unit
    (LENGTH_POWER), the motion is the same × scale and ζ the same — one power off on any of them changes the QP's
    trade-off and fails this (checked by hand: each moves x or ζ past the tolerances within the 60 steps)."""
    sc = Scenario(name="close", starts=np.array([[-3.0, 0.05], [3.0, 0.0]]),
                  goals=np.array([[12.0, 0.0], [-12.0, 0.05]]), radii=np.array([2.0, 2.0]), steps=60,
                  params=_OWN[formulation])
    scale = 0.1
    a, b = _motion(sc, "adaptive", 60), _motion(sc.scaled(scale), "adaptive", 60)  # before round-off grows
    assert np.abs(a.zeta).max() > 0.1  # the blend is in play
    np.testing.assert_allclose(b.x, scale * a.x, atol=1e-6)
    np.testing.assert_allclose(b.zeta, a.zeta, atol=1e-5)


def test_every_parameter_with_a_length_in_its_unit_is_scaled():
    """LENGTH_POWER names exactly the parameters whose documented unit has a length; the roundabout's column is
    0 where its own unit is scale-free ("paper's unit | -")."""
    with_length = {name for name, (_, unit, _) in PARAM_DOCS.items() if "length" in unit}
    assert set(LENGTH_POWER) == with_length
    for name, (roundabout, _) in LENGTH_POWER.items():
        assert (roundabout == 0) == PARAM_DOCS[name][1].endswith(("| -", "| 1/s", "| s")), name
    out = scaled_params({"u_max": None, "gamma": 2.0, "q": 3.0}, 10.0, "roundabout")
    assert out == {"u_max": None, "gamma": 2.0, "q": 3.0}
    assert scaled_params({"q": 3.0}, 10.0, "paper") == {"q": 300.0}


def test_scaling_scales_the_fault_model_and_a_nominal_speed():
    sc = dataclasses.replace(builtin("head-on"), faults={"sensing_noise": 0.02, "noncooperative": {1: "straight"}},
                             nominal={"kind": "proportional", "gain": 0.8, "speed": 2.0},
                             params={"margin": 0.05})
    small = sc.scaled(0.5)
    assert small.faults == {"sensing_noise": 0.01, "noncooperative": {1: "straight"}, "noncooperative_speed": 0.5}
    assert small.nominal == {"kind": "proportional", "gain": 0.8, "speed": 1.0}
    assert small.params == {"margin": 0.025}


@pytest.mark.parametrize("bad", [0, -1.0, float("nan"), float("inf"), True, "2"])
def test_a_bad_scale_factor_is_named(bad):
    with pytest.raises(ScenarioError, match="scale factor must be a finite number > 0"):
        builtin("head-on").scaled(bad)
