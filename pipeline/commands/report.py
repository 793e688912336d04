"""`atcrf report [--workspace DIR] [--sessions GLOB] [--json]`: DIR/reports/report.md and its figures.

Table 1 (detection) beside the published figures, confusion matrices (Fig. 8) and per-session
timelines (Fig. 9), from the workspace catalog. Exit 1 when there are no metrics yet.
"""

from __future__ import annotations

import json

from pipeline.commands import options
from stages.errors import EXIT_OK

REPORTS_DIR = "reports"


def register(sub) -> None:
    p = sub.add_parser("report", help="write DIR/reports/report.md: Table 1, confusion matrices, timelines")
    options.add_workspace(p)
    options.add_sessions(p, "draw their timelines (default: the first session of each activity)")
    options.add_json(p)
    p.set_defaults(func=run)


def run(args) -> int:
    from pipeline import workflow, workspace
    from reports.report import write_report

    ws = workspace.load(args.workspace)
    if not ws.catalog_path.is_file():
        workflow.refresh(ws)
    report = write_report(ws.catalog_path, ws.root / REPORTS_DIR, ws.root, args.sessions)
    print(json.dumps({"report": str(report)}) if args.json else report)
    return EXIT_OK
