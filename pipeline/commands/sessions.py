"""`atcrf sessions [--workspace DIR] [--sessions GLOB] [--format table|csv|json]`: the workspace's sessions.

One row per session, as discovered from the sources (no run needed): id, subject, activity, the
source kind and file, and the frame count once the session is converted (read from the /session
message of its current session MCAP, else empty).
"""

from __future__ import annotations

from pathlib import Path

from pipeline.commands import options
from stages.errors import EXIT_OK

COLUMNS = ("session", "subject", "activity", "kind", "source", "frames")


def register(sub) -> None:
    p = sub.add_parser("sessions", help="list the workspace's sessions (id, subject, activity, source, frames)")
    options.add_workspace(p)
    options.add_sessions(p)
    options.add_format(p)
    p.set_defaults(func=run)


def source_of(session) -> str:
    """The file a session comes from: a CAD-120 skeleton file, a log, an MCAP; `simulated` for the simulator's."""
    locator = session.locator
    if isinstance(locator, Path):
        return str(locator)
    skeleton = getattr(locator, "skeleton_path", None)
    return str(skeleton) if skeleton is not None else session.kind


def frame_count(mcap: Path) -> int:
    """The frame count its /session message records (read through the MCAP's index, not every message)."""
    from mcap.reader import make_reader

    from schemas import messages as m

    with open(mcap, "rb") as stream:
        for _, _, message in make_reader(stream).iter_messages(topics=[m.TOPIC_SESSION]):
            return int(m.deserialize(message.data, m.SESSION_INFO).frame_count)
    return 0


def rows(root: Path, glob: str | None) -> list[tuple]:
    from pipeline import workflow, workspace
    from pipeline.steps.convert import SESSION_MCAP

    ws = workspace.load(root)
    graph = workflow.build_graph(ws, until="convert", sessions=glob)
    entries = workflow.current_entries(ws, graph)
    found = []
    for (step, session_id), instance in graph.instances.items():
        if step != "convert":
            continue
        s = instance.session
        entry = entries.get((step, session_id))
        frames = frame_count(entry.path / SESSION_MCAP) if entry is not None else None
        found.append((session_id, s.subject, s.activity, s.kind, source_of(s), frames))
    return found


def run(args) -> int:
    from catalog.query import format_rows

    print(format_rows(list(COLUMNS), rows(args.workspace, args.sessions), options.table_format(args)))
    return EXIT_OK
