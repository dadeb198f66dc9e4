"""A sweep's summary: one row per case (scenario and size × method × preset and overrides) over its trials.

Columns: trials, successes and success rate, the slowest agent's time to goal over the trials in which every agent
reached its goal (median, min, max, 10th and 90th percentile), the mean agent's time (median), time over free flight
(median, where measured), collisions, the smallest separation, fallbacks, ζ switches (mean), µs per agent-step
(median).  Written as CSV, and as Parquet when pyarrow is installed (else the reason is said); plots of success rate
and time to goal against N, per scenario family and method, with min–max bands.
"""

from __future__ import annotations

import csv
import io
import re
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from .tasks import write_atomic

__all__ = ["summarize", "write_summary", "COLUMNS"]

COLUMNS = ("family", "label", "agents", "variant", "method", "trials", "successes", "success_rate",
           "time_median_s", "time_min_s", "time_max_s", "time_p10_s", "time_p90_s", "mean_time_median_s",
           "vs_free_flight_median", "collisions", "min_separation", "fallbacks", "zeta_switches_mean",
           "zeta_switch_rate_mean", "us_per_agent_step_median")


def summarize(rows: Sequence[dict[str, Any]], families: dict[str, str] | None = None) -> list[dict[str, Any]]:
    """One summary row per (label, variant, method), in the order cases first appear in ``rows``."""
    groups: dict[tuple[str, str, str], list[dict[str, Any]]] = {}
    for r in rows:
        groups.setdefault((r["label"], r["variant"], r["method"]), []).append(r)
    out = []
    for (label, variant, method), rs in groups.items():
        times = np.array([r["time_s"] for r in rs if r["time_s"] is not None], dtype=float)
        means = [r["mean_time_s"] for r in rs if r["mean_time_s"] is not None]
        ratios = [r["vs_free_flight"] for r in rs if r.get("vs_free_flight") is not None]
        q = (lambda p, t=times: float(np.percentile(t, p)) if t.size else None)  # noqa: E731
        out.append({
            "family": (families or {}).get(label, label), "label": label, "agents": rs[0]["agents"],
            "variant": variant, "method": method, "trials": len(rs), "successes": sum(r["reached"] for r in rs),
            "success_rate": sum(r["reached"] for r in rs) / len(rs),
            "time_median_s": q(50), "time_min_s": q(0), "time_max_s": q(100), "time_p10_s": q(10),
            "time_p90_s": q(90), "mean_time_median_s": float(np.median(means)) if means else None,
            "vs_free_flight_median": float(np.median(ratios)) if ratios else None,
            "collisions": sum(r["collisions"] for r in rs),
            "min_separation": min(r["min_separation"] for r in rs),
            "fallbacks": sum(r["fallbacks"] for r in rs),
            "zeta_switches_mean": float(np.mean([r["zeta_switches"] for r in rs])),
            "zeta_switch_rate_mean": float(np.mean([r["zeta_switch_rate"] for r in rs])),
            "us_per_agent_step_median": float(np.median([r["us_per_agent_step"] for r in rs])),
        })
    return out


def write_summary(out: Path, rows: Sequence[dict[str, Any]], families: dict[str, str] | None = None,
                  plots: bool = True) -> tuple[list[dict[str, Any]], str | None]:
    """Write results.csv, summary.csv, summary.parquet (or say why not), summary.md and plots into ``out``.
    Returns the summary rows and the reason Parquet was not written (None if it was)."""
    table = summarize(rows, families)
    flat = [{k: (v if not isinstance(v, dict) else repr(v)) for k, v in r.items()} for r in rows]
    _csv(out / "results.csv", flat, list(flat[0]) if flat else [])
    _csv(out / "summary.csv", table, list(COLUMNS))
    why = _parquet(out / "summary.parquet", table)
    write_atomic(out / "summary.md", lambda f: f.write(markdown(table, why).encode()))
    if plots:
        plot_against_n(out / "plots", table)
    return table, why


