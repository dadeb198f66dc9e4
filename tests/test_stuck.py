"""``benchmarks/stuck.py``: each agent not home at the end of a seeded run, and whether it gets home alone."""

from __future__ import annotations

import importlib.util
import re
import subprocess
import sys
from pathlib import Path

import pytest

SCRIPT = Path(__file__).resolve().parents[1] / "benchmarks" / "stuck.py"
spec = importlib.util.spec_from_file_location("stuck", SCRIPT)
stuck = importlib.util.module_from_spec(spec)  # type: ignore[arg-type]
spec.loader.exec_module(stuck)  # type: ignore[union-attr]


@pytest.mark.parametrize("dynamics, scale", [(None, 1.0), ("unicycle", 1.0), (None, 10.0)])
def test_two_agents_head_on_in_a_gap_are_held_by_each_other_not_trapped_alone(dynamics, scale):
    """Plain CLF-CBF stops two agents head-on in a one-agent gap (a many-agent hold): both are reported, each
    pressed on the other, not moving, and each gets home alone from where it stands — as single integrators, as
    unicycles (restarted alone from their poses) and with every length × 10 (reported in radii)."""
    lines = stuck.stuck("gap", 2, "clf-cbf", 3, "roundabout", dynamics=dynamics, scale=scale)
    assert lines[0] == "clf-cbf 3: 2 of 2 not home"
    for i, line in enumerate(lines[1:]):
        other = 1 - i
        assert line.startswith(f"  agent {i}: ") and f"agent {other} at " in line and f"within 1 r: [{other}]" in line
        moved = float(re.search(r"moved ([0-9.]+) in 30 s", line).group(1))  # type: ignore[union-attr]
        assert moved < 0.01 and line.endswith("alone: home")


def test_a_run_that_is_not_method_colon_seed_is_a_clear_error():
    out = subprocess.run([sys.executable, str(SCRIPT), "gap", "2", "adaptive-3"], capture_output=True, text=True)
    assert out.returncode == 2 and "a run is METHOD:SEED (e.g. adaptive:232). Got 'adaptive-3'" in out.stderr


def test_a_sweeps_runs_not_home_are_gone_through_with_their_budget(tmp_path):
    """``--results``: every run of a results.csv not home, with the sweep's step budget; runs home are skipped,
    runs that are not a seeded class with defaults are named and left out."""
    fields = ["label", "scenario", "method", "preset", "params", "seed", "budget", "reached"]
    rows = [["gap N=2", "{'builtin': 'gap', 'agents': 2}", "clf-cbf", "roundabout", "{}", "3", "400", "False"],
            ["gap N=2", "{'builtin': 'gap', 'agents': 2}", "adaptive", "roundabout", "{}", "3", "400", "True"],
            ["gap N=2 fast", "{'builtin': 'gap', 'agents': 2}", "clf-cbf", "roundabout", "{'gamma': 2.0}", "3",
             "400", "False"]]
    path = tmp_path / "results.csv"
    path.write_text("\n".join(",".join(f'"{v}"' for v in row) for row in [fields, *rows]) + "\n")
    lines = stuck.from_results(path, None)
    assert lines[:2] == ["== gap N=2", "clf-cbf 3: 2 of 2 not home"]
    assert all("adaptive" not in line for line in lines)
    assert lines[-1].startswith("gap N=2 fast clf-cbf 3: left out") and "'gamma': 2.0" in lines[-1]
    assert len(lines) == 5  # the header, two agents, the left-out run
    assert stuck.from_results(path, "fast") == lines[-1:]


def test_a_scale_that_is_not_positive_is_a_clear_error():
    out = subprocess.run([sys.executable, str(SCRIPT), "gap", "2", "adaptive:3", "--scale", "-1"],
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 2 and "--scale must be a finite number > 0. Got -1.0" in out.stderr


def test_steps_sets_each_runs_budget():
    """``--steps N``: each run stops after N steps — adaptive, which brings both agents through the gap within the
    class's budget, has both still on their way after 20 steps; a budget below one step is a clear error."""
    out = subprocess.run([sys.executable, str(SCRIPT), "gap", "2", "adaptive:3", "--steps", "20"],
                         capture_output=True, text=True, timeout=300)
    assert out.returncode == 0 and out.stdout.startswith("adaptive 3: 2 of 2 not home"), out.stderr
    assert stuck.stuck("gap", 2, "adaptive", 3, "roundabout") == ["adaptive 3: 0 of 2 not home"]
    out = subprocess.run([sys.executable, str(SCRIPT), "gap", "2", "adaptive:3", "--steps", "0"],
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 2 and "--steps must be a whole number ≥ 1 (the step budget). Got 0" in out.stderr
