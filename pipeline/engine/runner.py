"""Running a graph: schedule ready instances, take cache hits, isolate failures, show progress.

The scheduler (this process) walks the instances in topological order. An instance is ready
when every dependency is committed; its key is then computed from their output digests and
looked up. A hit is settled at once; a miss becomes a task on the executor, which runs the step
function into a temporary folder and commits it (store.py). At most `max_in_flight` tasks are
submitted at a time and later steps go first, so sessions finish one by one (depth first)
rather than every session's first step before any second step. A step with a `check` (step.py)
waits until all its instances have their inputs, so that one check refuses what cannot run with
one message before any of them starts. A failure fails only the instances
that depend on it; everything independent still runs. A worker process that dies takes its
pool's other tasks with it: the pool is replaced, and those tasks are retried one at a time so
that only the culprit fails. Each settled instance is appended to the
ledger immediately and its entry is already committed, so an interrupted run (Ctrl-C, SIGKILL)
loses nothing: the next run finds the finished work in the cache. A step that fills the disk
fails with the path and the space it needed (stages/disk.py), its partial outputs discarded, and no
further step is started (cache hits still settle): the run after space is freed resumes there.
"""

from __future__ import annotations

import heapq
import shutil
import socket
import threading
import time
import traceback
from collections import Counter
from collections.abc import Callable, Iterable
from concurrent.futures import FIRST_COMPLETED, BrokenExecutor, Executor, Future, wait
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TextIO

from pipeline.engine.digests import DigestCache
from pipeline.engine.executors import one_thread
from pipeline.engine.graph import Graph, Instance, InstanceId
from pipeline.engine.keys import code_digest, instance_key
from pipeline.engine.ledger import RunRecord, utc_now
from pipeline.engine.step import DAMAGE_FACT, Fold, NotRunnable, Ready, SessionRef, Step, StepContext
from pipeline.engine.store import Entry, Store
from stages.disk import is_no_space, step_output_error
from stages.errors import AtcrfError

RAN, CACHED, FAILED = "ran", "cached", "failed"
NOT_RUN = "not run:"  # the error of an instance skipped because something it needs failed


@dataclass
class Task:
    """Everything a worker needs: picklable, no open handles."""

    func: Callable[[StepContext], dict[str, Any] | None]
    step: str
    target: str
    key: str
    ingredients: dict[str, Any]
    params: dict[str, Any]
    inputs: dict[str, Any]
    outputs: tuple[str, ...]
    session: SessionRef | None
    fold: Fold | None
    store_root: Path
    run_id: int
    cpus: int = 1
    code_digest: str | None = None


@dataclass
class TaskResult:
    entry: Entry | None
    seconds: float
    error: str | None = None
    no_space: bool = False  # the step failed because the disk filled


def execute(task: Task) -> TaskResult:
    """Run one step instance into a temporary folder and commit it (runs in a worker), its BLAS
    and OpenMP pools pinned to one thread (executors.one_thread)."""
    store = Store(task.store_root)
    started = time.perf_counter()
    started_at = utc_now()
    temp = store.new_temp(task.step, task.key)
    try:
        ctx = StepContext(
            task.step, task.target, dict(task.params), task.inputs, temp, task.session, task.fold, task.cpus
        )
        with one_thread():  # the same bytes on every executor and any number of cores
            facts = task.func(ctx) or {}
        missing = [name for name in task.outputs if not (temp / name).exists()]
        if missing:
            raise RuntimeError(f"step {task.step} did not write its declared output {', '.join(missing)}")
        seconds = time.perf_counter() - started
        manifest = {
            "ingredients": task.ingredients,
            "run_id": task.run_id,
            "started_at": started_at,
            "seconds": round(seconds, 6),
            "host": socket.gethostname(),
            "facts": facts,
            "code_digest": task.code_digest,
        }
        return TaskResult(store.commit(temp, task.step, task.key, manifest), seconds)
    except Exception as exc:
        seconds = time.perf_counter() - started
        if is_no_space(exc):  # measured before the partial outputs are discarded
            full = step_output_error(temp, store.entry_path(task.step, task.key), exc)
            store.discard(temp)
            return TaskResult(None, seconds, str(full), no_space=True)
        store.discard(temp)
        if isinstance(exc, AtcrfError):
            return TaskResult(None, seconds, str(exc))
        where = traceback.extract_tb(exc.__traceback__)[-1]  # a bug in a step: keep its traceback in the ledger
        return TaskResult(None, seconds, f"{type(exc).__name__}: {exc} ({where.filename}:{where.lineno})")
    except BaseException:
        store.discard(temp)
        raise


