"""Sweeps at scale: a sweep file of scenarios × methods × presets × parameter grids × seeded trials, run as pure
seeded tasks on the process pool, Dask, Ray or any ``concurrent.futures.Executor``, one result file per task
(resumable), summarised as CSV/Parquet tables and plots against N.

    >>> from deadlock_cbf.sweep import load_sweep, run_sweep, write_summary
    >>> sweep = load_sweep("examples/sweep.yaml")                        # doctest: +SKIP
    >>> rows = run_sweep(sweep, "out/sweep")                             # doctest: +SKIP
"""

from .engine import run_sweep
from .executors import EXECUTORS, RayExecutor, make_executor
from .spec import Sweep, SweepError, Task, load_sweep, parse_sweep
from .summary import summarize, write_summary

__all__ = ["EXECUTORS", "RayExecutor", "Sweep", "SweepError", "Task", "load_sweep", "make_executor", "parse_sweep",
           "run_sweep", "summarize", "write_summary"]
