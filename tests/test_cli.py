"""End-to-end command-line runs and the completeness of the written records."""

from __future__ import annotations

import json

import numpy as np
import pytest
import yaml

from deadlock_cbf import Controller, Params
from deadlock_cbf.cli import main
from deadlock_cbf.sensing import observe


def test_list(capsys):
    assert main(["list"]) == 0
    out = capsys.readouterr().out
    for name in ("paper-swap", "circle-swap", "obstacle-swap", "head-on", "doorway", "crossing", "random-goals"):
        assert name in out


def test_run_writes_everything(tmp_path, capsys):
    out = tmp_path / "run"
    rc = main(["run", "circle-swap", "--agents", "5", "--method", "adaptive", "--preset", "paper", "--steps", "60",
               "--seed", "2", "--set", "q=20", "--out", str(out), "--plot"])
    assert rc == 0
    m = json.loads((out / "metrics.json").read_text())
    for key in ("scenario", "method", "preset", "seed", "steps", "dt", "n_agents", "params", "reached", "all_reached",
                "time_to_goal", "final_distance", "mean_final_distance", "min_separation", "collisions",
                "deadlocked", "fallbacks", "wall_time_s"):
        assert key in m, key
    assert m["params"]["q"] == 20 and m["seed"] == 2 and m["steps"] == 60 and m["n_agents"] == 5
    z = np.load(out / "trajectory.npz")
    assert z["x"].shape == (61, 5, 2) and z["u"].shape == (60, 5, 2) and z["Q"].shape == (61, 5, 2, 2)
    assert z["theta"].shape == (61, 5) and z["omega"].shape == (60, 5, 1) and z["fallback"].dtype == bool
    for png in ("trajectories.png", "distance.png", "zeta.png"):
        assert (out / png).stat().st_size > 1000


def test_recompute_logged_commands(tmp_path):
    """trajectory.npz + metrics.json are enough to recompute any agent's QP at any step."""
    out = tmp_path / "r"
    assert main(["run", "paper-swap", "--method", "adaptive", "--preset", "paper", "--steps", "80",
                 "--set", "responsibility=risk", "--out", str(out)]) == 0
    m = json.loads((out / "metrics.json").read_text())
    z = np.load(out / "trajectory.npz")
    ctl = Controller(m["method"], Params.from_mapping(m["params"]))
    for k in (0, 1, 37, 79):
        u_last = z["u"][k - 1] if k > 0 else np.zeros_like(z["u"][0])
        args = (z["x"][k], z["goals"], z["radii"], z["Q"][k], u_last, z["obstacles_x"], z["obstacles_r"])
        obs = observe(*args)
        cmd = ctl.command_batch(observe(*args, risk=ctl.risk(obs)))
        np.testing.assert_allclose(cmd.u, z["u"][k], atol=1e-9)
        np.testing.assert_allclose(cmd.zeta, z["zeta"][k], atol=1e-12)


def test_yaml_scenario_and_precedence(tmp_path):
    sc = {"name": "mine", "dt": 0.05, "steps": 30, "preset": "paper", "params": {"q": 50},
          "agents": [{"start": [-10, 0], "goal": [10, 0], "radius": 2.0},
                     {"start": [10, 0.5], "goal": [-10, 0], "radius": 2.0}],
          "obstacles": [{"center": [0, 6], "radius": 1.0}]}
    path = tmp_path / "s.yaml"
    path.write_text(yaml.safe_dump(sc))
    out = tmp_path / "o"
    assert main(["run", str(path), "--method", "clf-cbf", "--set", "alpha=2", "--out", str(out)]) == 0
    m = json.loads((out / "metrics.json").read_text())
    assert m["preset"] == "paper" and m["params"]["q"] == 50 and m["params"]["alpha"] == 2
    assert m["scenario"] == "mine"


@pytest.mark.parametrize(
    "argv, words",
    [
        (["run", "nowhere", "--method", "adaptive"], ["unknown scenario", "nowhere"]),
        (["run", "paper-swap", "--method", "adaptive", "--set", "gama=1"], ["gama"]),
        (["run", "paper-swap", "--method", "adaptive", "--set", "q"], ["NAME=VALUE"]),
        (["run", "paper-swap", "--method", "adaptive", "--agents", "7"], ["fixed number"]),
        (["run", "paper-swap", "--method", "adaptive", "--steps", "0"], ["--steps"]),
        (["run", "missing.yaml", "--method", "adaptive"], ["not found", "missing.yaml"]),
    ],
)
def test_cli_errors_are_one_line_and_leave_nothing(tmp_path, capsys, argv, words):
    out = tmp_path / "never"
    rc = main(argv + ["--out", str(out)])
    err = capsys.readouterr().err
    assert rc == 2
    assert err.startswith("deadlock-cbf: error:") and err.count("\n") == 1 and "Traceback" not in err
    for w in words:
        assert w in err
    assert not out.exists()
    assert not any(p.name.startswith(".never") for p in tmp_path.iterdir())


