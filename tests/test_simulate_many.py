"""Independent scenarios simulated in one batch evolve exactly as when simulated alone."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from deadlock_cbf import Controller, preset
from deadlock_cbf.builtins import builtin
from deadlock_cbf.errors import ScenarioError
from deadlock_cbf.simulator import simulate, simulate_many

CASES = [
    ("circle-swap", 4, "paper", {}),
    ("circle-swap", 5, "roundabout", {"sensing_radius": 6.0, "u_max": 20.0}),
    ("obstacle-swap", None, "roundabout", {}),  # unicycles around a static obstacle
    ("single-obstacle", None, "paper", {"responsibility": "risk"}),
    ("sphere-swap", None, "roundabout", {}),  # 3D
]


@pytest.mark.parametrize("name,n,preset_name,extra", CASES)
@pytest.mark.parametrize("method", ["clf-cbf", "adaptive"])
def test_batch_equals_separate_runs(name, n, preset_name, extra, method):
    scenarios = [builtin(name, n).perturbed(seed) for seed in (None, 1, 2)]
    ctl = Controller(method, preset(preset_name).replace(**extra))
    together = simulate_many(scenarios, ctl, steps=60)
    for sc, traj in zip(scenarios, together):
        alone = simulate(sc, ctl, steps=60)
        for field in ("x", "u", "Q", "omega", "zeta", "risk", "fallback", "u_broadcast"):
            np.testing.assert_array_equal(getattr(traj, field), getattr(alone, field), err_msg=field)
        if alone.pose is not None:
            np.testing.assert_array_equal(traj.pose, alone.pose)
        np.testing.assert_array_equal(np.isnan(traj.delta), np.isnan(alone.delta))
        np.testing.assert_array_equal(np.nan_to_num(traj.delta), np.nan_to_num(alone.delta))


def test_mixed_scenarios_are_refused_clearly():
    a, b = builtin("circle-swap", 4), builtin("obstacle-swap")
    with pytest.raises(ScenarioError, match="dynamics"):
        simulate_many([a, b], Controller("adaptive"), steps=10)
    with pytest.raises(ScenarioError, match="at least one"):
        simulate_many([], Controller("adaptive"))
    with pytest.raises(ScenarioError, match="number of steps"):
        simulate_many([a, dataclasses.replace(a, steps=7)], Controller("adaptive"))
