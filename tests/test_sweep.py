"""Sweeps: expansion and seeding, results equal to a direct run, resumable after a kill, the same on every
executor, clear errors, and a folder the tool did not write never touched."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

from deadlock_cbf import Controller, builtin, compute_metrics, preset, simulate
from deadlock_cbf.sweep import SweepError, load_sweep, make_executor, parse_sweep, run_sweep, write_summary

SMALL = {"name": "small", "seed": 11, "runs": [{
    "scenarios": [{"builtin": "circle-swap", "agents": [3, 4]}, {"builtin": "dense-crowd", "agents": 6,
                                                                  "density": 0.08}],
    "methods": ["adaptive", "clf-cbf"], "params": {"alpha": 0.7, "q": 6.0}, "grid": {"gamma": [0.8, 1.3]},
    "trials": 2, "steps": 120}]}


def _stable(rows):
    """Rows without what depends on the machine's speed."""
    return [{k: v for k, v in r.items() if k not in ("wall_s", "us_per_agent_step")} for r in rows]


def test_expansion_and_seeds_keyed_on_the_task_not_its_place():
    sweep = parse_sweep(SMALL)
    assert len(sweep.tasks) == 3 * 2 * 2 * 2  # scenarios × methods × gamma values × trials
    by = {}
    for t in sweep.tasks:
        by.setdefault((t.label, t.trial), set()).add(t.seed)
    assert all(len(s) == 1 for s in by.values())  # every method and parameter meets the same instance
    assert len({next(iter(s)) for s in by.values()}) == len(by)  # distinct instances
    reordered = dict(SMALL, runs=[dict(SMALL["runs"][0], methods=["clf-cbf", "adaptive"],
                                       scenarios=SMALL["runs"][0]["scenarios"][::-1])])
    again = parse_sweep(reordered)
    assert {(t.id, t.seed) for t in again.tasks} == {(t.id, t.seed) for t in sweep.tasks}
    other_root = parse_sweep(dict(SMALL, seed=12))
    assert {t.seed for t in other_root.tasks}.isdisjoint({t.seed for t in sweep.tasks})


def test_explicit_seeds_symmetric_instance_and_orca_only_where_it_applies():
    sweep = parse_sweep({"runs": [{"scenarios": ["head-on", "sphere-swap"], "methods": ["adaptive", "orca"],
                                   "seeds": [3, 5], "symmetric": True}]})
    seeds = sorted((t.label, t.method, -1 if t.seed is None else t.seed) for t in sweep.tasks)
    assert [s for s in seeds if s[0] == "head-on"] == [("head-on", m, s) for m in ("adaptive", "orca")
                                                        for s in (-1, 3, 5)]
    assert {t.method for t in sweep.tasks if t.label == "sphere-swap"} == {"adaptive"}  # ORCA is 2-D only
    assert {t.preset for t in sweep.tasks if t.method == "orca"} == {None}


def test_a_task_gives_what_a_direct_run_gives():
    sweep = parse_sweep(SMALL)
    task = next(t for t in sweep.tasks if t.label == "circle-swap N=4" and t.method == "adaptive"
                and t.params["gamma"] == 1.3 and t.trial == 2)
    from deadlock_cbf.sweep.tasks import run_tasks

    (row,) = run_tasks([task], None)
    assert task.params == {"alpha": 0.7, "q": 6.0, "gamma": 1.3}
    traj = simulate(builtin("circle-swap", 4, task.seed), Controller("adaptive", preset("roundabout").replace(
        gamma=1.3, alpha=0.7, q=6.0)), steps=120, stop_when_settled=True)
    m = compute_metrics(traj)
    assert row["final_distance_mean"] == m["mean_final_distance"] and row["collisions"] == m["collisions"]
    assert row["reached"] == m["all_reached"] and row["steps"] == m["steps"]


