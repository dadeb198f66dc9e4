"""Every example file loads and runs: no collision, and every agent home (the files are meant to be copied)."""

from __future__ import annotations

from pathlib import Path

import pytest

from deadlock_cbf import Controller, compute_metrics, load_scenario, preset, simulate

EXAMPLES = sorted((Path(__file__).parents[1] / "examples").glob("*.yaml"))


def test_there_are_examples():
    assert {p.name for p in EXAMPLES} >= {"fleet.yaml", "crossing_with_walker.yaml", "safety_filter.yaml"}


@pytest.mark.parametrize("path", EXAMPLES, ids=[p.stem for p in EXAMPLES])
def test_example_runs_safely_to_the_goals(path):
    sc = load_scenario(path)
    p = preset(sc.preset or "roundabout").replace(**dict(sc.params))
    m = compute_metrics(simulate(sc, Controller("adaptive", p), stop_when_settled=True))
    assert m["collisions"] == 0 and m["outcome"] == "reached", (m["outcome"], m["min_separation"])
