"""The command-smoothness metrics measure what they say, on designed commands and on the library's own runs."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from deadlock_cbf import Controller, builtin, simulate
from deadlock_cbf.smoothness import command_smoothness


@pytest.fixture(scope="module")
def base():
    return simulate(builtin("head-on"), Controller("clf-cbf"), steps=40)


def test_designed_commands(base):
    k = base.u.shape[0]
    smooth = np.tile([[1.0, 0.0], [0.5, 0.5]], (k, 1, 1)) * np.linspace(1, 2, k)[:, None, None]
    flip = smooth.copy()
    flip[1::2, 0] *= -1.0  # agent 0 reverses its command every step
    s = command_smoothness(dataclasses.replace(base, u=flip))
    assert s["zigzag_share"][0] == pytest.approx(1.0) and s["zigzag_share"][1] == 0.0
    np.testing.assert_allclose(s["v_max"], np.linalg.norm(flip, axis=-1).max(axis=0))
    du = np.linalg.norm(np.diff(flip, axis=0), axis=-1) / base.scenario.dt
    np.testing.assert_allclose(s["du_max"], du.max(axis=0))
    assert s["omega_max"] is None and s["omega_sign_changes_per_s"] is None


def test_unicycle_turn_rate_sign_changes():
    traj = simulate(builtin("obstacle-swap"), Controller("clf-cbf"), steps=20)
    vw = traj.vw.copy()
    vw[:, :, 1] = np.where(np.arange(20)[:, None] % 4 < 2, 1.0, -1.0)  # + + − − …: 9 changes in 1 s
    s = command_smoothness(dataclasses.replace(traj, vw=vw))
    np.testing.assert_allclose(s["omega_sign_changes_per_s"], 9.0 / (20 * traj.scenario.dt))
    np.testing.assert_allclose(s["omega_max"], 1.0)


def test_library_runs_measured_as_the_issue_reports():
    """The robot-realistic issue measured, on obstacle-swap with the default adaptive: |ω| up to 35 rad/s, speed
    18.5, about 0.55 ω sign changes per robot per second, zig-zag share 6.4 %; plain clf-cbf on paper-swap 0 %."""
    s = command_smoothness(simulate(builtin("obstacle-swap"), Controller("adaptive")))
    assert max(s["omega_max"]) == pytest.approx(35.4, abs=0.5) and max(s["v_max"]) == pytest.approx(18.5, abs=0.1)
    assert np.mean(s["omega_sign_changes_per_s"]) == pytest.approx(0.55, abs=0.05)
    assert np.mean(s["zigzag_share"]) == pytest.approx(0.064, abs=0.01)
    assert command_smoothness(simulate(builtin("paper-swap"), Controller("clf-cbf")))["zigzag_share"] == [0.0] * 4
