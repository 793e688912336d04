"""The workspace's pipeline end to end: discover sessions, expand PIPELINE, run, publish the
results tree and rebuild the catalog. The commands (run, status, gc, sql, demo) are thin
layers over these functions; tests and benchmarks call them directly.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from pipeline.engine.digests import DigestCache
from pipeline.engine.explain import CACHED, PlanItem, code_warnings, plan
from pipeline.engine.graph import Graph, expand
from pipeline.engine.ledger import Ledger
from pipeline.engine.publish import publish
from pipeline.engine.runner import Progress, Runner, Summary
from pipeline.engine.step import Step
from pipeline.engine.store import Entry, Store
from pipeline.sources import discover_sessions
from pipeline.workspace import Workspace
from stages.disk import NoSpaceError
from stages.errors import AtcrfError


@dataclass
class RunOptions:
    until: str | None = None
    sessions: str | None = None
    executor: str = "serial"
    jobs: int | None = None
    scheduler: str | None = None
    quiet: bool = False
    strict: bool = False  # refuse entries made from damaged recordings (pipeline.engine.step.DAMAGE_FACT)
    command: str = "atcrf run"


class UnpublishedRun(AtcrfError):
    """The run settled every instance (`summary`), but the disk filled while results/ and the
    catalog were refreshed: the message is the refresh's, the summary says what failed before."""

    def __init__(self, summary: Summary, cause: NoSpaceError):
        super().__init__(str(cause))
        self.summary = summary


def pipeline_steps() -> Sequence[Step]:
    from pipeline.steps import PIPELINE

    return PIPELINE


def build_graph(ws: Workspace, until: str | None = None, sessions: str | None = None) -> Graph:
    from pipeline.steps import check_sources

    steps = pipeline_steps()
    ws.check_step_params(steps)
    found = discover_sessions(ws.sources)
    check_sources(found)
    return expand(steps, found, ws.step_params(), until=until, session_glob=sessions)


def run(ws: Workspace, options: RunOptions) -> Summary:
    """One run: the ledger records it, the cache keeps each finished instance at once."""
    import sys

    from pipeline.engine.executors import default_jobs, open_executor
    from stages.session_mcap import atcrf_version

    if options.jobs is not None and options.jobs < 1:
        from stages.errors import UsageError

        raise UsageError(f"--jobs {options.jobs}: expected at least 1")
    graph = build_graph(ws, options.until, options.sessions)
    store = Store(ws.cache_dir)
    store.sweep()
    jobs = options.jobs or (1 if options.executor == "serial" else default_jobs())
    record = Ledger(ws.runs_dir).start(options.command, options.executor, jobs, atcrf_version())
    progress = Progress(graph.instances, None if options.quiet else sys.stderr)
    serial = options.executor == "serial"
    runner = Runner(
        graph,
        store,
        DigestCache(ws.digests_file),
        record,
        progress,
        max_in_flight=1 if serial else 2 * jobs,
        cpus_per_task=default_jobs() if serial else max(1, default_jobs() // jobs),
        refuse_damaged=options.strict,
    )
    status = "interrupted"
    try:
        with progress, open_executor(options.executor, jobs, options.scheduler) as executor:
            summary = runner.run(executor)
        status = "failed" if summary.count("failed") else "finished"
    except Exception:
        status = "failed"
        raise
    finally:
        so_far = Summary(record.run_id, runner.outcomes, 0.0).as_dict()
        counts = {k: so_far[k] for k in ("ran", "cached", "failed")}
        record.finish(status, {"steps": len(graph.instances), **counts, "seconds": round(progress.elapsed(), 3)})
    whole = options.until is None and options.sessions is None
    try:
        refresh(ws, graph if whole else None, summary.entries if whole else None)
    except NoSpaceError as exc:
        raise UnpublishedRun(summary, exc) from exc
    return summary


def current_entries(ws: Workspace, graph: Graph) -> dict:
    return plan_with_entries(ws, graph, explain=False)[1]


def plan_with_entries(ws: Workspace, graph: Graph, explain: bool = True) -> tuple[list[PlanItem], dict]:
    failures = (
        {(r["step"], r["key"]): r for r in Ledger(ws.runs_dir).steps() if r["status"] == "failed"} if explain else None
    )
    return plan(graph, Store(ws.cache_dir), DigestCache(ws.digests_file), explain=explain, failures=failures)


def refresh(ws: Workspace, graph: Graph | None = None, entries: dict | None = None) -> None:
    """Publish the current results of the whole workspace and rebuild its catalog."""
    from catalog.build import build_catalog

    if graph is None:
        graph = build_graph(ws)
    if entries is None:
        entries = current_entries(ws, graph)
    publish(ws.results_dir, graph, entries, prune=True)
    build_catalog(ws.catalog_path, ws.results_dir, Ledger(ws.runs_dir), ws.tmp_dir)


def status(ws: Workspace, explain: bool = True, until: str | None = None) -> tuple[list[PlanItem], list[str]]:
    """Every instance's state (of `until` and what it needs, or of all), and warnings about code
    changed under an unchanged version."""
    graph = build_graph(ws, until)
    items, entries = plan_with_entries(ws, graph, explain)
    return items, code_warnings(graph, entries)


def up_to_date(items: list[PlanItem]) -> bool:
    return all(i.state == CACHED for i in items)


def garbage(ws: Workspace) -> list[Entry]:
    """Cache entries no current key uses (temporaries are swept too)."""
    store = Store(ws.cache_dir)
    store.sweep()
    items, _ = status(ws, explain=False)
    current = {(i.id[0], i.key) for i in items if i.key is not None}
    return [e for e in store.entries() if (e.step, e.key) not in current]
