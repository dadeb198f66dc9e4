"""Compare two runs of the same instances, instance by instance — how a variant is screened (docs/liveness.md).

    python benchmarks/compare.py BEFORE AFTER [--flips] [--methods adaptive deadlock-resolution] [--suffix TEXT]

BEFORE and AFTER are each a sweep folder (its ``results.csv``, from ``deadlock-cbf sweep``) or an evidence file
(``evidence.json``, from ``benchmarks/evidence.py``). Runs are matched by (class label, method, seed); for each class
and method the table gives the runs with every agent home before → after, and over the runs home in both, the
slowest agent's time after / before per instance: median, geometric mean, quartiles. The instances of a chaotic
class move by ±30 % between neighbouring parameter values (docs/liveness.md), so a variant is judged on these
per-instance ratios over many instances, not on one class's median time. The totals per method test whether the
variant changed anything beyond that churn: the runs it gained and lost, with the exact two-sided McNemar p-value
(a sign test on the changed outcomes: with as many gained as lost, p = 1), and the geometric mean of the time
ratios over every run home in both, with the two-sided Wilcoxon signed-rank p-value of their logarithms (ties at
ratio 1, unchanged runs, left out). ``--flips`` lists every run whose outcome changed. ORCA's rows are left out;
a formulation or parameter variant other than the default ``roundabout`` is named beside its method. ``--suffix TEXT``
compares the classes of AFTER whose labels end in TEXT with BEFORE's classes of the label without it (e.g. the
generalization set's "gap N=2 · unicycles" with the hold-out's "gap N=2"), and leaves AFTER's other classes out.
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
from collections import defaultdict
from pathlib import Path

import numpy as np
from scipy import stats

Key = tuple[str, str, int]  # (class label, method, seed)


def load_runs(path: str | Path) -> dict[Key, float | None]:
    """{(label, method, seed): the slowest agent's time to goal [s], None where not every agent got home}."""
    p = Path(path)
    if p.is_dir():
        p = p / "results.csv"
    if not p.is_file():
        raise SystemExit(f"compare: no results at {path!r}: give a sweep folder with results.csv or an evidence.json")
    runs: dict[Key, float | None] = {}
    try:
        if p.suffix == ".json":
            for r in json.loads(p.read_text())["rows"]:
                if r["method"] != "orca":
                    key = (r["label"], _method(r["method"], r.get("formulation", "roundabout")), int(r["seed"] or 0))
                    runs[key] = float(r["time"]) if r["reached"] else None
            return runs
        with p.open(newline="") as fh:
            for r in csv.DictReader(fh):
                key = (r["label"], _method(r["method"], r["variant"]), int(r["seed"] or 0))
                runs[key] = float(r["time_s"]) if r["reached"] == "True" else None
    except (KeyError, TypeError, ValueError) as e:  # a file of another shape: say which, not a traceback
        raise SystemExit(f"compare: {str(p)!r} is not a sweep's results.csv or an evidence.json ({type(e).__name__}: "
                         f"{e}): give the files deadlock-cbf sweep or benchmarks/evidence.py wrote") from None
    return runs


def _method(method: str, variant: str) -> str:
    """The method's name, with its formulation or parameter variant where that is not the default roundabout."""
    return method if variant == "roundabout" else f"{method} ({variant})"


def strip_suffix(runs: dict[Key, float | None], suffix: str) -> dict[Key, float | None]:
    """The runs whose class label ends in ``suffix``, labelled without it."""
    return {(k[0][:-len(suffix)], k[1], k[2]): t for k, t in runs.items() if suffix and k[0].endswith(suffix)}


def compare(before: dict[Key, float | None], after: dict[Key, float | None],
            methods: list[str] | None = None) -> list[dict]:
    """One row per (label, method) over the runs in both: n, home before, home after, and the per-instance time
    ratios after / before over the runs home in both (median, geometric mean, q25, q75; NaN where none)."""
    groups: dict[tuple[str, str], list[Key]] = defaultdict(list)
    for k in before.keys() & after.keys():
        if methods is None or k[1] in methods:
            groups[k[:2]].append(k)
    rows = []
    for (label, method), keys in sorted(groups.items()):
        ratios = np.array([a / b for a, b in ((after[k], before[k]) for k in keys) if a is not None and b is not None])
        stats = (np.median(ratios), np.exp(np.mean(np.log(ratios))), *np.quantile(ratios, [0.25, 0.75])) \
            if ratios.size else (np.nan,) * 4
        rows.append({"label": label, "method": method, "n": len(keys),
                     "home_before": sum(before[k] is not None for k in keys),
                     "home_after": sum(after[k] is not None for k in keys),
                     "both": int(ratios.size), "median": stats[0], "geomean": stats[1], "q25": stats[2],
                     "q75": stats[3]})
    return rows


def flips(before: dict[Key, float | None], after: dict[Key, float | None],
          methods: list[str] | None = None) -> list[tuple[Key, float | None, float | None]]:
    """The runs in both (of ``methods``, default all) whose outcome changed: (key, time before, time after), sorted."""
    return sorted((k, before[k], after[k]) for k in before.keys() & after.keys()
                  if (before[k] is None) != (after[k] is None) and (methods is None or k[1] in methods))


def significance(before: dict[Key, float | None], after: dict[Key, float | None],
                 methods: list[str] | None = None) -> dict[str, dict]:
    """Per method over the runs in both: ``gained`` and ``lost`` (runs whose every agent got home only after, only
    before), ``p_outcome`` the exact two-sided McNemar p-value of gained against lost (1 where none changed),
    ``both`` the runs home in both, ``geomean`` their time ratios' geometric mean and ``p_time`` the two-sided
    Wilcoxon signed-rank p-value of the log ratios, unchanged runs (ratio 1) left out (1 where every run is
    unchanged; NaN where none is home in both)."""
    out: dict[str, dict] = {}
    for m in sorted({k[1] for k in before.keys() & after.keys() if methods is None or k[1] in methods}):
        keys = [k for k in before.keys() & after.keys() if k[1] == m]
        changed = flips(before, after, [m])
        gained = sum(b is None for _, b, _ in changed)
        lost = len(changed) - gained
        p_out = stats.binomtest(gained, gained + lost, 0.5).pvalue if gained + lost else 1.0
        logs = np.array([np.log(after[k] / before[k]) for k in keys  # type: ignore[operator]
                         if before[k] is not None and after[k] is not None])
        moved = logs[logs != 0.0]
        if not logs.size:
            geo, p_time = np.nan, np.nan
        else:
            geo = float(np.exp(logs.mean()))
            p_time = float(stats.wilcoxon(moved).pvalue) if moved.size else 1.0
        out[m] = {"gained": gained, "lost": lost, "p_outcome": float(p_out), "both": int(logs.size),
                  "geomean": geo, "p_time": p_time}
    return out


def report(rows: list[dict], sig: dict[str, dict] | None = None) -> list[str]:
    """The comparison as Markdown lines, with the totals per method."""
    lines = ["| class | method | home before → after | per-instance time ratio: median | geometric mean | q25–q75 |",
             "|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['label']} | {r['method']} | {r['home_before']} → {r['home_after']} of {r['n']} | "
                     f"{r['median']:.3f} | {r['geomean']:.3f} | {r['q25']:.2f}–{r['q75']:.2f} |")
    totals: dict[str, list[int]] = defaultdict(lambda: [0, 0, 0])
    for r in rows:
        t = totals[r["method"]]
        t[0], t[1], t[2] = t[0] + r["home_before"], t[1] + r["home_after"], t[2] + r["n"]
    lines.append("")
    for m, (b, a, n) in sorted(totals.items()):
        line = f"{m}: {b} → {a} of {n} runs with every agent home"
        if sig is not None and m in sig:
            t = sig[m]
            line += (f" (gained {t['gained']}, lost {t['lost']}: McNemar p = {t['p_outcome']:.2f}); over the "
                     f"{t['both']} home in both, time ratio geometric mean {t['geomean']:.3f}, "
                     f"Wilcoxon p = {t['p_time']:.2g}")
        lines.append(line)
    return lines


def _time(t: float | None) -> str:
    return "–" if t is None else f"{t:.1f} s"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("before", help="a sweep folder (results.csv) or an evidence.json")
    ap.add_argument("after", help="the same instances, run with the variant")
    ap.add_argument("--methods", nargs="+", help="only these methods (default: every method in both)")
    ap.add_argument("--flips", action="store_true", help="also list every run whose outcome changed")
    ap.add_argument("--suffix", help="match AFTER's labels ending in this text to BEFORE's labels without it")
    args = ap.parse_args(argv)
    before, after = load_runs(args.before), load_runs(args.after)
    if args.suffix is not None:
        after = strip_suffix(after, args.suffix)
        if not after:
            raise SystemExit(f"compare: no class label in {args.after!r} ends in {args.suffix!r}")
    rows = compare(before, after, args.methods)
    if not rows:
        raise SystemExit(f"compare: {args.before!r} and {args.after!r} share no run (class label, method, seed)")
    lines = report(rows, significance(before, after, args.methods))
    if args.flips:
        lines += ["", "Outcome changed (time before → after, – not home):"]
        lines += [f"- {k[0]}, {k[1]}, seed {k[2]}: {_time(b)} → {_time(a)}"
                  for k, b, a in flips(before, after, args.methods)]
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
