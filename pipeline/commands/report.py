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
    report = write_report(ws.catalog_path, ws.root / REPORTS_DIR, ws.root, args.sessions, heatmap_example_of(ws))
    print(json.dumps({"report": str(report)}) if args.json else report)
    return EXIT_OK


def heatmap_example_of(ws):
    """Fig. 10's data: the first fold's motion model over its first test session that carries an
    object (None when nothing is fitted or converted yet)."""
    from pipeline import workflow
    from reports.heatmap_figure import heatmap_example
    from schemas.files import SESSION_MCAP
    from stages.anticipation.models import AnticipationModel
    from stages.anticipation.motion import MotionModel
    from stages.resample import resample_session
    from stages.session_mcap import read_session_mcap

    graph = workflow.build_graph(ws, until="fit")
    entries = workflow.current_entries(ws, graph)
    for fold in sorted((inst.fold for inst in graph.of_step("fit") if inst.fold is not None), key=lambda f: f.name):
        fit = entries.get(("fit", fold.name))
        if fit is None:
            continue
        motion, rate = MotionModel.load(fit.path), AnticipationModel.load(fit.path).rate_hz
        for session_id in fold.test:
            converted = entries.get(("convert", session_id))
            if converted is None:
                continue
            example = heatmap_example(resample_session(read_session_mcap(converted.path / SESSION_MCAP), rate), motion)
            if example is not None:
                return example
    return None
