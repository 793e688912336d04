"""Running a graph: schedule ready instances, take cache hits, isolate failures, show progress.

The scheduler (this process) walks the instances in topological order. An instance is ready
when every dependency is committed; its key is then computed from their output digests and
looked up. A hit is settled at once; a miss becomes a task on the executor, which runs the step
function into a temporary folder and commits it (store.py). At most `max_in_flight` tasks are
submitted at a time and later steps go first, so sessions finish one by one (depth first)
rather than every session's first step before any second step. A failure fails only the instances
that depend on it; everything independent still runs. A worker process that dies takes its
pool's other tasks with it: the pool is replaced, and those tasks are retried one at a time so
that only the culprit fails. Each settled instance is appended to the
ledger immediately and its entry is already committed, so an interrupted run (Ctrl-C, SIGKILL)
loses nothing: the next run finds the finished work in the cache.
"""

from __future__ import annotations

import heapq
import socket
import time
import traceback
from collections.abc import Callable
from concurrent.futures import FIRST_COMPLETED, BrokenExecutor, Executor, Future, wait
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TextIO

from pipeline.engine.digests import DigestCache
from pipeline.engine.graph import Graph, Instance, InstanceId
from pipeline.engine.keys import code_digest, instance_key
from pipeline.engine.ledger import RunRecord, utc_now
from pipeline.engine.step import Fold, SessionRef, StepContext
from pipeline.engine.store import Entry, Store
from stages.errors import AtcrfError

RAN, CACHED, FAILED = "ran", "cached", "failed"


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


def execute(task: Task) -> TaskResult:
    """Run one step instance into a temporary folder and commit it (runs in a worker)."""
    store = Store(task.store_root)
    started = time.perf_counter()
    started_at = utc_now()
    temp = store.new_temp(task.step, task.key)
    try:
        ctx = StepContext(
            task.step, task.target, dict(task.params), task.inputs, temp, task.session, task.fold, task.cpus
        )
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
    except AtcrfError as exc:
        store.discard(temp)
        return TaskResult(None, time.perf_counter() - started, str(exc))
    except Exception as exc:  # a bug in a step: keep its traceback in the ledger
        store.discard(temp)
        where = traceback.extract_tb(exc.__traceback__)[-1]
        return TaskResult(
            None, time.perf_counter() - started, f"{type(exc).__name__}: {exc} ({where.filename}:{where.lineno})"
        )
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


class Progress:
    """Steps done of total, cache hits, failures and sessions/s on stderr.

    On a terminal the line is redrawn in place; otherwise a line is printed every few seconds.
    """

    def __init__(self, graph: Graph, stream: TextIO | None, interval_s: float = 5.0):
        self.stream = stream
        self.total = len(graph.instances)
        self.per_session: dict[str, int] = {}
        for inst in graph.instances.values():
            if inst.session is not None:
                self.per_session[inst.target] = self.per_session.get(inst.target, 0) + 1
        self.sessions_done = 0
        self.done = self.cached = self.failed = 0
        self.started = time.perf_counter()
        self.last = self.started
        self.tty = bool(stream is not None and stream.isatty())
        self.interval_s = 0.2 if self.tty else interval_s

    def elapsed(self) -> float:
        return time.perf_counter() - self.started

    def update(self, inst: Instance, status: str) -> None:
        self.done += 1
        self.cached += status == CACHED
        self.failed += status == FAILED
        if inst.session is not None:
            self.per_session[inst.target] -= 1
            self.sessions_done += self.per_session[inst.target] == 0
        now = time.perf_counter()
        if self.stream is not None and (now - self.last >= self.interval_s or self.done == self.total):
            self.last = now
            rate = self.sessions_done / max(now - self.started, 1e-9)
            text = f"{self.done}/{self.total} steps, {self.cached} cached, {self.failed} failed, {rate:.1f} sessions/s"
            if self.tty:
                self.stream.write("\r" + text + ("\n" if self.done == self.total else ""))
            else:
                self.stream.write(text + "\n")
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
    ):
        self.graph = graph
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
        if status == FAILED:
            self.failed.add(inst.id)
        self.outcomes.append(Outcome(inst.id, status, key, seconds, error))
        self.run_record.record(inst.step.name, inst.target, key, status, seconds, error)
        self.progress.update(inst, status)

    def dispatch(self, inst: Instance, executor: Executor) -> tuple[Future, str] | None:
        """Settle the instance now (upstream failed, unreadable input, cache hit) or submit it."""
        bad = [d for d in inst.deps if d in self.failed]
        if bad:
            self.settle(inst, FAILED, None, 0.0, f"not run: upstream {bad[0][0]} {bad[0][1]} failed")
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
        if result.entry is None:
            self.settle(inst, FAILED, key, result.seconds, result.error)
        else:
            self.settle(inst, RAN, key, result.seconds, entry=result.entry)
        return True

    def run(self, executor: Executor) -> Summary:
        started = time.perf_counter()
        waiting = {iid: set(inst.deps) for iid, inst in self.graph.instances.items()}
        dependents = self.graph.dependents()
        ready = [(self.order[i], i) for i, deps in waiting.items() if not deps]
        heapq.heapify(ready)
        running: dict[Future, tuple[Instance, str]] = {}

        def release(iid: InstanceId) -> None:
            for d in dependents[iid]:
                waiting[d].discard(iid)
                if not waiting[d]:
                    heapq.heappush(ready, (self.order[d], d))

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
