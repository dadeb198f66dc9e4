"""The sweep driver: expand, skip what is done, submit batches to an executor, collect, summarise.

The sweep folder::

    DIR/sweep.yaml             the sweep file as last run (a rerun with an edited file reuses every finished task
                               it still contains: results are keyed by what a task is, not where it stands)
    DIR/tasks/<id>.json        one result per task, written atomically by the worker that ran it
    DIR/trajectories/<id>.npz  each task's trajectory (save_trajectories: true)
    DIR/results.csv            every task's row;  DIR/summary.csv (.parquet), summary.md, plots/*.png

A killed sweep (Ctrl-C, a lost worker, a power cut) loses only the tasks that were running: rerun the same command.
A result is finished only for the code that wrote it: each row carries a hash of the package's sources
(:func:`~deadlock_cbf.sweep.tasks.code_fingerprint`), and a rerun with other code runs the task again.
A task that raises is reported (:class:`SweepTaskErrors`, after every other task has run) and not kept, so a rerun
tries it again.
"""

from __future__ import annotations

import json
import sys
import time
from collections.abc import Callable, Sequence
from concurrent.futures import Executor, Future, as_completed
from pathlib import Path
from typing import Any

from ..outputs import MARKER
from .spec import Sweep, SweepError, Task
from .tasks import RESULT_VERSION, build_scenario, code_fingerprint, run_tasks, write_atomic

__all__ = ["run_sweep", "pending", "batches", "open_folder", "load_rows", "warm_up", "SweepTaskErrors"]


def open_folder(out: Path, sweep: Sweep) -> None:
    """Make ``out`` a sweep folder, or accept it as one (a rerun); refuse a folder holding anything else."""
    out = out.expanduser()
    if out.exists() and not out.is_dir():
        raise SweepError(f"--out {str(out)!r} exists and is not a folder; choose another path")
    if out.is_dir() and any(out.iterdir()) and not (out / "sweep.yaml").is_file():
        raise SweepError(f"--out {str(out)!r} is not empty and not a sweep folder; choose a new folder")
    if out.is_dir() and (out / "sweep.yaml").is_file() and not (out / MARKER).is_file():
        raise SweepError(f"--out {str(out)!r} has a sweep.yaml this tool did not write; choose a new folder")
    (out / "tasks").mkdir(parents=True, exist_ok=True)
    (out / MARKER).write_text("sweep\n")
    write_atomic(out / "sweep.yaml", lambda f: f.write(sweep.text.encode()))


def load_rows(out: Path, tasks: Sequence[Task]) -> dict[str, dict[str, Any]]:
    """The finished tasks' rows by id (a result of another result version, or written by other code — another
    :func:`code_fingerprint` — counts as not finished)."""
    rows, code = {}, code_fingerprint()
    for t in tasks:
        p = out / "tasks" / f"{t.id}.json"
        if p.is_file():
            try:
                row = json.loads(p.read_text())
            except (OSError, ValueError):
                continue  # unreadable: run it again (results are written atomically, so this is foreign damage)
            if row.get("version") == RESULT_VERSION and row.get("code") == code:
                rows[t.id] = row
    return rows


def pending(out: Path | None, tasks: Sequence[Task]) -> list[Task]:
    """The tasks without a finished result in ``out``."""
    done = load_rows(out, tasks) if out is not None else {}
    return [t for t in tasks if t.id not in done]


def batches(tasks: Sequence[Task]) -> list[list[Task]]:
    """Seeded trials of one case grouped ``task.batch`` at a time (simulated together); the largest first, so the
    long runs do not start last."""
    by_case: dict[tuple[Any, ...], list[Task]] = {}
    for t in tasks:
        by_case.setdefault(t.case, []).append(t)
    out = [group[i:i + group[0].batch] for group in by_case.values() for i in range(0, len(group), group[0].batch)]
    return sorted(out, key=lambda b: -(_size(b[0]) * (b[0].steps or 1000) * len(b)))


def _size(t: Task) -> int:
    n = t.scenario.get("agents")
    return int(n) if n is not None else 4


def warm_up(tasks: Sequence[Task]) -> float:
    """Compile (or load from numba's cache) the kernels the sweep needs, once, in this process, before workers
    start — so that workers load them rather than compile each its own.  Returns the seconds it took."""
    from ..controller import Controller
    from ..params import preset
    from ..simulator import simulate

    t0 = time.perf_counter()
    seen = set()
    for t in tasks:
        if t.method == "orca":
            continue
        sc = build_scenario(t.scenario, None, t.base)
        key = (t.method, t.preset, json.dumps(dict(t.params), sort_keys=True, default=str), sc.dim, sc.dynamics,
               sc.obstacles_r.size > 0)
        if key in seen:
            continue
        seen.add(key)
        simulate(sc, Controller(t.method, preset(t.preset or "").replace(**{**sc.params, **t.params})), steps=2)
    return time.perf_counter() - t0


