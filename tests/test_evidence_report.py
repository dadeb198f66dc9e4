"""``benchmarks/evidence.py``'s tables: a sweep with a parameter grid (benchmarks/rate.yaml) gets its variants side
by side, each cell "home/runs, median s (× ORCA's, paired, on how many instances)"; ``--render`` writes the tables of
an evidence.json again without running anything."""

from __future__ import annotations

import argparse
import importlib.util
import json
import sys
from pathlib import Path

import pytest

SCRIPT = Path(__file__).resolve().parents[1] / "benchmarks" / "evidence.py"
sys.path.insert(0, str(SCRIPT.parent))
spec = importlib.util.spec_from_file_location("evidence_script", SCRIPT)
evidence = importlib.util.module_from_spec(spec)  # type: ignore[arg-type]
spec.loader.exec_module(evidence)  # type: ignore[union-attr]


def _row(label: str, form: str, method: str, seed: int, time: float | None) -> dict:
    return {"label": label, "formulation": form, "method": method, "seed": seed, "reached": time is not None,
            "collisions": 0, "min_separation": 0.01, "time": time, "path_ratio": 1.1, "fallbacks": 0,
            "zeta_switches": 2, "zeta_high_s": 0.5, "steps": 100, "budget": 3000, "zigzag": 0.0,
            "free_flight": 10.0, "us_per_agent_step": 50.0, "wall_s": 1.0}


def test_a_grids_variants_are_side_by_side_with_orca():
    rows = [_row("gap N=3", "roundabout alpha=3.0", "adaptive", s, t) for s, t in ((1, 14.0), (2, 16.0), (3, None))]
    rows += [_row("gap N=3", "roundabout alpha=6.0", "adaptive", s, t) for s, t in ((1, 12.0), (2, 13.0), (3, 11.0))]
    rows += [_row("gap N=3", "peer", "orca", s, 10.0) for s in (1, 2, 3)]
    table = evidence.aggregate(rows)
    lines = evidence.by_variant(table)
    assert lines[2] == "| case | adaptive, roundabout alpha=3.0 | adaptive, roundabout alpha=6.0 | ORCA |"
    assert lines[4] == "| gap N=3 | 2/3, 15.0 s (1.5× on 2) | 3/3, 12.0 s (1.2× on 3) | 3/3, 10.0 s |"
    text = evidence.markdown(table, evidence.efficiency(rows), rows, 1.0)
    assert "(no run of the default formulation's names)" in text and lines[4] in text


def test_the_suites_own_formulations_get_no_variant_table():
    rows = [_row("gap N=3", "roundabout", m, 1, 14.0) for m in ("adaptive", "deadlock-resolution")]
    rows.append(_row("gap N=3", "roundabout track", "adaptive", 1, 20.0))
    table = evidence.aggregate(rows)
    assert evidence.by_variant(table) == []
    assert "| gap N=3 | 1/1, 14.0 s | 1/1, 14.0 s | – | 1/1, 20.0 s | – | – |" in evidence.markdown(
        table, [], rows, 1.0)


def test_the_rate_sweep_is_a_grid_over_alpha():
    sweep = evidence.load(False, None, SCRIPT.parent / "rate.yaml")
    variants = {t.variant for t in sweep.tasks if t.method != "orca"}
    assert variants == {f"roundabout alpha={a}" for a in ("3.0", "6.0", "12.0")}
    assert {t.label for t in sweep.tasks} >= {"gap N=3", "intersection N=12", "platoons N=18"}


def _paired_rows() -> list[dict]:
    ours = [_row("gap N=6", "roundabout", "adaptive", s, t) for s, t in ((1, 10.0), (2, 30.0), (3, 12.0), (4, None))]
    return ours + [_row("gap N=6", "peer", "orca", s, t) for s, t in ((1, 10.0), (2, None), (3, 4.0), (4, 5.0))]


def test_the_time_against_orca_is_paired_on_the_instances_both_bring_home():
    table = evidence.aggregate(_paired_rows())
    v = table["gap N=6 | roundabout | adaptive"]
    # instances 1 and 3: 10/10 and 12/4 — median 2.0 on 2 (the ratio of the medians would be 12/5 = 2.4)
    assert (v["vs_orca"], v["vs_orca_n"]) == (2.0, 2)
    assert table["gap N=6 | peer | orca"]["vs_orca"] is None
    assert "| gap N=6 | 3/4, 12.0 s (2.0× on 2) | – | – | – | 3/4, 5.0 s | – |" in evidence.side_by_side(table)


def test_render_writes_the_tables_again_from_an_evidence_json(tmp_path):
    (tmp_path / "evidence.json").write_text(json.dumps({"rows": _paired_rows(), "table": {}, "efficiency": [],
                                                         "wall_s": 12.0}))
    evidence.render(tmp_path / "evidence.json", argparse.ArgumentParser())
    text = (tmp_path / "evidence.md").read_text()
    assert "(2.0× on 2)" in text and "re-rendered from evidence.json, nothing run; the run: 12 s of wall time" in text
    assert json.loads((tmp_path / "evidence.json").read_text())["table"]["gap N=6 | roundabout | adaptive"][
        "vs_orca_n"] == 2


def test_render_refuses_a_file_that_is_not_an_evidence_json(tmp_path, capsys):
    bad = tmp_path / "notes.json"
    bad.write_text("[1, 2]")
    with pytest.raises(SystemExit):
        evidence.render(bad, argparse.ArgumentParser())
    assert f"--render {bad}: not a readable evidence.json" in capsys.readouterr().err
    assert not (tmp_path / "evidence.md").exists()


def test_zeta_switches_per_agent_and_second_are_a_column_and_a_dash_where_a_file_predates_them():
    rows = [{**_row("gap N=3", "roundabout", "adaptive", s, 14.0), "zeta_switch_rate": rate}
            for s, rate in ((1, 0.2), (2, 0.3))]
    text = evidence.markdown(evidence.aggregate(rows), [], rows, 1.0)
    assert "| fallbacks | ζ switches | ζ switches /agent/s | time ζ>½ (s) |" in text
    assert "| 0 | 2.0 | 0.25 | 0.5 |" in text
    old = [_row("gap N=3", "roundabout", "adaptive", 1, 14.0)]  # an evidence.json written before the field
    assert "| 0 | 2.0 | — | 0.5 |" in evidence.markdown(evidence.aggregate(old), [], old, 1.0)


def test_every_agents_mean_time_is_a_column_the_median_over_the_runs_home():
    rows = [{**_row("gap N=3", "roundabout", "adaptive", s, t), "mean_time": m}
            for s, t, m in ((1, 14.0, 9.0), (2, 16.0, 12.0), (3, None, None), (4, 15.0, 11.0))]
    table = evidence.aggregate(rows)
    assert table["gap N=3 | roundabout | adaptive"]["mean_time_median_s"] == 11.0  # the run not home left out
    text = evidence.markdown(table, [], rows, 1.0)
    assert "| time to goal (max / median, s) | mean time to goal (median, s) | path ratio |" in text
    assert "| 16.0 / 15.0 | 11.0 | 1.10 |" in text
    old = [_row("gap N=3", "roundabout", "adaptive", 1, 14.0)]  # an evidence.json written before the field
    assert "| 14.0 / 14.0 | — | 1.10 |" in evidence.markdown(evidence.aggregate(old), [], old, 1.0)