@dataclass
class Outcome:
    id: InstanceId
    status: str
    key: str | None
    seconds: float
    error: str | None = None


@dataclass
class Summary:
    run_id: int
    outcomes: list[Outcome]
    seconds: float
    entries: dict[InstanceId, Entry] = field(default_factory=dict)

    def count(self, status: str) -> int:
        return sum(1 for o in self.outcomes if o.status == status)

    def as_dict(self) -> dict[str, Any]:
        return {
            "steps": len(self.outcomes),
            "ran": self.count(RAN),
            "cached": self.count(CACHED),
            "failed": self.count(FAILED),
            "seconds": round(self.seconds, 3),
            "run_id": self.run_id,
        }

    def line(self) -> str:
        d = self.as_dict()
        return f"{d['steps']} steps: {d['ran']} ran, {d['cached']} cached, {d['failed']} failed"

    def failure_lines(self) -> list[str]:
        """One line per distinct failure (not the instances that did not run because of it): the
        instances failing with the same message (a step's check refusing many) share a line."""
        by_error: dict[str, list[InstanceId]] = {}
        for o in self.outcomes:
            if o.status == FAILED and not (o.error or "").startswith(NOT_RUN):
                by_error.setdefault(o.error or "", []).append(o.id)
        lines = []
        for error, ids in by_error.items():
            where = f"{ids[0][0]} {ids[0][1]}" if len(ids) == 1 else f"{ids[0][0]} ({len(ids)} instances)"
            lines.append(f"failed: {where}: {error}")
        return lines


def clock_text(seconds: float) -> str:
    """1:05 or 1:02:05."""
    minutes, secs = divmod(int(round(seconds)), 60)
    hours, minutes = divmod(minutes, 60)
    return f"{hours}:{minutes:02d}:{secs:02d}" if hours else f"{minutes}:{secs:02d}"


