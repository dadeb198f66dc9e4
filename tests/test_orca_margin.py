"""``benchmarks/orca_margin.py``: ORCA planning on inflated radii, beside this library's evidence."""

from __future__ import annotations

import importlib.util
import json
import sys
from pathlib import Path

import pytest

pytest.importorskip("pyrvo")

SCRIPT = Path(__file__).resolve().parents[1] / "benchmarks" / "orca_margin.py"
sys.path.insert(0, str(SCRIPT.parent))  # its _report helper
spec = importlib.util.spec_from_file_location("orca_margin", SCRIPT)
orca_margin = importlib.util.module_from_spec(spec)  # type: ignore[arg-type]
spec.loader.exec_module(orca_margin)  # type: ignore[union-attr]


def test_the_classes_are_the_suites_2d_seeded_ones():
    classes = orca_margin.seeded_classes()
    names = {name for name, _, _, _ in classes}
    assert "crowd-3d" not in names and {"gap", "intersection", "obstacle-field", "dense-crowd", "mixed-circle"} <= names
    assert len(classes) == 17 and all(isinstance(n, int) for _, n, _, _ in classes)
    # the labels are the evidence file's: a density appended as the sweep appends it
    suite = SCRIPT.parents[1] / "docs" / "evidence" / "evidence.json"
    labels = {r["label"] for r in json.loads(suite.read_text())["rows"]}
    assert {label for _, _, label, _ in classes} <= labels
    assert ("dense-crowd", 40, "dense crowd N=40 (10 %)", 0.1) in classes


def test_a_margin_slows_orca_and_closes_a_gap_that_fits_the_true_disc():
    """Two agents head-on through a one-agent gap: with a margin of 0.2 radii ORCA still gets both home, later; with
    0.3 the inflated disc no longer fits the gap and they are not home in the budget — what a buffer costs ORCA."""
    (plain,), (some,), (more,) = (orca_margin.orca_runs("gap", 2, [1], m) for m in (0.0, 0.2, 0.3))
    assert plain["home"] and some["home"] and some["time"] > plain["time"] and some["pairs"] == 0
    assert not more["home"] and more["time"] is None


def test_our_columns_come_from_the_evidence_file(tmp_path):
    rows = [{"label": "gap N=2", "formulation": "roundabout", "method": "adaptive", "seed": s, "reached": t is not None,
             "time": t} for s, t in [(1, 12.0), (2, None), (3, 14.0)]]
    rows.append({**rows[0], "formulation": "paper", "time": 99.0})
    path = tmp_path / "evidence.json"
    path.write_text(json.dumps({"rows": rows}))
    assert orca_margin.ours(path, "gap N=2", "adaptive") == (2, 3, 13.0)
    assert orca_margin.ours(path, "gap N=2", "deadlock-resolution") == (0, 0, None)


def test_the_table_has_a_row_per_class_even_of_one_builtin(tmp_path, monkeypatch):
    """Classes of one builtin at different N (gap N = 2 and 3) are separate rows with their own ORCA runs."""
    monkeypatch.setattr(orca_margin, "orca_runs", lambda name, n, seeds, margin, density: [
        {"home": True, "time": 10.0 * n + margin, "pairs": int(margin > 0), "deepest": 0.1 * margin}])
    path = tmp_path / "evidence.json"
    path.write_text(json.dumps({"rows": [{"label": "gap N=2", "formulation": "roundabout", "method": "adaptive",
                                          "seed": 1, "reached": True, "time": 12.0}]}))
    lines = orca_margin.table([("gap", 2, "gap N=2", None), ("gap", 3, "gap N=3", None)], [0.0, 0.5], [1], path, jobs=1)
    assert lines[-2] == "| gap N=2 | 1/1, 12.0 s | 0/0 | 1/1, 20.0 s; none overlap | 1/1, 20.5 s; 1 pairs, 0.05 |"
    assert lines[-1] == "| gap N=3 | 0/0 | 0/0 | 1/1, 30.0 s; none overlap | 1/1, 30.5 s; 1 pairs, 0.05 |"