def run_sweep(sweep: Sweep, out: str | Path, executor: Executor | None = None, jobs: int = 1,
              progress: bool = True, on_row: Callable[[dict[str, Any]], None] | None = None) -> list[dict[str, Any]]:
    """Run every unfinished task of ``sweep`` into the folder ``out`` and return every task's row, in the sweep's
    order.  ``executor``: any ``concurrent.futures.Executor`` (default: in this process, one batch at a time).

    Ctrl-C stops at once: finished results stay, running ones are dropped, a rerun resumes.
    """
    out = Path(out)
    open_folder(out, sweep)
    failed: list[dict[str, Any]] = []
    todo = pending(out, sweep.tasks)
    total, done0 = len(sweep.tasks), len(sweep.tasks) - len(todo)
    bar = _bar(total, done0, progress)
    try:
        if todo:
            warm = warm_up(todo)
            if progress:
                print(f"sweep: {len(todo)} of {total} tasks to run ({done0} done before); kernels ready in "
                      f"{warm:.1f} s", file=sys.stderr, flush=True)
        work = batches(todo)
        if executor is None:
            for b in work:
                for row in run_tasks(b, out, sweep.save_trajectories):
                    _tick(bar, on_row, row, failed)
        else:
            futures: list[Future[Any]] = [executor.submit(run_tasks, b, str(out), sweep.save_trajectories)
                                          for b in work]
            try:
                for f in as_completed(futures):
                    for row in f.result():
                        _tick(bar, on_row, row, failed)
            except BaseException:
                for f in futures:
                    f.cancel()
                raise
    except KeyboardInterrupt:
        bar.close()
        done = len(load_rows(out, sweep.tasks))
        raise SweepError(f"interrupted: {done} of {total} tasks are done and kept in {str(out)!r}; run the same "
                         f"command again to resume") from None
    bar.close()
    rows = load_rows(out, sweep.tasks)
    if failed:
        first = failed[0]
        raise SweepTaskErrors(
            f"{len(failed)} of {total} tasks failed (first: {first['label']}, {first['method']}, seed "
            f"{first['seed']}: {first['error']}); the {len(rows)} finished ones are kept in {str(out)!r} — fix the "
            f"cause and rerun the same command to run the failed ones again",
            [_labelled(rows[t.id], t) for t in sweep.tasks if t.id in rows], failed)
    missing = [t.id for t in sweep.tasks if t.id not in rows]
    if missing:
        other = _code_of(out / "tasks" / f"{missing[0]}.json")
        if other is not None and other != code_fingerprint():
            raise SweepError(f"task {missing[0]} was run by other deadlock-cbf code (sources {other}, this driver's "
                             f"{code_fingerprint()}); install the same version on every worker and rerun")
        raise SweepError(f"{len(missing)} task(s) left no result in {str(out / 'tasks')!r} (e.g. {missing[0]}); "
                         f"is the folder shared with every worker?")
    return [_labelled(rows[t.id], t) for t in sweep.tasks]


def _labelled(row: dict[str, Any], task: Task) -> dict[str, Any]:
    """A finished task's row under the label the sweep file gives it now (the label names a run; it is not part of
    what determines the result, :attr:`Task.key`, so a relabelled case reuses its runs)."""
    return {**row, "label": task.label}


def _code_of(path: Path) -> str | None:
    """The code fingerprint a result file names (None: no readable result there)."""
    try:
        code = json.loads(path.read_text()).get("code")
    except (OSError, ValueError, AttributeError):
        return None
    return str(code) if code is not None else None


class SweepTaskErrors(SweepError):
    """Some tasks raised: ``rows`` holds the finished tasks' rows (sweep order), ``failed`` the failed ones'."""

    def __init__(self, message: str, rows: list[dict[str, Any]], failed: list[dict[str, Any]]) -> None:
        super().__init__(message)
        self.rows, self.failed = rows, failed


def _tick(bar: Any, on_row: Callable[[dict[str, Any]], None] | None, row: dict[str, Any],
          failed: list[dict[str, Any]]) -> None:
    bar.update(1)
    if "error" in row:
        failed.append(row)
    elif on_row is not None:
        on_row(row)


def _bar(total: int, done: int, show: bool) -> Any:
    from tqdm import tqdm

    return tqdm(total=total, initial=done, desc="sweep", unit="task", disable=not show, file=sys.stderr,
                smoothing=0.05, dynamic_ncols=True)