def test_zeta_switches_per_agent_and_second_count_every_crossing_of_a_half():
    """The issue's "ζ switches per agent per second": every crossing of ζ_i = ½ by any agent, over N × the run's
    duration — counted here agent by agent, on a run with dt ≠ 0.05 s that stops before its budget."""
    import dataclasses

    sc = dataclasses.replace(builtin("circle-swap", 5, 3), dt=0.04)
    traj = simulate(sc, Controller("adaptive", preset("roundabout")), steps=700, stop_when_settled=True)
    m = compute_metrics(traj)
    zeta = np.asarray(traj.zeta)
    crossings = sum(int((zeta[k, i] > 0.5) != (zeta[k + 1, i] > 0.5))
                    for i in range(sc.n_agents) for k in range(zeta.shape[0] - 1))
    assert m["all_reached"] and 0 < traj.steps < 700 and crossings > 0
    assert m["zeta_switches"] == crossings
    assert m["zeta_switch_rate"] == pytest.approx(crossings / (5 * traj.steps * 0.04), rel=1e-12)
    from deadlock_cbf.sweep.summary import summarize
    from deadlock_cbf.sweep.tasks import run_tasks

    spec = {"runs": [{"scenarios": [{"builtin": "circle-swap", "agents": 4}], "methods": ["adaptive"], "trials": 2,
                      "steps": 300}]}
    rows = run_tasks(list(parse_sweep(spec).tasks), None)
    assert all(r["zeta_switches"] > 0 for r in rows)
    assert [r["zeta_switch_rate"] for r in rows] == [
        pytest.approx(r["zeta_switches"] / (4 * r["steps"] * 0.05), rel=1e-12) for r in rows]
    assert summarize(rows)[0]["zeta_switch_rate_mean"] == pytest.approx(np.mean([r["zeta_switch_rate"] for r in rows]))


def test_batched_trials_equal_the_same_trials_alone(tmp_path):
    spec = {"runs": [{"scenarios": [{"builtin": "circle-swap", "agents": 4}], "methods": ["adaptive"],
                      "trials": 3, "steps": 400, "stop_when_settled": False}]}
    alone = run_sweep(parse_sweep(spec), tmp_path / "a", progress=False)
    spec["runs"][0]["batch"] = 3
    together = run_sweep(parse_sweep(spec), tmp_path / "b", progress=False)
    assert _stable(alone) == _stable(together)
    assert all(r["reached"] for r in alone)


#: a local Ray instance binds its gRPC servers to every interface (measured with ray 2.61, whatever the node address),
#: and tests here listen on 127.0.0.1 only: the Ray check runs when asked for, e.g. on a machine without a network
RAY_OPT_IN = "DEADLOCK_CBF_TEST_RAY"


def test_identical_across_executors_and_summarised(tmp_path):
    pytest.importorskip("distributed")
    sweep = parse_sweep(SMALL)
    inline = run_sweep(sweep, tmp_path / "inline", progress=False)
    for kind in ("process", "dask"):  # Dask's LocalCluster: scheduler, nannies and workers on 127.0.0.1
        with make_executor(kind, 2) as pool:
            rows = run_sweep(sweep, tmp_path / kind, pool, progress=False)
        assert _stable(rows) == _stable(inline), kind
    table, why = write_summary(tmp_path / "inline", inline, {t.label: t.family for t in sweep.tasks})
    assert why is None
    import pyarrow.parquet as pq

    pq_table = pq.read_table(tmp_path / "inline" / "summary.parquet").to_pylist()
    assert len(pq_table) == len(table) == 3 * 2 * 2 and pq_table[0]["trials"] == 2
    csv_lines = (tmp_path / "inline" / "summary.csv").read_text().splitlines()
    assert len(csv_lines) == 1 + len(table) and csv_lines[0].startswith("family,label,agents,variant,method")
    plots = sorted(p.name for p in (tmp_path / "inline" / "plots").iterdir())
    assert plots == ["circle_swap.png"]  # the only family with more than one N


@pytest.mark.skipif(not os.environ.get(RAY_OPT_IN), reason=f"a local Ray instance listens on every interface; set "
                                                            f"{RAY_OPT_IN}=1 to run it")
def test_ray_gives_the_same_results_as_in_process(tmp_path):
    pytest.importorskip("ray")
    sweep = parse_sweep(SMALL)
    inline = run_sweep(sweep, tmp_path / "inline", progress=False)
    with make_executor("ray", 2) as pool:
        assert pool.submit(divmod, 7, 2).result() == (3, 1)  # any callable, builtins included
        rows = run_sweep(sweep, tmp_path / "ray", pool, progress=False)
    assert _stable(rows) == _stable(inline)


