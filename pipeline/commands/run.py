"""`atcrf run`: bring every step instance of the workspace up to date.

Prints `N steps: R ran, C cached, F failed` (or, with --json, an object with steps, ran,
cached, failed, seconds); exit 0 when nothing failed, 1 when a step failed (everything that did
not depend on it still ran), 2 on usage or configuration errors.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

from pipeline.commands.argtypes import at_least
from stages.errors import EXIT_INPUT, EXIT_OK

EXECUTORS = ("serial", "process", "dask")


def add_workspace_option(p) -> None:
    p.add_argument(
        "--workspace", type=Path, default=Path("."), metavar="DIR", help="the workspace (default: the current folder)"
    )


def register(sub) -> None:
    p = sub.add_parser("run", help="run the pipeline over the workspace, reusing every cached result")
    add_workspace_option(p)
    p.add_argument("--until", metavar="STEP", help="stop after STEP (and what it needs)")
    p.add_argument("--sessions", metavar="GLOB", help="only sessions whose id matches GLOB")
    p.add_argument("--executor", choices=EXECUTORS, default="serial", help="where step instances run (default serial)")
    p.add_argument(
        "--jobs", type=at_least(int, 1), metavar="N", help="worker processes (process and dask; default: the cores)"
    )
    p.add_argument("--scheduler", metavar="ADDRESS", help="join this Dask scheduler instead of starting a LocalCluster")
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")
    p.set_defaults(func=run)


def run(args) -> int:
    from pipeline import workflow, workspace

    ws = workspace.load(args.workspace)
    options = workflow.RunOptions(
        until=args.until,
        sessions=args.sessions,
        executor=args.executor,
        jobs=args.jobs,
        scheduler=args.scheduler,
        quiet=args.quiet,
        command=" ".join(["atcrf", *sys.argv[1:]]),
    )
    summary = workflow.run(ws, options)
    for line in summary.failure_lines():
        print(line, file=sys.stderr)
    d = summary.as_dict()
    if args.json:
        print(json.dumps({k: d[k] for k in ("steps", "ran", "cached", "failed", "seconds", "run_id")}))
    else:
        print(summary.line())
    return EXIT_INPUT if d["failed"] else EXIT_OK