def test_refuses_nonempty_out(tmp_path, capsys):
    out = tmp_path / "full"
    out.mkdir()
    (out / "keep.txt").write_text("x")
    assert main(["run", "head-on", "--method", "clf-cbf", "--steps", "5", "--out", str(out)]) == 2
    assert "not empty" in capsys.readouterr().err
    assert (out / "keep.txt").exists()


def test_reproduce_quick(tmp_path, capsys):
    """A quick smoke run writes everything but judges no claim: 150-step runs of N = 4, 5 say nothing about
    claims made at t = 500 for N up to 12."""
    out = tmp_path / "rep"
    assert main(["reproduce", "--quick", "--jobs", "1", "--out", str(out)]) == 0
    assert "claims are judged by the full run only" in capsys.readouterr().out
    s = json.loads((out / "summary.json").read_text())
    assert set(s["presets"]) == {"paper", "roundabout"}
    assert all(p["claims"] is None for p in s["presets"].values())
    md = (out / "summary.md").read_text()
    assert md.startswith("# Reproduction") and "judged by the full run only" in md and "| claim |" not in md
    for png in ("fig1a_distance.png", "fig1b_zeta.png", "fig4_final_distance.png", "fig2_trajectories_paper.png",
                "fig3_snapshots_paper.png", "robot_obstacle_swap_paper.png"):
        assert (out / png).exists(), png


def test_random_goals_seed_draws_a_new_problem():
    from deadlock_cbf import builtin

    a, b, c = builtin("random-goals", 6, seed=1), builtin("random-goals", 6, seed=2), builtin("random-goals", 6, 1)
    assert not np.allclose(a.starts, b.starts) and not np.allclose(a.goals, b.goals)
    np.testing.assert_array_equal(a.starts, c.starts)
    assert not np.allclose(np.linalg.norm(a.starts, axis=1), np.linalg.norm(b.starts, axis=1))  # not a rotation


def test_internal_errors_are_one_line_unless_debug(monkeypatch, capsys, tmp_path):
    import deadlock_cbf.runner as runner

    def broken(*args, **kwargs):
        raise RuntimeError("a bug")

    monkeypatch.setattr(runner, "simulate", broken)
    argv = ["run", "head-on", "--method", "adaptive", "--steps", "2", "--out", str(tmp_path / "o")]
    assert main(argv) == 3
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "internal error: RuntimeError: a bug" in err and "--debug" in err
    with pytest.raises(RuntimeError, match="a bug"):
        main(["--debug", *argv])
    assert list(tmp_path.iterdir()) == []


def test_claims_of_the_committed_full_run_are_recomputed_from_its_numbers():
    """The claim verdicts of docs/results/reproduce (the full run) follow from its own Fig. 1 and Fig. 4 numbers."""
    from pathlib import Path

    from deadlock_cbf.reproduce import _claims

    s = json.loads((Path(__file__).parents[1] / "docs" / "results" / "reproduce" / "summary.json").read_text())
    for p in s["presets"].values():
        assert _claims(p["fig1"], p["fig4"]) == p["claims"]


@pytest.mark.parametrize("scenario, method, steps, outcome", [
    ("head-on", "clf-cbf", 10, "timed out"),     # still on its way when the run ends
    ("head-on", "clf-cbf", 400, "deadlocked"),   # the symmetric head-on stalls plain CLF-CBF
    ("head-on", "adaptive", 400, "reached"),
])
def test_run_says_its_outcome(tmp_path, capsys, scenario, method, steps, outcome):
    out = tmp_path / "o"
    assert main(["run", scenario, "--method", method, "--steps", str(steps), "--out", str(out)]) == 0
    m = json.loads((out / "metrics.json").read_text())
    assert m["outcome"] == outcome and m["deadlocked"] == (outcome == "deadlocked")
    assert json.loads(capsys.readouterr().out.splitlines()[0])["outcome"] == outcome


def test_compilation_is_announced_on_a_cold_cache(tmp_path, capsys, monkeypatch):
    from deadlock_cbf import _numba_cache

    monkeypatch.setattr(_numba_cache, "cache_is_warm", lambda: False)
    assert main(["run", "head-on", "--method", "adaptive", "--steps", "5", "--out", str(tmp_path / "c")]) == 0
    err = capsys.readouterr().err
    assert "compiling the kernels" in err and "compiled in" in err and "warmup_s" in err
    monkeypatch.setattr(_numba_cache, "cache_is_warm", lambda: True)
    assert main(["run", "head-on", "--method", "adaptive", "--steps", "5", "--out", str(tmp_path / "w")]) == 0
    assert "compil" not in capsys.readouterr().err