class Progress:
    """What a run is doing, on `stream` (stderr; None: silent): the step running, instances done
    of total, cache hits, failures, the time elapsed and an estimate of the time left.

    On a terminal one line with a bar is redrawn in place (\\r); otherwise plain lines, at most
    one every `interval_s` plus one when a step has finished all its instances and a last one, so
    that a log stays readable. Inside `with progress:` a ticker thread keeps it current while a
    long task runs (a serial task blocks the scheduler). The estimate scales the mean seconds of
    each step's instances run so far (of all steps, for a step not run yet) by the wall time per
    second of work, so parallel workers count; cache hits count as no work.
    """

    BAR_WIDTH = 20

    def __init__(
        self,
        ids: Iterable[InstanceId],
        stream: TextIO | None,
        interval_s: float = 5.0,
        clock: Callable[[], float] = time.monotonic,
        width: int | None = None,
    ):
        ids = list(ids)
        self.stream = stream
        self.total = len(ids)
        self.left: Counter[str] = Counter(step for step, _ in ids)  # instances not settled, per step
        self.running: dict[InstanceId, float] = {}  # in flight -> when it started
        self.work: dict[str, list[float]] = {}  # step -> seconds of each instance that ran
        self.done = self.cached = self.failed = 0
        self.clock = clock
        self.started = clock()
        self.shown_at = float("-inf")
        self.tty = bool(stream is not None and stream.isatty())
        self.interval_s = 0.1 if self.tty else interval_s
        self.width = width
        self.lock = threading.Lock()
        self.stopping = threading.Event()
        self.ticker: threading.Thread | None = None
        self.open_line = False  # a terminal line drawn without its newline yet
        self.finished: list[str] = []  # steps whose instances all settled since the last line

    def elapsed(self) -> float:
        return self.clock() - self.started

    def __enter__(self) -> Progress:
        if self.stream is not None:
            period = 1.0 if self.tty else self.interval_s
            self.ticker = threading.Thread(target=self.tick_every, args=(period,), daemon=True)
            self.ticker.start()
        return self

    def __exit__(self, *exc_info) -> None:
        self.stopping.set()
        if self.ticker is not None:
            self.ticker.join()
        with self.lock:
            if self.open_line and self.stream is not None:  # interrupted or failed: keep the last line
                self.stream.write("\n")
                self.stream.flush()
                self.open_line = False

    def tick_every(self, period: float) -> None:
        while not self.stopping.wait(period):
            self.show()

    def start(self, iid: InstanceId) -> None:
        """An instance was handed to the executor."""
        with self.lock:
            self.running[iid] = self.clock()
        self.show()

    def update(self, iid: InstanceId, status: str, seconds: float = 0.0) -> None:
        """An instance settled: ran, cached or failed after `seconds` of work."""
        with self.lock:
            self.running.pop(iid, None)
            self.done += 1
            self.cached += status == CACHED
            self.failed += status == FAILED
            if status == RAN:
                self.work.setdefault(iid[0], []).append(seconds)
            self.left[iid[0]] -= 1
            step_finished = self.left[iid[0]] == 0
            if step_finished:
                self.finished.append(iid[0])
        self.show(force=self.done == self.total or (step_finished and not self.tty))

    def estimate_left(self) -> float | None:
        """Seconds of wall time still to go, or None before anything has run."""
        ran = [s for times in self.work.values() for s in times]
        work_done = sum(ran)
        if not ran or work_done <= 0:
            return None
        overall = work_done / len(ran)
        mean = {step: sum(times) / len(times) for step, times in self.work.items()}
        now = self.clock()
        work_left = sum(n * mean.get(step, overall) for step, n in self.left.items())
        work_left -= sum(min(now - t, mean.get(iid[0], overall)) for iid, t in self.running.items())
        return max(0.0, work_left) * (now - self.started) / work_done

    def running_text(self) -> str:
        if len(self.running) == 1:
            step, target = next(iter(self.running))
            return f"{step} {target}"
        steps = Counter(step for step, _ in self.running)
        return ", ".join(f"{step} x{n}" for step, n in steps.items())

    def text(self) -> str:
        elapsed = self.elapsed()
        if self.done == self.total:
            ran = self.done - self.cached - self.failed
            return (
                f"{self.done}/{self.total} steps in {clock_text(elapsed)}: "
                f"{ran} ran, {self.cached} cached, {self.failed} failed"
            )
        counts = f"{self.done}/{self.total} steps, {self.cached} cached, {self.failed} failed"
        running = f"running {self.running_text()}" if self.running else ""
        finished = f"{', '.join(self.finished)} done" if self.finished else ""
        left = self.estimate_left()
        timing = f"{clock_text(elapsed)} elapsed" + ("" if left is None else f", about {clock_text(left)} left")
        if self.tty:
            filled = self.BAR_WIDTH * self.done // max(self.total, 1)
            bar = "[" + "#" * filled + "-" * (self.BAR_WIDTH - filled) + "]"
            return "  ".join(p for p in (bar, counts, timing, running) if p)
        return "; ".join(p for p in (counts, finished, running, timing) if p)

    def show(self, force: bool = False) -> None:
        if self.stream is None:
            return
        with self.lock:
            now = self.clock()
            if not force and now - self.shown_at < self.interval_s:
                return
            self.shown_at = now
            line = self.text()
            self.finished = []
            final = self.done == self.total
            if self.tty:
                width = self.width or shutil.get_terminal_size().columns
                self.stream.write("\r" + line[: max(width - 1, 10)] + "\x1b[K" + ("\n" if final else ""))
                self.open_line = not final
            else:
                self.stream.write(line + "\n")
            self.stream.flush()