def _ctrl_c_on() -> None:
    signal.pthread_sigmask(signal.SIG_UNBLOCK, [signal.SIGINT])
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def test_killed_and_resumed_sweep_finishes_with_the_same_results(tmp_path):
    spec = {"name": "resume", "seed": 5, "runs": [{"scenarios": [{"builtin": "circle-swap", "agents": [3, 4, 5]}],
                                                   "methods": ["adaptive", "deadlock-resolution"], "trials": 3,
                                                   "steps": 300}]}
    path = tmp_path / "resume.yaml"
    path.write_text(yaml.safe_dump(spec))
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "deadlock_cbf.cli", "sweep", str(path), "--out", str(out), "--jobs", "1"]
    # a child inherits ignored and blocked signals: start it with Ctrl-C delivered, whatever this process set
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, preexec_fn=_ctrl_c_on)
    try:
        deadline = time.monotonic() + 240
        while time.monotonic() < deadline and len(list((out / "tasks").glob("*.json"))) < 4:
            time.sleep(0.2)
            assert proc.poll() is None, "the sweep ended before it could be interrupted"
        status = Path(f"/proc/{proc.pid}/status")
        masks = [ln for ln in status.read_text().splitlines() if ln.startswith("Sig")] if status.exists() else []
        proc.send_signal(signal.SIGINT)
        assert proc.wait(timeout=60) != 0, masks
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    first = {p.name: p.stat().st_mtime_ns for p in (out / "tasks").glob("*.json")}
    assert 4 <= len(first) < 18
    assert not list((out / "tasks").glob("*.part"))  # nothing half-written
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    after = {p.name: p.stat().st_mtime_ns for p in (out / "tasks").glob("*.json")}
    assert len(after) == 18 and all(after[k] == v for k, v in first.items())  # finished ones not rerun
    assert f"{18 - len(first)} of 18 tasks to run ({len(first)} done before)" in done.stderr
    resumed = _stable(json.loads(p.read_text()) for p in sorted((out / "tasks").glob("*.json")))
    fresh = tmp_path / "fresh"
    run_sweep(load_sweep(path), fresh, progress=False)
    assert resumed == _stable(json.loads(p.read_text()) for p in sorted((fresh / "tasks").glob("*.json")))


def test_a_folder_the_tool_did_not_write_is_refused_and_untouched(tmp_path):
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "notes.txt").write_text("keep")
    with pytest.raises(SweepError, match="not a sweep folder"):
        run_sweep(parse_sweep(SMALL), mine, progress=False)
    assert [p.name for p in mine.iterdir()] == ["notes.txt"]


@pytest.mark.parametrize("spec, message", [
    ([1, 2], "a sweep file is a mapping"),
    ({"runs": []}, "non-empty list"),
    ({"runs": [{"scenarios": ["nope"]}]}, "does not exist"),
    ({"runs": [{"scenarios": [{"builtin": "nope"}]}]}, "unknown built-in 'nope'"),
    ({"runs": [{"scenarios": ["head-on"], "methods": ["fast"]}]}, "unknown method 'fast'"),
    ({"runs": [{"scenarios": ["head-on"], "presets": ["x"]}]}, "unknown preset 'x'"),
    ({"runs": [{"scenarios": ["head-on"], "grid": {"gama": [1, 2]}}]}, "unknown parameter name"),
    ({"runs": [{"scenarios": ["head-on"], "grid": {"gamma": [-1]}}]}, "gamma must be > 0"),
    ({"runs": [{"scenarios": ["head-on"], "trials": 2, "seeds": [1]}]}, "not both"),
    ({"runs": [{"scenarios": ["head-on"], "trials": -1}]}, "trials must be an integer >= 0"),
    ({"runs": [{"scenarios": [{"builtin": "circle-swap", "density": 0.2}]}]}, "density applies to dense-crowd"),
    ({"runs": [{"scenarios": [{"builtin": "dense-crowd", "density": 0.9}]}]}, "area fraction in"),
    ({"runs": [{"scenarios": ["head-on"], "colour": 1}]}, "unknown key"),
    ({"runs": [{"scenarios": ["head-on"], "steps": 0}]}, "steps must be an integer >= 1"),
    ({"runs": [{"scenarios": [{"builtin": "crossing", "agents": 3}]}]}, "crossing.*even number"),
    ({"runs": [{"scenarios": [{"builtin": "head-on", "agents": 5}]}]}, "fixed number of agents"),
])
def test_bad_sweep_files_get_one_line_errors(spec, message):
    with pytest.raises(SweepError, match=message) as e:
        parse_sweep(spec)
    assert "\n" not in str(e.value)


