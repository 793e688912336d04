"""Executors behind concurrent.futures.Executor: serial, a process pool, or Dask.

Only this module imports Dask (the optional extra `atcrf[dask]`): `--executor dask` starts a
LocalCluster of `jobs` single-threaded worker processes, `--scheduler ADDRESS` joins a running
cluster instead. Tasks are module-level functions over picklable data and every worker writes
straight into the shared store, so a Dask cluster needs the workspace on a shared filesystem.
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Callable, Iterator
from concurrent.futures import BrokenExecutor, Executor, Future, ProcessPoolExecutor

EXECUTORS = ("serial", "process", "dask")


class SerialExecutor(Executor):
    """Runs each task at submit time, in this process: simplest to debug and to profile."""

    def submit(self, fn: Callable, /, *args, **kwargs) -> Future:
        future: Future = Future()
        try:
            future.set_result(fn(*args, **kwargs))
        except BaseException as exc:  # noqa: BLE001 - delivered through the future, as a pool would
            if isinstance(exc, KeyboardInterrupt):
                raise
            future.set_exception(exc)
        return future


class ProcessPool(Executor):
    """A process pool that replaces itself when a worker dies (killed, out of memory, a crash in
    native code): the tasks in flight then fail with BrokenExecutor, and later tasks get a
    fresh pool instead of failing too."""

    def __init__(self, jobs: int):
        import multiprocessing

        self.jobs = jobs
        self.context = multiprocessing.get_context("forkserver")
        self.pool = ProcessPoolExecutor(max_workers=jobs, mp_context=self.context)

    def submit(self, fn: Callable, /, *args, **kwargs) -> Future:
        try:
            return self.pool.submit(fn, *args, **kwargs)
        except BrokenExecutor:
            self.pool.shutdown(wait=False, cancel_futures=True)
            self.pool = ProcessPoolExecutor(max_workers=self.jobs, mp_context=self.context)
            return self.pool.submit(fn, *args, **kwargs)

    def shutdown(self, wait: bool = True, *, cancel_futures: bool = False) -> None:
        self.pool.shutdown(wait=wait, cancel_futures=cancel_futures)

    def terminate(self) -> None:
        """Kill the workers now (ProcessPoolExecutor has no public way before Python 3.14).

        Committed entries are complete; the killed tasks' temporary folders are swept next run."""
        for process in list((getattr(self.pool, "_processes", None) or {}).values()):
            process.terminate()
        self.pool.shutdown(wait=True, cancel_futures=True)


def default_jobs() -> int:
    return max(1, len(os.sched_getaffinity(0)))


@contextlib.contextmanager
def open_executor(kind: str, jobs: int | None = None, scheduler: str | None = None) -> Iterator[Executor]:
    from stages.errors import UsageError

    if scheduler is not None and kind != "dask":
        raise UsageError("--scheduler needs --executor dask")
    jobs = jobs or default_jobs()
    if kind == "serial":
        yield SerialExecutor()
    elif kind == "process":
        pool = ProcessPool(jobs)
        try:
            yield pool
        except BaseException:  # Ctrl-C or an error: stop now rather than finish queued tasks
            pool.terminate()
            raise
        pool.shutdown(wait=True)
    elif kind == "dask":
        with dask_executor(jobs, scheduler) as executor:
            yield executor
    else:
        raise UsageError(f"--executor {kind}: expected one of {', '.join(EXECUTORS)}")


@contextlib.contextmanager
def dask_executor(jobs: int, scheduler: str | None) -> Iterator[Executor]:
    try:
        from distributed import Client, LocalCluster
    except ImportError:
        from stages.errors import UsageError

        raise UsageError("--executor dask needs the optional extra: pip install 'atcrf[dask]'") from None
    if scheduler is not None:
        with Client(scheduler) as client:
            yield client.get_executor(pure=False)
        return
    with LocalCluster(n_workers=jobs, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        with Client(cluster) as client:
            yield client.get_executor(pure=False)
