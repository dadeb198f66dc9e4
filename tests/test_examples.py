"""Every example file loads and runs: no collision, and every agent home (the files are meant to be copied)."""

from __future__ import annotations

from pathlib import Path

import pytest

from deadlock_cbf import Controller, compute_metrics, load_scenario, preset, simulate

EXAMPLES = sorted(p for p in (Path(__file__).parents[1] / "examples").glob("*.yaml") if p.name != "sweep.yaml")


def test_there_are_examples():
    assert {p.name for p in EXAMPLES} >= {"fleet.yaml", "crossing_with_walker.yaml", "safety_filter.yaml"}


@pytest.mark.parametrize("path", EXAMPLES, ids=[p.stem for p in EXAMPLES])
def test_example_runs_safely_to_the_goals(path):
    sc = load_scenario(path)
    p = preset(sc.preset or "roundabout").replace(**dict(sc.params))
    m = compute_metrics(simulate(sc, Controller("adaptive", p), stop_when_settled=True))
    assert m["collisions"] == 0 and m["outcome"] == "reached", (m["outcome"], m["min_separation"])


def test_example_sweep_expands_and_its_tasks_run(tmp_path):
    """examples/sweep.yaml: 8 sizes × 3 methods × 2 CLF variants × 10 trials; one trial of every method and
    variant of the smallest circle, run through the engine, brings every agent home (clf-cbf stalls, safely)."""
    import dataclasses

    from deadlock_cbf.sweep import load_sweep, run_sweep

    sweep = load_sweep(Path(__file__).parents[1] / "examples" / "sweep.yaml")
    assert len(sweep.tasks) == 8 * 3 * 2 * 10
    few = tuple(t for t in sweep.tasks if t.label == "circle-swap N=4" and t.trial == 1)
    rows = run_sweep(dataclasses.replace(sweep, tasks=few), tmp_path / "s", progress=False)
    assert len(rows) == 6 and all(r["collisions"] == 0 for r in rows)
    assert {r["method"]: r["reached"] for r in rows} == {"adaptive": True, "deadlock-resolution": True,
                                                          "clf-cbf": False}