def _csv(path: Path, rows: Sequence[dict[str, Any]], columns: list[str]) -> None:
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=columns, extrasaction="ignore", lineterminator="\n")
    w.writeheader()
    w.writerows(rows)
    write_atomic(path, lambda f: f.write(buf.getvalue().encode()))


def _parquet(path: Path, table: Sequence[dict[str, Any]]) -> str | None:
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        return 'pyarrow is not installed (pip install "deadlock-cbf[sweep]"); summary.csv has the same table'
    arrow = pa.Table.from_pylist([{c: r[c] for c in COLUMNS} for r in table])
    write_atomic(path, lambda f: pq.write_table(arrow, f))
    return None


def markdown(table: Sequence[dict[str, Any]], parquet_note: str | None = None) -> str:
    f = lambda v, spec=".2f": "—" if v is None else format(v, spec)  # noqa: E731
    lines = ["| case | variant | method | success | time to goal, slowest (median [min, max], s) | vs free flight | "
             "collisions | min sep. | fallbacks | µs/agent-step |", "|---" * 10 + "|"]
    for r in table:
        t = "—" if r["time_median_s"] is None else (f"{r['time_median_s']:.1f} [{r['time_min_s']:.1f}, "
                                                    f"{r['time_max_s']:.1f}]")
        lines.append(f"| {r['label']} | {r['variant']} | {r['method']} | {r['successes']}/{r['trials']} | {t} | "
                     f"{f(r['vs_free_flight_median'])} | {r['collisions']} | {r['min_separation']:.3g} | "
                     f"{r['fallbacks']} | {r['us_per_agent_step_median']:.1f} |")
    if parquet_note:
        lines += ["", f"No summary.parquet: {parquet_note}."]
    return "\n".join(lines) + "\n"


def plot_against_n(folder: Path, table: Sequence[dict[str, Any]]) -> list[Path]:
    """Per scenario family with more than one N: success rate and time to goal (median, min–max band) against N,
    one line per variant and method."""
    by_family: dict[str, list[dict[str, Any]]] = {}
    for r in table:
        by_family.setdefault(r["family"], []).append(r)
    written = []
    for family, rs in by_family.items():
        if len({r["agents"] for r in rs}) < 2:
            continue
        from .. import plotting

        plt = plotting.plt
        fig, (a1, a2) = plt.subplots(1, 2, figsize=(11, 4))
        lines: dict[tuple[str, str], list[dict[str, Any]]] = {}
        for r in rs:
            lines.setdefault((r["variant"], r["method"]), []).append(r)
        for (variant, method), pts in lines.items():
            pts = sorted(pts, key=lambda r: r["agents"])
            n = np.array([p["agents"] for p in pts])
            name = f"{method} [{variant}]"
            color = plotting.METHOD_COLORS.get(method)
            a1.plot(n, [p["success_rate"] for p in pts], "o-", label=name, color=color)
            med, lo, hi = (np.array([np.nan if p[k] is None else p[k] for p in pts], dtype=float)
                           for k in ("time_median_s", "time_min_s", "time_max_s"))
            a2.plot(n, med, "o-", label=f"{name}: median", color=color)
            a2.fill_between(n, lo, hi, alpha=0.2, color=color, label=f"{name}: min–max")
        a1.set(xlabel="number of agents N", ylabel="success rate (every agent home)", ylim=(-0.05, 1.05),
               title=f"{family}: success")
        a2.set(xlabel="number of agents N", ylabel="slowest agent's time to goal [s]",
               title=f"{family}: time to goal (trials that succeeded)")
        for ax in (a1, a2):
            ax.grid(alpha=0.3)
            ax.legend(fontsize="small")
        fig.tight_layout()
        folder.mkdir(parents=True, exist_ok=True)
        path = folder / (re.sub(r"[^A-Za-z0-9]+", "_", family).strip("_") + ".png")
        write_atomic(path, lambda f, fig=fig: fig.savefig(f, format="png", dpi=100))
        plt.close(fig)
        written.append(path)
    return written
