"""`atcrf run`: bring every step instance of the workspace up to date.

Prints `N steps: R ran, C cached, F failed` (or, with --json, an object with steps, ran,
cached, failed, seconds); exit 0 when nothing failed, 1 when a step failed (everything that did
not depend on it still ran), 2 on usage or configuration errors. `--jobs N` with N > 1 and no
`--executor` runs the process pool.
"""

from __future__ import annotations

import json
import sys

from pipeline.commands import options
from stages.errors import EXIT_INPUT, EXIT_OK, UsageError

EXECUTORS = ("serial", "process", "dask")  # pipeline.engine.executors.EXECUTORS (not imported: keeps --help fast)


def register(sub) -> None:
    p = sub.add_parser("run", help="run the pipeline over the workspace, reusing every cached result")
    options.add_workspace(p)
    p.add_argument("--until", metavar="STEP", help="stop after STEP (and what it needs)")
    options.add_sessions(p)
    p.add_argument(
        "--executor",
        choices=EXECUTORS,
        help="where step instances run (default serial, or process when --jobs is more than 1)",
    )
    options.add_jobs(
        p, "how many step instances run at once (default 1 with the serial executor, else the cores)", default=None
    )
    p.add_argument("--scheduler", metavar="ADDRESS", help="join this Dask scheduler instead of starting a LocalCluster")
    p.add_argument(
        "--strict",
        action="store_true",
        help="refuse damaged recordings (the convert step fails) instead of reading them as far as valid",
    )
    options.add_json(p)
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")
    p.set_defaults(func=run)


def choose_executor(executor: str | None, jobs: int | None) -> str:
    """The executor --executor and --jobs ask for: more than one job means a process pool
    unless another parallel executor is named; serial with more than one job is a contradiction."""
    if executor is None:
        return "process" if jobs is not None and jobs > 1 else "serial"
    if executor == "serial" and jobs is not None and jobs > 1:
        raise UsageError(
            f"--executor serial runs one step at a time, --jobs {jobs} asks for {jobs}: "
            "drop --executor serial (--jobs alone runs the process pool) or drop --jobs"
        )
    return executor


def run(args) -> int:
    from pipeline import workflow, workspace

    executor = choose_executor(args.executor, args.jobs)
    ws = workspace.load(args.workspace)
    run_options = workflow.RunOptions(
        until=args.until,
        sessions=args.sessions,
        executor=executor,
        jobs=args.jobs,
        scheduler=args.scheduler,
        quiet=args.quiet,
        strict=args.strict,
        command=" ".join(["atcrf", *sys.argv[1:]]),
    )
    try:
        summary = workflow.run(ws, run_options)
    except workflow.UnpublishedRun as exc:  # the steps' failures first, then why nothing was published
        for line in exc.summary.failure_lines():
            print(line, file=sys.stderr)
        raise
    for line in summary.failure_lines():
        print(line, file=sys.stderr)
    d = summary.as_dict()
    if args.json:
        print(json.dumps({k: d[k] for k in ("steps", "ran", "cached", "failed", "seconds", "run_id")}))
    else:
        print(summary.line())
    return EXIT_INPUT if d["failed"] else EXIT_OK