class Runner:
    def __init__(
        self,
        graph: Graph,
        store: Store,
        digests: DigestCache,
        run: RunRecord,
        progress: Progress,
        max_in_flight: int = 1,
        cpus_per_task: int = 1,
        refuse_damaged: bool = False,
    ):
        self.graph = graph
        self.refuse_damaged = refuse_damaged  # --strict: an entry made from damaged input fails
        self.max_in_flight = max(1, max_in_flight)
        self.cpus_per_task = max(1, cpus_per_task)
        step_rank = {name: i for i, name in enumerate(dict.fromkeys(iid[0] for iid in graph.instances))}
        self.order = {iid: (-step_rank[iid[0]], n) for n, iid in enumerate(graph.instances)}
        self.store = store
        self.digests = digests
        self.run_record = run
        self.progress = progress
        self.entries: dict[InstanceId, Entry] = {}
        self.outcomes: list[Outcome] = []
        self.failed: set[InstanceId] = set()
        self.retried: set[InstanceId] = set()
        self.suspects: list[Instance] = []  # tasks in flight when a worker died: retried alone
        # steps with a check, and how many of their instances are still to be released to them
        self.steps = {inst.step.name: inst.step for inst in graph.instances.values()}
        self.unchecked = {s: n for s, n in Counter(iid[0] for iid in graph.instances).items() if self.steps[s].check}
        self.held: dict[str, list[Instance]] = {}
        self.disk_full: str | None = None  # the instance that filled the disk: nothing more is started

    def check(self, step: Step, held: list[Instance]) -> set[InstanceId]:
        """Run the step's check over those of its instances whose inputs were committed, and
        settle the instances it refuses (their ids are returned)."""
        ready = [i for i in held if not any(d in self.failed for d in i.deps)]
        assert step.check is not None
        try:
            step.check([self.ready_view(i) for i in ready])
        except AtcrfError as exc:
            names = exc.targets if isinstance(exc, NotRunnable) else {i.target for i in ready}
            refused = [i for i in ready if i.target in names]
            for inst in refused:
                self.settle(inst, FAILED, None, 0.0, str(exc))
            return {i.id for i in refused}
        return set()

    def ready_view(self, inst: Instance) -> Ready:
        facts: dict[str, Any] = {}
        for r in inst.inputs:
            if r.many:
                facts[r.input.name] = {iid[1]: self.entries[iid].manifest.get("facts", {}) for iid in r.instances}
            elif r.instances:
                facts[r.input.name] = self.entries[r.instances[0]].manifest.get("facts", {})
        return Ready(inst.target, inst.session, facts)

    def settle(
        self,
        inst: Instance,
        status: str,
        key: str | None,
        seconds: float,
        error: str | None = None,
        entry: Entry | None = None,
    ) -> None:
        if entry is not None:
            self.entries[inst.id] = entry
            damage = entry.manifest.get("facts", {}).get(DAMAGE_FACT)
            if damage and self.refuse_damaged:
                status, error = FAILED, f"{damage} (refused by --strict; without it the intact part is used)"
        if status == FAILED:
            self.failed.add(inst.id)
        self.outcomes.append(Outcome(inst.id, status, key, seconds, error))
        self.run_record.record(inst.step.name, inst.target, key, status, seconds, error)
        self.progress.update(inst.id, status, seconds)

    def dispatch(self, inst: Instance, executor: Executor) -> tuple[Future, str] | None:
        """Settle the instance now (upstream failed, unreadable input, cache hit) or submit it."""
        bad = [d for d in inst.deps if d in self.failed]
        if bad:
            self.settle(inst, FAILED, None, 0.0, f"{NOT_RUN} upstream {bad[0][0]} {bad[0][1]} failed")
            return None
        try:
            ingr, key, inputs = instance_key(inst, self.entries, self.digests)
        except OSError as exc:
            self.settle(inst, FAILED, None, 0.0, f"cannot read input: {exc}")
            return None
        hit = self.store.lookup(inst.step.name, key)
        if hit is not None:
            self.settle(inst, CACHED, key, 0.0, entry=hit)
            return None
        if self.disk_full is not None:
            self.settle(inst, FAILED, None, 0.0, f"{NOT_RUN} the disk filled under {self.disk_full}")
            return None
        task = Task(
            inst.step.func,
            inst.step.name,
            inst.target,
            key,
            ingr,
            inst.params,
            inputs,
            inst.step.outputs,
            inst.session,
            inst.fold,
            self.store.root,
            self.run_record.run_id,
            self.cpus_per_task,
            code_digest(inst.step.code),
        )
        self.progress.start(inst.id)
        return executor.submit(execute, task), key

    def collect(self, inst: Instance, key: str, future: Future) -> bool:
        """Settle a finished task; False when it should be tried again: its pool broke under it,
        maybe because another task's worker died. Retried alone, the culprit breaks its pool
        again and fails; the others succeed."""
        try:
            result = future.result()
        except BrokenExecutor as exc:
            if inst.id not in self.retried:
                self.retried.add(inst.id)
                return False
            result = TaskResult(None, 0.0, f"worker failed: {type(exc).__name__}: {exc}")
        except Exception as exc:  # the worker itself failed (e.g. a Dask worker lost)
            result = TaskResult(None, 0.0, f"worker failed: {type(exc).__name__}: {exc}")
        if result.no_space and self.disk_full is None:
            self.disk_full = f"{inst.step.name} {inst.target}"
        if result.entry is None:
            self.settle(inst, FAILED, key, result.seconds, result.error)
        else:
            self.settle(inst, RAN, key, result.seconds, entry=result.entry)
        return True

    def run(self, executor: Executor) -> Summary:
        started = time.perf_counter()
        waiting = {iid: set(inst.deps) for iid, inst in self.graph.instances.items()}
        dependents = self.graph.dependents()
        ready: list[tuple[tuple[int, int], InstanceId]] = []
        running: dict[Future, tuple[Instance, str]] = {}

        def make_ready(iid: InstanceId) -> None:
            """Queue it, or hold it until the check of its step has seen all the step's instances."""
            step = iid[0]
            if step not in self.unchecked:
                heapq.heappush(ready, (self.order[iid], iid))
                return
            self.held.setdefault(step, []).append(self.graph.instances[iid])
            self.unchecked[step] -= 1
            if self.unchecked[step] == 0:
                del self.unchecked[step]
                held = self.held.pop(step)
                refused = self.check(self.steps[step], held)
                for inst in held:
                    if inst.id in refused:
                        release(inst.id)
                    else:
                        heapq.heappush(ready, (self.order[inst.id], inst.id))

        def release(iid: InstanceId) -> None:
            for d in dependents[iid]:
                waiting[d].discard(iid)
                if not waiting[d]:
                    make_ready(d)

        for iid, deps in waiting.items():
            if not deps:
                make_ready(iid)

        def start(inst: Instance) -> None:
            submitted = self.dispatch(inst, executor)
            if submitted is None:
                release(inst.id)
            else:
                running[submitted[0]] = (inst, submitted[1])

        try:
            while ready or running or self.suspects:
                if self.suspects:  # after a pool broke: retry its tasks one at a time, alone
                    if not running:
                        start(self.suspects.pop(0))
                else:
                    while ready and len(running) < self.max_in_flight:
                        start(self.graph.instances[heapq.heappop(ready)[1]])
                if running:
                    done, _ = wait(list(running), return_when=FIRST_COMPLETED)
                    for future in done:
                        inst, key = running.pop(future)
                        if self.collect(inst, key, future):
                            release(inst.id)
                        else:
                            self.suspects.append(inst)
        finally:
            for future in running:
                future.cancel()
            self.digests.save()
        return Summary(self.run_record.run_id, self.outcomes, time.perf_counter() - started, self.entries)
