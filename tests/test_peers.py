"""ORCA as a peer: the same scenarios, measured by the same metrics."""

from __future__ import annotations

import numpy as np
import pytest

from deadlock_cbf import builtin, compute_metrics
from deadlock_cbf.errors import DeadlockCBFError

pytest.importorskip("pyrvo")

from deadlock_cbf.peers import simulate_orca  # noqa: E402


def test_orca_free_flight_follows_the_nominal_rule():
    """Alone, ORCA moves at its preferred velocity −(γ/2)(x − g) (single precision)."""
    sc = builtin("far-lanes", 2)
    traj = simulate_orca(sc, steps=50)
    ref = -0.5 * (traj.x[:-1] - sc.goals)
    np.testing.assert_allclose(traj.u, ref, rtol=1e-4, atol=1e-4)
    m = compute_metrics(simulate_orca(sc, steps=400))
    assert m["all_reached"] and m["collisions"] == 0


def test_orca_avoids_an_obstacle_and_reports_through_the_metrics():
    m = compute_metrics(simulate_orca(builtin("single-obstacle"), steps=600))
    assert m["all_reached"] and m["method"] == "orca" and m["min_separation"] > -0.05


@pytest.mark.parametrize("name", ["sphere-swap", "obstacle-swap"])
def test_orca_refuses_what_it_cannot_run(name):
    with pytest.raises(DeadlockCBFError, match="2-D single integrators"):
        simulate_orca(builtin(name))


def test_orca_rejects_unknown_settings():
    with pytest.raises(DeadlockCBFError, match="unknown ORCA setting"):
        simulate_orca(builtin("head-on"), time_horizn=3.0)


def test_orca_radius_margin_keeps_agents_that_much_apart_and_is_validated():
    """radius_margin m: ORCA plans with radii r(1 + m), so two agents passing head-on keep their true discs about
    2rm apart (RVO2's single precision and its one-step lag: within a tenth of that); the metrics keep the true
    radii."""
    from deadlock_cbf.metrics import separations

    sc = builtin("head-on")
    plain = separations(simulate_orca(sc, steps=400))[0]
    m = 0.37
    wide = separations(simulate_orca(sc, steps=400, radius_margin=m))[0]
    gap = 2 * float(sc.radii[0]) * m
    assert abs(plain) < 0.1 * gap and wide == pytest.approx(plain + gap, rel=0.1)
    for bad in (-0.1, float("nan"), True, "0.2"):
        with pytest.raises(DeadlockCBFError, match="radius_margin must be a finite number >= 0"):
            simulate_orca(sc, steps=5, radius_margin=bad)


def test_crowd_bench_runs_both_and_reports_the_split():
    from deadlock_cbf.crowd_bench import crowd, crowd_bench, format_crowd

    sc = crowd(60)
    d = np.linalg.norm(sc.starts[:, None] - sc.starts[None], axis=-1) + np.eye(60) * 9
    assert d.min() > 1.0  # no overlapping discs (radius 0.5)
    res = crowd_bench((30, 60), repeat=1)
    row = res["60"]
    assert row["ours_ms"] > 0 and row["orca_ms"] > 0 and set(row["split_ms"]) == {
        "neighbours", "gather", "rows + solve", "rest of the step"}
    e = row["effort"]
    assert 1.0 <= e["active_rows_mean"] <= e["active_rows_max"] and 0.0 <= e["active_barriers_mean"] <= e[
        "active_rows_mean"] and e["iterations_mean"] >= 1.0 and e["iterations_max"] >= e["iterations_mean"]
    assert row["metrics_ms_per_step"] > 0
    text = "\n".join(format_crowd(res))
    assert "| 60 |" in text and "Growth exponent, orca" in text and "active-set iterations" in text


@pytest.mark.parametrize("k", [0, 1, 2, 3])
def test_solver_iterations_count_the_rows_that_enter(k):
    """min ½‖z‖² s.t. z_a ≥ 1 for the first k of 4 coordinates: the active-set method adds one row per iteration
    (none when z = 0 is feasible), and the count is what the bench reports."""
    from deadlock_cbf.batched import iterations

    n, m = 4, 4
    A = np.zeros((1, m, n))
    b = np.full((1, m), 5.0)  # rows k…m−1: z_a ≥ −5, inactive
    for a in range(m):
        A[0, a, a] = -1.0
    b[0, :k] = -1.0
    its = iterations(np.ones((1, n)), np.zeros((1, n)), A, b, np.ones((1, m), dtype=bool))
    assert its.tolist() == [k]


def test_bench_command_runs_and_collects_peer_warnings(capsys):
    """`deadlock-cbf bench --quick` measures every stage and reports the peers' warnings once each, counted,
    instead of flooding stderr."""
    from deadlock_cbf.cli import main

    assert main(["bench", "--quick"]) == 0
    out, err = capsys.readouterr()
    assert "Per-agent solve of Eq. 20" in out and "Whole adaptive step" in out and "dense crowd" in out.lower()
    assert "warning" not in err.lower()
    assert err.count("bench: ") == 4  # the four stages, announced as they start
