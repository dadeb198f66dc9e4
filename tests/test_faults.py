"""The fault model: no faults changes nothing; under each fault within its stated bound the default formulation
keeps every disc apart; bad fault specifications are clear errors."""

from __future__ import annotations

import numpy as np
import pytest

from deadlock_cbf import Controller, ScenarioError, builtin, compute_metrics, simulate
from deadlock_cbf.cli import main
from deadlock_cbf.faults import Faults


def _run(faults: Faults | None, n: int = 6, seed: int = 1, steps: int = 700):
    return simulate(builtin("circle-swap", n).perturbed(seed), Controller("adaptive"), steps=steps,
                    stop_when_settled=True, faults=faults)


def test_no_faults_changes_nothing():
    a, b = _run(None, steps=200), _run(Faults(seed=5), steps=200)
    np.testing.assert_array_equal(a.x, b.x)
    assert b.faults is not None and compute_metrics(b)["faults"]["seed"] == 5


@pytest.mark.parametrize("faults", [
    Faults(sensing_noise=0.1, seed=3),  # 5 % of the radius
    Faults(delay=5, loss=0.3, seed=4),
    Faults(dropout={2: 60}),
], ids=["noise", "delay+loss", "dropout"])
def test_default_formulation_stays_safe_under_faults(faults):
    traj = _run(faults)
    m = compute_metrics(traj)
    assert m["collisions"] == 0, m["min_separation"]
    assert np.all(np.isfinite(traj.x))


@pytest.mark.parametrize("how", ["straight", "runaway"])
def test_noncooperative_collisions_only_after_a_fallback(how):
    """Against a non-cooperative robot the CBF row carries its true velocity (W = 1): while an agent's QP is
    feasible it is never hit.  Where it is not (trapped between the intruder and others), the Remark 3 fallback
    stops it (u = 0) and the intruder may hit it — counted, and reported in the README's Reliability table."""
    for seed in (1, 2, 3):
        traj = _run(Faults(noncooperative={3: how}), seed=seed)
        x, r = traj.x, traj.scenario.control_radii
        gap = np.linalg.norm(x[:, :, None] - x[:, None], axis=-1) - (r[:, None] + r[None])
        gap[:, np.arange(len(r)), np.arange(len(r))] = np.inf
        hit = gap < -1e-9
        for i, j in zip(*np.nonzero(hit.any(axis=0))):
            assert 3 in (i, j), "only the non-cooperative robot may collide"
            k = int(np.argmax(hit[:, i, j]))  # the first step of the overlap
            victim = i if j == 3 else j
            assert traj.fallback[max(0, k - 20):k, victim].any(), (seed, k, i, j)


def test_dead_robot_stops_and_noncooperative_robot_goes_straight():
    traj = _run(Faults(dropout={2: 60}, noncooperative={3: "straight"}, noncooperative_speed=0.8), steps=120)
    np.testing.assert_array_equal(traj.u[60:, 2], 0.0)
    speed = np.linalg.norm(traj.u[:50, 3], axis=1)
    np.testing.assert_allclose(speed, 0.8)
    direction = traj.scenario.goals[3] - traj.x[:50, 3]
    cos = np.einsum("kd,kd->k", traj.u[:50, 3], direction) / (speed * np.linalg.norm(direction, axis=1))
    np.testing.assert_allclose(cos, 1.0, atol=1e-12)


@pytest.mark.parametrize("spec, words", [
    ({"loss": 1.5}, ["loss", "[0, 1)"]),
    ({"sensing_noise": -1}, ["sensing_noise"]),
    ({"delay": 2.5}, ["delay", "integer"]),
    ({"dropout": {"a": 3}}, ["dropout"]),
    ({"noncooperative": {0: "angry"}}, ["noncooperative", "straight"]),
    ({"latency": 3}, ["unknown key", "latency"]),
])
def test_bad_fault_specs(spec, words):
    with pytest.raises(ScenarioError) as err:
        Faults.from_mapping(spec)
    for w in words:
        assert w in str(err.value)


def test_faults_from_cli_and_yaml(tmp_path, capsys):
    import json

    out = tmp_path / "run"
    assert main(["run", "circle-swap", "--agents", "4", "--method", "adaptive", "--steps", "40", "--fault", "loss=0.2",
                 "--fault", "dropout={1: 10}", "--out", str(out)]) == 0
    m = json.loads((out / "metrics.json").read_text())
    assert m["faults"]["loss"] == 0.2 and m["faults"]["dropout"] == {"1": 10}
    yml = tmp_path / "f.yaml"
    yml.write_text("agents:\n  - {start: [0, 0], goal: [9, 0], radius: 1}\n"
                   "  - {start: [9, 0], goal: [0, 0], radius: 1}\nfaults: {noncooperative: {5: straight}}\n")
    assert main(["run", str(yml), "--method", "adaptive", "--out", str(tmp_path / "y")]) == 2
    assert "faults name agent 5" in capsys.readouterr().err
