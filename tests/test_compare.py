"""``benchmarks/compare.py``: two runs of the same instances compared instance by instance (docs/liveness.md)."""

from __future__ import annotations

import csv
import importlib.util
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

SCRIPT = Path(__file__).resolve().parents[1] / "benchmarks" / "compare.py"
spec = importlib.util.spec_from_file_location("compare", SCRIPT)
compare = importlib.util.module_from_spec(spec)  # type: ignore[arg-type]
spec.loader.exec_module(compare)  # type: ignore[union-attr]

FIELDS = ["label", "method", "variant", "seed", "reached", "time_s"]


def _sweep(folder: Path, runs: list[tuple[str, str, str, int, float | None]]) -> Path:
    """A sweep folder whose results.csv holds ``runs`` (label, method, variant, seed, time or None: not home)."""
    folder.mkdir()
    with (folder / "results.csv").open("w", newline="") as fh:
        w = csv.DictWriter(fh, FIELDS)
        w.writeheader()
        for label, method, variant, seed, t in runs:
            w.writerow({"label": label, "method": method, "variant": variant, "seed": seed,
                        "reached": t is not None, "time_s": "" if t is None else t})
    return folder


def test_per_instance_ratios_home_counts_and_flips(tmp_path):
    """Runs are matched by (label, method, seed); the ratios are over the runs home in both; a run in one file only
    is left out; a changed outcome is a flip; a parameter variant is named beside its method."""
    rng = np.random.default_rng(7)
    t0 = rng.uniform(10.0, 40.0, 6)
    k = rng.uniform(0.7, 1.4, 6)
    before = [("gap N=6", "adaptive", "roundabout", s, float(t)) for s, t in zip(range(201, 207), t0)]
    after = [("gap N=6", "adaptive", "roundabout", s, float(t * f)) for s, t, f in zip(range(201, 207), t0, k)]
    before[0] = before[0][:4] + (None,)  # 201: gained
    after[1] = after[1][:4] + (None,)  # 202: lost
    after.append(("gap N=6", "adaptive", "roundabout", 299, 5.0))  # in one file only
    before.append(("gap N=6", "adaptive", "roundabout alpha=2.5", 201, 20.0))
    after.append(("gap N=6", "adaptive", "roundabout alpha=2.5", 201, 30.0))
    a = compare.load_runs(_sweep(tmp_path / "a", before))
    b = compare.load_runs(_sweep(tmp_path / "b", after))
    rows = {r["method"]: r for r in compare.compare(a, b)}
    r = rows["adaptive"]
    assert (r["n"], r["home_before"], r["home_after"], r["both"]) == (6, 5, 5, 4)
    assert r["median"] == pytest.approx(np.median(k[2:]))
    assert r["geomean"] == pytest.approx(np.exp(np.mean(np.log(k[2:]))))
    assert rows["adaptive (roundabout alpha=2.5)"]["median"] == pytest.approx(1.5)
    assert [(key[2], tb is None, ta is None) for key, tb, ta in compare.flips(a, b)] == [(201, True, False),
                                                                                       (202, False, True)]
    assert compare.compare(a, b, methods=["deadlock-resolution"]) == []
    assert compare.flips(a, b, methods=["deadlock-resolution"]) == []


