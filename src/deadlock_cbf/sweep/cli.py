"""``deadlock-cbf sweep SWEEP.yaml --out DIR [--executor process|dask|ray] [--jobs N] [--address ADDR]``."""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path
from typing import Any

__all__ = ["add_parser", "dispatch"]


def add_parser(sub: Any) -> None:
    sp = sub.add_parser("sweep", help="run a sweep file (scenarios × methods × presets × grids × seeds), resumable")
    sp.add_argument("sweep", help="sweep file (YAML; see deadlock_cbf.sweep.spec or examples/sweep.yaml)")
    sp.add_argument("--out", required=True, help="sweep folder (created; a rerun into it resumes)")
    sp.add_argument("--executor", choices=("process", "dask", "ray"), default="process",
                    help="where tasks run: process pool (default), Dask (extra dask), Ray (extra ray)")
    sp.add_argument("--jobs", type=int, default=None, help="workers (default: the machine's cores, at most 2 per "
                                                           "core); 1 with --executor process runs in this process")
    sp.add_argument("--address", default=None, help="an existing Dask scheduler (tcp://host:8786) or Ray cluster "
                                                    "(host:6379) instead of a local one")
    sp.add_argument("--no-plots", action="store_true", help="tables only")
    sp.add_argument("--dry-run", action="store_true", help="expand and check the sweep, say how many tasks (and how "
                                                           "many are done in --out), run nothing")


def dispatch(args: argparse.Namespace) -> None:
    from .engine import SweepTaskErrors, run_sweep
    from .executors import make_executor
    from .spec import SweepError, load_sweep
    from .summary import write_summary

    sweep = load_sweep(args.sweep)
    if args.address is not None and args.executor == "process":
        raise SweepError("--address is for --executor dask or ray (the process pool runs on this machine)")
    jobs = args.jobs if args.jobs is not None else max(1, os.cpu_count() or 1)
    out = Path(args.out)
    if args.dry_run:
        from .engine import pending

        cases = {t.case for t in sweep.tasks}
        todo = pending(out, sweep.tasks) if (out / "sweep.yaml").is_file() else list(sweep.tasks)
        print(f"sweep {sweep.name!r}: {len(sweep.tasks)} tasks in {len(cases)} cases "
              f"({len({t.label for t in sweep.tasks})} scenarios × methods × variants); "
              f"{len(sweep.tasks) - len(todo)} done in {str(out)!r}, {len(todo)} to run")
        return
    failure = None
    try:
        if args.executor == "process" and jobs == 1:
            rows = run_sweep(sweep, out)
        else:
            with make_executor(args.executor, jobs, args.address) as pool:
                rows = run_sweep(sweep, out, pool, jobs)
    except SweepTaskErrors as e:  # summarise what finished, then report the failures
        rows, failure = e.rows, e
    if not rows:
        raise failure or SweepError("no task finished")
    table, why = write_summary(out, rows, {t.label: t.family for t in sweep.tasks}, plots=not args.no_plots)
    ok = sum(r["successes"] for r in table)
    print(f"sweep {sweep.name!r}: {len(rows)} tasks, {len(table)} cases, {ok} of {len(rows)} runs brought every "
          f"agent home, {sum(r['collisions'] for r in table)} collisions")
    if why:
        print(f"deadlock-cbf: note: no summary.parquet: {why}", file=sys.stderr)
    print(f"wrote {out} (results.csv, summary.csv, summary.md{'' if why else ', summary.parquet'}"
          f"{'' if args.no_plots else ', plots/'})")
    if failure is not None:
        raise failure