def test_cli_errors_are_one_line(tmp_path, capsys):
    from deadlock_cbf.cli import main

    bad = tmp_path / "bad.yaml"
    bad.write_text("runs:\n  - scenarios: [head-on]\n    methods: [adaptive\n")
    assert main(["sweep", str(bad), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "bad.yaml:" in err and "not valid YAML" in err
    ok = tmp_path / "ok.yaml"
    ok.write_text("scenarios: [head-on]\n")
    assert main(["sweep", str(ok), "--out", str(tmp_path / "o"), "--executor", "process", "--address", "x:1"]) == 2
    assert "--address is for" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


def test_scenario_files_resolve_beside_the_sweep_file(tmp_path):
    root = Path(__file__).parents[1]
    sweep_file = tmp_path / "s.yaml"
    example = root / "examples" / "bounded_crowd.yaml"
    sweep_file.write_text(yaml.safe_dump({"scenarios": [{"file": os.path.relpath(example, tmp_path)}],
                                          "methods": ["adaptive"], "steps": 5}))
    sweep = load_sweep(sweep_file)
    (row,) = run_sweep(sweep, tmp_path / "o", progress=False)
    assert row["label"] == "bounded_crowd" and row["agents"] >= 2 and np.isfinite(row["min_separation"])


def test_dry_run_counts_without_running(tmp_path, capsys):
    from deadlock_cbf.cli import main

    path = tmp_path / "s.yaml"
    path.write_text(yaml.safe_dump(SMALL))
    assert main(["sweep", str(path), "--out", str(tmp_path / "o"), "--dry-run"]) == 0
    out = capsys.readouterr().out
    assert "24 tasks in 12 cases" in out and "0 done" in out and "24 to run" in out
    assert not (tmp_path / "o").exists()
    run_sweep(parse_sweep(SMALL), tmp_path / "o", progress=False)
    assert main(["sweep", str(path), "--out", str(tmp_path / "o"), "--dry-run"]) == 0
    again = capsys.readouterr().out
    assert "24 done" in again and "0 to run" in again


def test_a_failing_task_does_not_stop_the_sweep_and_is_retried_on_rerun(tmp_path, monkeypatch, capsys):
    """One task raises: the others finish and are summarised, the command exits 2 naming the failed task, its
    result is not kept — and a rerun, the cause fixed, runs only that task."""
    import deadlock_cbf.sweep.tasks as tasks_mod
    from deadlock_cbf.cli import main

    spec = {"scenarios": [{"builtin": "circle-swap", "agents": 3}], "methods": ["adaptive"], "seeds": [1, 2, 3],
            "steps": 60, "batch": 3}
    path = tmp_path / "s.yaml"
    path.write_text(yaml.safe_dump(spec))
    real = tasks_mod.result_row

    def flaky(task, traj):
        if task.seed == 2:
            raise FloatingPointError("a bad step")
        return real(task, traj)

    monkeypatch.setattr(tasks_mod, "result_row", flaky)
    argv = ["sweep", str(path), "--out", str(tmp_path / "o"), "--jobs", "1", "--no-plots"]
    assert main(argv) == 2
    out, err = capsys.readouterr()
    last = err.strip().splitlines()[-1]  # after the progress bar: the one-line error
    assert last.startswith("deadlock-cbf: error: 1 of 3 tasks failed (first: circle-swap N=3, adaptive, seed 2: "
                           "FloatingPointError: a bad step)")
    assert "sweep 'sweep': 2 tasks, 1 cases" in out
    assert len(list((tmp_path / "o" / "tasks").glob("*.json"))) == 2
    assert len((tmp_path / "o" / "summary.csv").read_text().splitlines()) == 2  # header + the one case
    monkeypatch.setattr(tasks_mod, "result_row", real)
    assert main(argv) == 0
    assert "1 of 3 tasks to run (2 done before)" in capsys.readouterr().err


def test_results_of_other_code_are_rerun_not_mixed_in(tmp_path, monkeypatch):
    """A sweep folder resumed after the package's sources changed reruns every task (a row carries the hash of the
    code that wrote it); a worker running other code than the driver is named, not taken for a finished task."""
    import deadlock_cbf.sweep.engine as engine_mod
    from deadlock_cbf.sweep.engine import pending
    from deadlock_cbf.sweep.tasks import code_fingerprint

    spec = {"scenarios": [{"builtin": "circle-swap", "agents": 3}], "methods": ["adaptive"], "seeds": [1, 2],
            "steps": 40, "batch": 2}
    sweep = parse_sweep(spec)
    out = tmp_path / "o"
    rows = run_sweep(sweep, out, progress=False)
    code = code_fingerprint()
    assert len(code) == 16 and all(r["code"] == code for r in rows)
    assert pending(out, sweep.tasks) == []
    monkeypatch.setattr(engine_mod, "code_fingerprint", lambda: "0123456789abcdef")  # the driver's code changed
    assert pending(out, sweep.tasks) == list(sweep.tasks)
    with pytest.raises(SweepError, match=f"run by other deadlock-cbf code \\(sources {code}, this driver's "
                                         "0123456789abcdef\\); install the same version on every worker"):
        run_sweep(sweep, out, progress=False)  # the in-process worker still writes with the real sources' hash
    monkeypatch.undo()
    assert pending(out, sweep.tasks) == []


def test_a_relabelled_case_reuses_its_runs_under_the_new_label(tmp_path):
    spec = {"scenarios": [{"builtin": "circle-swap", "agents": 3, "label": "three"}], "methods": ["clf-cbf"],
            "seeds": [1], "steps": 20}
    first = run_sweep(parse_sweep(spec), tmp_path / "o", progress=False)
    spec["scenarios"][0]["label"] = "three on a circle"
    sweep = parse_sweep(spec)
    from deadlock_cbf.sweep.engine import pending

    assert pending(tmp_path / "o", sweep.tasks) == []  # nothing to run again
    again = run_sweep(sweep, tmp_path / "o", progress=False)
    assert [r["label"] for r in first] == ["three"] and [r["label"] for r in again] == ["three on a circle"]
    assert _stable(again) == [dict(r, label="three on a circle") for r in _stable(first)]


def test_the_evidence_script_takes_a_sweep_of_another_shape(tmp_path):
    """``benchmarks/evidence.py --sweep`` on a sweep with a ``params`` variant and no free flight writes its tables
    (the variant under its own name) instead of failing after every task has run."""
    spec = {"name": "other-shape", "runs": [{"scenarios": [{"builtin": "gap", "agents": 2, "label": "gap N=2"}],
                                             "methods": ["adaptive"], "presets": ["roundabout"],
                                             "params": {"alpha": 2.5}, "seeds": [1], "symmetric": False,
                                             "steps": 200, "free_flight": False}]}
    path = tmp_path / "other.yaml"
    path.write_text(yaml.safe_dump(spec))
    script = Path(__file__).resolve().parents[1] / "benchmarks" / "evidence.py"
    done = subprocess.run([sys.executable, str(script), "--sweep", str(path), "--out", str(tmp_path / "out"),
                           "--work", str(tmp_path / "work"), "--jobs", "1"], capture_output=True, text=True,
                          timeout=600)
    assert done.returncode == 0, done.stderr
    rows = json.loads((tmp_path / "out" / "evidence.json").read_text())["rows"]
    assert [(r["formulation"], r["free_flight"]) for r in rows] == [("roundabout alpha=2.5", None)]
    assert "roundabout alpha=2.5" in (tmp_path / "out" / "evidence.md").read_text()