def test_an_evidence_file_against_a_sweep_folder_from_the_command_line(tmp_path):
    """An evidence.json (ORCA's rows left out) compares with a sweep folder; the report gives the totals."""
    rows = [{"label": "dense N=20", "formulation": "roundabout", "method": m, "seed": 3, "reached": True, "time": t}
            for m, t in [("adaptive", 20.0), ("orca", 10.0)]]
    (tmp_path / "evidence.json").write_text(json.dumps({"rows": rows}))
    _sweep(tmp_path / "new", [("dense N=20", "adaptive", "roundabout", 3, 25.0)])
    done = subprocess.run([sys.executable, str(SCRIPT), str(tmp_path / "evidence.json"), str(tmp_path / "new"),
                           "--flips"], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert "| dense N=20 | adaptive | 1 → 1 of 1 | 1.250 | 1.250 |" in done.stdout
    assert "adaptive: 1 → 1 of 1 runs with every agent home" in done.stdout
    assert "orca" not in done.stdout


def test_a_suffix_matches_a_variant_class_to_its_base(tmp_path):
    """--suffix: AFTER's classes ending in it are compared with BEFORE's of the label without it; AFTER's other
    classes are left out; a suffix no label has is a one-line error."""
    _sweep(tmp_path / "base", [("gap N=2", "adaptive", "roundabout", 51, 12.0),
                               ("gap N=3", "adaptive", "roundabout", 51, 14.0)])
    _sweep(tmp_path / "gen", [("gap N=2 · unicycles", "adaptive", "roundabout", 51, 15.0),
                              ("gap N=3 · scale 10", "adaptive", "roundabout", 51, 14.0),
                              ("gap N=3", "adaptive", "roundabout", 51, 99.0)])
    done = subprocess.run([sys.executable, str(SCRIPT), str(tmp_path / "base"), str(tmp_path / "gen"),
                           "--suffix", " · unicycles"], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert "| gap N=2 | adaptive | 1 → 1 of 1 | 1.250 |" in done.stdout
    assert "gap N=3" not in done.stdout
    bad = subprocess.run([sys.executable, str(SCRIPT), str(tmp_path / "base"), str(tmp_path / "gen"),
                          "--suffix", " · scale 3"], capture_output=True, text=True, timeout=120)
    assert bad.returncode != 0 and "no class label" in bad.stderr and "scale 3" in bad.stderr


def test_bad_paths_and_disjoint_runs_are_one_line_errors(tmp_path):
    """A path without results, two runs that share no instance, or a file of another shape stop with a message
    naming them."""
    missing = subprocess.run([sys.executable, str(SCRIPT), str(tmp_path / "nowhere"), str(tmp_path)],
                             capture_output=True, text=True, timeout=120)
    assert missing.returncode != 0 and "no results at" in missing.stderr and "nowhere" in missing.stderr
    _sweep(tmp_path / "a", [("gap N=2", "adaptive", "roundabout", 1, 10.0)])
    _sweep(tmp_path / "b", [("gap N=2", "adaptive", "roundabout", 2, 10.0)])
    disjoint = subprocess.run([sys.executable, str(SCRIPT), str(tmp_path / "a"), str(tmp_path / "b")],
                              capture_output=True, text=True, timeout=120)
    assert disjoint.returncode != 0 and "share no run" in disjoint.stderr
    (tmp_path / "other.csv").write_text("a,b\n1,2\n")
    other = subprocess.run([sys.executable, str(SCRIPT), str(tmp_path / "other.csv"), str(tmp_path / "b")],
                           capture_output=True, text=True, timeout=120)
    assert other.returncode != 0 and "other.csv" in other.stderr and "is not a sweep's results.csv" in other.stderr
    assert "Traceback" not in other.stderr


def test_the_totals_test_gained_against_lost_and_the_time_ratios(tmp_path):
    """Per method: the gained and lost runs with the exact McNemar p-value (ten gained, none lost: 2 · 2⁻¹⁰; three
    each way: 1), and the Wilcoxon signed-rank p-value of the log time ratios over the runs home in both (eight
    runs all slower: the exact 2 · 2⁻⁸; unchanged runs left out, every run unchanged: 1); the report prints them."""
    rng = np.random.default_rng(11)
    t0 = rng.uniform(10.0, 40.0, 8)
    slower = rng.uniform(1.05, 1.5, 8)
    before = [("dense N=20", "adaptive", "roundabout", s, None) for s in range(10)]
    after = [("dense N=20", "adaptive", "roundabout", s, float(t)) for s, t in zip(range(10), rng.uniform(9, 30, 10))]
    before += [("dense N=20", "adaptive", "roundabout", 20 + s, float(t)) for s, t in enumerate(t0)]
    after += [("dense N=20", "adaptive", "roundabout", 20 + s, float(t * f))
              for s, (t, f) in enumerate(zip(t0, slower))]
    before += [("gap N=2", "adaptive", "roundabout", 40, 12.0)]  # unchanged: left out of the signed ranks
    after += [("gap N=2", "adaptive", "roundabout", 40, 12.0)]
    for s in range(6):  # three gained, three lost
        t = float(rng.uniform(10, 20))
        before.append(("gap N=6", "deadlock-resolution", "roundabout", s, t if s < 3 else None))
        after.append(("gap N=6", "deadlock-resolution", "roundabout", s, None if s < 3 else t))
    before.append(("gap N=6", "deadlock-resolution", "roundabout", 9, 14.5))
    after.append(("gap N=6", "deadlock-resolution", "roundabout", 9, 14.5))
    a = compare.load_runs(_sweep(tmp_path / "a", before))
    b = compare.load_runs(_sweep(tmp_path / "b", after))
    sig = compare.significance(a, b)
    ad, dr = sig["adaptive"], sig["deadlock-resolution"]
    assert (ad["gained"], ad["lost"], ad["both"]) == (10, 0, 9)
    assert ad["p_outcome"] == pytest.approx(2 * 0.5 ** 10)
    assert ad["p_time"] == pytest.approx(2 * 0.5 ** 8)
    assert ad["geomean"] == pytest.approx(np.exp(np.mean(np.log(np.r_[slower, 1.0]))))
    assert (dr["gained"], dr["lost"], dr["p_outcome"], dr["both"], dr["p_time"]) == (3, 3, 1.0, 1, 1.0)
    done = subprocess.run([sys.executable, str(SCRIPT), str(tmp_path / "a"), str(tmp_path / "b")],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert "adaptive: 9 → 19 of 19 runs with every agent home (gained 10, lost 0: McNemar p = 0.00)" in done.stdout
    assert "Wilcoxon p = 0.0078" in done.stdout
