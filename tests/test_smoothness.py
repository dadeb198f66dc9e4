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
    """The robot-realistic issue measured, on obstacle-swap with the default adaptive and no robot limits.  The issue
    reported |ω| up to 35 rad/s, speed 18.5, 0.55 ω sign changes per robot per second, zig-zag share 6.4 %; since the
    obstacle changes of issue 12 (obstacles count only where an agent stalls; turning away from them) the same run
    gave 19.5 rad/s, 17.6, 0.43 and 4.9 %, with the CBF rate α = 3 12.9 rad/s, 16.3, 0.20 and 2.4 %, and keeping
    right where confined (the robots pass the obstacle on their right) 9.4 rad/s, 18.2, 0.14 and 1.6 %, and with
    the queue's bound θ_q = π/3 (this version's default) 13.1 rad/s (p99 5.7 instead of 5.2), 17.7, 0.14 and 1.6 %
    in the same time to goal; plain clf-cbf on paper-swap 0 %."""
    s = command_smoothness(simulate(builtin("obstacle-swap"), Controller("adaptive")))
    assert max(s["omega_max"]) == pytest.approx(13.1, abs=0.5) and max(s["v_max"]) == pytest.approx(17.7, abs=0.1)
    assert np.mean(s["omega_sign_changes_per_s"]) == pytest.approx(0.14, abs=0.05)
    assert np.mean(s["zigzag_share"]) == pytest.approx(0.016, abs=0.01)
    assert command_smoothness(simulate(builtin("paper-swap"), Controller("clf-cbf")))["zigzag_share"] == [0.0] * 4


def test_separations_by_grid_search_equal_all_pairs(base):
    """min separation and collision count from the per-step grid search equal the all-pairs computation, also
    for far-apart agents (the reach widens) and for overlaps designed into the record."""
    from deadlock_cbf.metrics import separations

    rng = np.random.default_rng(0)
    for spread, n in ((3.0, 12), (400.0, 5)):
        x = rng.uniform(-spread, spread, (6, n, 2))
        radii = rng.uniform(0.5, 2.0, n)
        starts = np.arange(n)[:, None] * [10.0, 0.0]
        sc = type(base.scenario)(name="s", starts=starts, goals=starts + [0.0, 50.0], radii=radii,
                      obstacles_x=np.array([[5.0, -20.0]]), obstacles_r=np.array([0.7]))
        x[2:4, 0] = [5.0, -20.5]  # agent 0 overlaps the obstacle for two steps
        gaps = np.linalg.norm(x[:, :, None] - x[:, None], axis=-1) - (radii[:, None] + radii[None])
        gaps[:, np.arange(n), np.arange(n)] = np.inf
        og = np.linalg.norm(x - [5.0, -20.0], axis=-1) - (radii + 0.7)
        traj = dataclasses.replace(base, scenario=sc, x=x)
        want_min = min(gaps.min(), og.min())
        want_hits = int(np.triu((gaps < -1e-6).any(axis=0), 1).sum() + (og < -1e-6).any(axis=0).sum())
        got_min, got_hits = separations(traj)
        assert got_min == pytest.approx(want_min, abs=1e-12) and got_hits == want_hits
