"""Where sweep tasks run: the standard process pool, Dask, Ray, or any ``concurrent.futures.Executor``.

* ``process`` (default): ``ProcessPoolExecutor`` with spawned workers (a fork after numba's threads have started
  is unsafe), BLAS/OpenMP/numba threads pinned to 1 per worker (the sweep is parallel across tasks, not within).
* ``dask``: a ``distributed.Client`` executor — on the scheduler ``address`` given (``tcp://host:8786``), else on a
  ``LocalCluster`` of ``jobs`` single-threaded worker processes on 127.0.0.1 (extra ``dask``).
* ``ray``: Ray tasks behind the same interface — on the cluster ``address`` given, else a local instance of
  ``jobs`` CPUs (extra ``ray``; a local instance's servers listen on every interface, as Ray 2.61 does whatever
  node address it is given).

Every worker must see the sweep folder (on a cluster: a shared file system); it writes its results there.
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Callable, Iterator
from concurrent.futures import Executor, Future, ProcessPoolExecutor
from typing import Any

from .spec import SweepError

__all__ = ["EXECUTORS", "make_executor", "PinnedProcessPool", "RayExecutor", "THREAD_VARIABLES"]

EXECUTORS = ("process", "dask", "ray")
#: the thread counts pinned to 1 in every worker
THREAD_VARIABLES = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS")


@contextlib.contextmanager
def pinned_threads() -> Iterator[None]:
    """One BLAS/OpenMP/numba thread in every process started inside (the variables are read at import)."""
    old = {k: os.environ.get(k) for k in THREAD_VARIABLES}
    os.environ.update({k: "1" for k in THREAD_VARIABLES})
    try:
        yield
    finally:
        for k, v in old.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


class PinnedProcessPool(ProcessPoolExecutor):
    """A spawned process pool whose workers start with one BLAS/OpenMP/numba thread each: the variables are set
    only while a worker may be started (in ``submit``), so this process's own numba never sees them change."""

    def submit(self, fn: Callable[..., Any], /, *args: Any, **kwargs: Any) -> Future[Any]:
        with pinned_threads():
            return super().submit(fn, *args, **kwargs)


@contextlib.contextmanager
def make_executor(kind: str, jobs: int, address: str | None = None) -> Iterator[Executor]:
    """An executor of ``kind`` with ``jobs`` workers (``address``: an existing Dask scheduler or Ray cluster),
    shut down — and any cluster it started stopped — on exit."""
    if kind not in EXECUTORS:
        raise SweepError(f"unknown executor {kind!r}; choose one of {', '.join(EXECUTORS)}")
    if isinstance(jobs, bool) or not isinstance(jobs, int) or jobs < 1:
        raise SweepError(f"--jobs must be a positive integer. Got {jobs!r}")
    if kind == "process":
        import multiprocessing

        with PinnedProcessPool(max_workers=jobs, mp_context=multiprocessing.get_context("spawn")) as pool:
            yield pool
    elif kind == "dask":
        with _dask(jobs, address) as pool:
            yield pool
    else:
        with _ray(jobs, address) as pool:
            yield pool


@contextlib.contextmanager
def _dask(jobs: int, address: str | None) -> Iterator[Executor]:
    try:
        from distributed import Client, LocalCluster
    except ImportError:
        raise SweepError('the dask executor needs dask.distributed: pip install "deadlock-cbf[dask]"') from None
    if address is not None:
        with Client(address) as client:
            yield client.get_executor()
        return
    env = {k: "1" for k in THREAD_VARIABLES}
    with LocalCluster(n_workers=jobs, threads_per_worker=1, processes=True, host="127.0.0.1",
                      dashboard_address=None, env=env) as cluster, Client(cluster) as client:
        yield client.get_executor(pure=False)


@contextlib.contextmanager
def _ray(jobs: int, address: str | None) -> Iterator[Executor]:
    try:
        import ray
    except ImportError:
        raise SweepError('the ray executor needs ray: pip install "deadlock-cbf[ray]"') from None
    started = not ray.is_initialized()
    if started:
        env = {"env_vars": {k: "1" for k in THREAD_VARIABLES}}
        if address is not None:
            ray.init(address=address, runtime_env=env, log_to_driver=False)
        else:
            ray.init(num_cpus=jobs, include_dashboard=False, runtime_env=env, log_to_driver=False,
                     _node_ip_address="127.0.0.1")
    try:
        yield RayExecutor()
    finally:
        if started:
            ray.shutdown()


class RayExecutor(Executor):
    """``concurrent.futures`` over Ray tasks: ``submit`` runs ``fn(*args, **kwargs)`` — any picklable callable,
    builtins included — as a remote task of one CPU and returns its ``ObjectRef.future()``."""

    def __init__(self) -> None:
        import ray

        self._apply = ray.remote(num_cpus=1, max_retries=0)(_apply)

    def submit(self, fn: Callable[..., Any], /, *args: Any, **kwargs: Any) -> Future[Any]:
        return self._apply.remote(fn, args, kwargs).future()


def _apply(fn: Callable[..., Any], args: tuple[Any, ...], kwargs: dict[str, Any]) -> Any:
    return fn(*args, **kwargs)
