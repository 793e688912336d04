"""Executors behind concurrent.futures.Executor: serial, a process pool, or Dask.

Only this module imports Dask (the optional extra `atcrf[dask]`): `--executor dask` starts a
LocalCluster of `jobs` single-threaded worker processes, `--scheduler ADDRESS` joins a running
cluster instead. Tasks are module-level functions over picklable data and every worker writes
straight into the shared store, so a Dask cluster needs the workspace on a shared filesystem.

Every executor runs a task inside `one_thread()`: BLAS and OpenMP pools run one thread, so a
task's floating-point reductions are summed in one order whatever the executor, the worker's
threads or the machine's cores (a multi-threaded BLAS splits a long dot product into per-thread
partial sums, and the fit's weights then differ in their last bits, then in what they decide).
"""

from __future__ import annotations

import contextlib
import os
import threading
from collections.abc import Callable, Iterator
from concurrent.futures import BrokenExecutor, Executor, Future, ProcessPoolExecutor

from threadpoolctl import threadpool_limits

EXECUTORS = ("serial", "process", "dask")
# read by BLAS and OpenMP runtimes when they load: a library first loaded inside a task (scipy's
# own OpenBLAS, say) starts with one thread too
THREAD_VARIABLES = (
    "OMP_NUM_THREADS",
    "OPENBLAS_NUM_THREADS",
    "MKL_NUM_THREADS",
    "BLIS_NUM_THREADS",
    "VECLIB_MAXIMUM_THREADS",
)


class OneThread:
    """Pins the process's BLAS and OpenMP pools to one thread while any task runs in it.

    Threadpoolctl limits the libraries already loaded, the environment variables the ones loaded
    during the task. The pools are process-wide and a Dask worker may run several tasks in threads
    at once, so the first task to enter pins and the last to leave restores."""

    def __init__(self) -> None:
        self.lock = threading.Lock()
        self.depth = 0
        self.saved: dict[str, str | None] = {}
        self.limiter: threadpool_limits | None = None

    @contextlib.contextmanager
    def __call__(self) -> Iterator[None]:
        with self.lock:
            if self.depth == 0:
                self.saved = {name: os.environ.get(name) for name in THREAD_VARIABLES}
                os.environ.update(dict.fromkeys(THREAD_VARIABLES, "1"))
                self.limiter = threadpool_limits(limits=1)
            self.depth += 1
        try:
            yield
        finally:
            with self.lock:
                self.depth -= 1
                if self.depth == 0:
                    assert self.limiter is not None
                    self.limiter.restore_original_limits()
                    for name, value in self.saved.items():
                        if value is None:
                            os.environ.pop(name, None)
                        else:
                            os.environ[name] = value


one_thread = OneThread()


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