def test_separation_is_split_into_agent_and_obstacle_clearances():
    from deadlock_cbf import Controller, builtin, compute_metrics, simulate

    m = compute_metrics(simulate(builtin("obstacle-swap"), Controller("adaptive"), steps=120))
    assert m["min_separation_obstacles"] is not None
    assert m["min_separation"] == min(m["min_separation_agents"], m["min_separation_obstacles"])
    free = compute_metrics(simulate(builtin("circle-swap", 4), Controller("adaptive"), steps=60))
    assert free["min_separation_obstacles"] is None and free["min_separation"] == free["min_separation_agents"]
    assert free["outcome"] in ("reached", "timed out") and free["outcome_reason"]


def test_a_fresh_reproduction_matches_the_committed_reference_set(tmp_path):
    """The committed reference results (docs/results/reproduce) are what the code produces: Fig. 1, the robot run
    and Fig. 4 at N = 4 (all ten seeded trials, 500 steps), rerun here, agree with the committed numbers —
    exactly in what is counted (successes, collisions, fallbacks, ζ switches), within 1e-6 (relative) in distances and
    times: floating-point round-off across machines, far below any difference that matters."""
    from pathlib import Path

    from deadlock_cbf.reproduce import reproduce

    ref = json.loads((Path(__file__).parents[1] / "docs" / "results" / "reproduce" / "summary.json").read_text())
    new = reproduce(tmp_path, ns=(4,), trials=10, steps=500, jobs=2)
    assert new["settings"]["steps"] == ref["settings"]["steps"] == 500

    def same(a, b, where):
        if isinstance(a, dict):
            assert set(a) == set(b), where
            for k in a:
                same(a[k], b[k], f"{where}.{k}")
        elif isinstance(a, float) and isinstance(b, float):
            assert a == pytest.approx(b, rel=1e-6, abs=1e-9), where
        else:
            assert a == b, where

    for p, res in new["presets"].items():
        old = ref["presets"][p]
        same(res["params"], old["params"], f"{p}.params")
        same(res["fig1"], old["fig1"], f"{p}.fig1")
        same(res["robot"], old["robot"], f"{p}.robot")
        for m, rows in res["fig4"].items():
            same(rows["4"], old["fig4"][m]["4"], f"{p}.fig4.{m}.N=4")


def test_fig4_shows_final_distance_adaptive_vs_always_on_and_time_to_goal(tmp_path):
    """Fig. 4's three rows: every method's final distance, adaptive against always-on resolution alone (so the
    paper's claim is visible), the slowest agent's time to goal — labelled axes, one line per method drawn."""
    import matplotlib

    matplotlib.use("Agg")
    from deadlock_cbf import plotting
    from deadlock_cbf.reproduce import _figures

    captured = {}
    real_savefig = plotting.plt.Figure.savefig

    def keep(fig, path, *a, **k):
        captured[Path(path).name] = fig
        return real_savefig(fig, path, *a, **k)

    from pathlib import Path

    nan = (float("nan"),) * 3
    rows = {m: {4: (1.0, 0.5, 2.0), 5: (1.5, 1.0, 2.5)} for m in ("clf-cbf", "deadlock-resolution", "adaptive")}
    times = {"clf-cbf": {4: nan, 5: nan}, "deadlock-resolution": {4: (9.0, 8.0, 10.0), 5: (11.0, 10.0, 12.0)},
             "adaptive": {4: (7.0, 6.0, 8.0), 5: (8.0, 7.5, 9.0)}}
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(plotting.plt.Figure, "savefig", keep)
        mp.setattr("deadlock_cbf.reproduce.PRESETS", ("paper",))
        _fig4_only(_figures, plotting, tmp_path, {"paper": rows}, {"paper": times})
    axes = captured["fig4_final_distance.png"].axes
    assert len(axes) == 3
    assert [a.get_ylabel() for a in axes] == ["mean distance to goal at the last step [length]"] * 2 + [
        "slowest agent's time to goal [s]"]
    assert all(a.get_xlabel() == "number of agents N" for a in axes)
    assert [len(a.get_legend().get_texts()) for a in axes] == [3, 2, 3]
    assert "no trial reached every goal" in axes[2].get_legend().get_texts()[0].get_text()
    assert max(axes[2].get_ylim()) >= 12.0 and min(axes[2].get_ylim()) <= 6.0


def _fig4_only(figures, plotting, out, fig4, fig4_times):
    """Run reproduce's figure writer with stand-in trajectories for the swap and robot panels."""
    from deadlock_cbf import Controller, builtin, simulate

    traj = simulate(builtin("head-on"), Controller("adaptive"), steps=30)
    runs = {"paper": {m: traj for m in ("clf-cbf", "deadlock-resolution", "adaptive")}}
    figures(plotting, out, runs, runs, fig4, fig4_times)
