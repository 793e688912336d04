"""`atcrf replay TARGET`: the Rerun recording of one session, to a file or into a viewer.

TARGET is an MCAP file (a session MCAP, or an annotated MCAP whose `/labels/detected` and
`/anticipation`, one method at one horizon, then show as well) or the id of a session of a
workspace: its annotated MCAP (the annotate step's) when there is one, else its session MCAP
(the convert step's) without detections, with a note.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from dataclasses import dataclass
from pathlib import Path

from pipeline.commands import options
from pipeline.commands.options import existing_folder, positive
from stages.errors import InputError, MissingInputError, UsageError


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "replay",
        help="write a Rerun recording of a session (or open it in the viewer)",
        description="Replay one session in Rerun: skeleton, objects, depth with boxes, ground-truth "
        "and detected sub-activities on frame and time timelines.",
    )
    p.add_argument(
        "target", metavar="TARGET", help="an MCAP file (session or annotated), or a session id of the workspace"
    )
    options.add_workspace(p)
    out = p.add_mutually_exclusive_group()
    options.add_out(p, "a .rrd file (default: <TARGET stem>.rrd here)", folder=False, required=False, group=out)
    out.add_argument("--spawn", action="store_true", help="open a Rerun viewer and stream the recording into it")
    p.add_argument(
        "--depth",
        type=existing_folder,
        metavar="DIR",
        help="a CAD-120 image folder with Depth_<frame>.png for the depth layer (default for a CAD-120 session "
        "of the workspace: its own image folder)",
    )
    p.add_argument(
        "--depth-scale",
        type=positive(float),
        default=None,
        metavar="MM",
        help="millimetres per depth PNG unit (default: the workspace's convert setting, else 1; "
        "the CAD-120 scale is not settled)",
    )
    p.add_argument(
        "--anticipation",
        metavar="METHOD[/SEGMENTATION]",
        help="whose /anticipation to show (default: the first in the recording)",
    )
    p.add_argument(
        "--horizon",
        type=positive(float),
        metavar="S",
        help="the anticipation horizon to show, seconds (default: 3 when the recording has it, else its shortest)",
    )
    options.add_json(p)
    p.set_defaults(func=run)


def has_display() -> bool:
    if sys.platform in ("darwin", "win32"):
        return True
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


@dataclass
class Target:
    """What TARGET names: the MCAP to replay, and where the session's depth images are."""

    mcap: Path
    default_out: Path
    depth_dir: Path | None = None
    depth_scale: float | None = None
    notes: tuple[str, ...] = ()


def workspace_target(root: Path, session_id: str) -> Target:
    """The session `session_id` of the workspace at `root`, through the engine: the annotate
    step's current output (else the convert step's, with a note), the convert step's depth-scale
    setting and (CAD-120 sources) the video's image folder."""
    from pipeline import workflow, workspace
    from pipeline.steps.annotate import ANNOTATED_MCAP
    from schemas.files import SESSION_MCAP

    ws = workspace.load(root)
    graph = workflow.build_graph(ws, until="annotate")
    convert = graph.instances.get(("convert", session_id))
    if convert is None:
        raise UsageError(f"{ws.root} has no session {session_id!r} (`atcrf sessions --workspace {root}` lists them)")
    entries = workflow.current_entries(ws, graph)
    entry = entries.get(convert.id)
    if entry is None:
        raise MissingInputError(
            f"session {session_id} of {ws.root} is not converted yet: "
            f"run `atcrf run --workspace {root} --until convert` first"
        )
    depth_dir = cad120_depth_dir(convert, entries)
    annotated = entries.get(("annotate", session_id))
    if annotated is not None:
        mcap, notes = annotated.path / ANNOTATED_MCAP, ()
    else:
        why = (
            "no fold tests it: the workspace has no training session"
            if ("annotate", session_id) not in graph.instances
            else f"`atcrf run --workspace {root}` makes them"
        )
        mcap, notes = (
            entry.path / SESSION_MCAP,
            (
                f"session {session_id} has no annotated MCAP yet ({why}): "
                "replaying its session MCAP, without detections",
            ),
        )
    return Target(mcap, Path(f"{session_id}.rrd"), depth_dir, convert.params.get("depth_scale"), notes)


def cad120_depth_dir(convert, entries: dict) -> Path | None:
    """The image folder of a CAD-120 video (a source's, or the simulate step's cached one)."""
    from stages.ingest.cad120 import find_videos

    session = convert.session
    if session.kind == "cad120":
        return session.locator.depth_dir
    simulated = next((entries.get(d) for d in convert.deps if d[0] == "simulate"), None)
    if session.kind == "simulated" and simulated is not None:
        return next((r.depth_dir for r in find_videos(simulated.path) if r.video_id == session.session_id), None)
    return None


def find_target(args: argparse.Namespace) -> Target:
    """TARGET as an MCAP file, else as a session id of the workspace."""
    path = Path(args.target)
    if path.suffix == ".mcap" or path.exists():
        if not path.is_file():
            raise InputError(path, None, "no such file", "an MCAP file or a session id of a workspace")
        return Target(path, Path(f"{path.stem}.rrd"))
    return workspace_target(args.workspace, args.target)


def read_mcap(path: Path):
    """(session, detected labelings, /anticipation messages, /decisions messages) of a session or
    annotated MCAP."""
    from stages.export.annotate import read_anticipations, read_decisions, read_detected_labelings
    from stages.export.frame_labels import labeling_problem
    from stages.session_mcap import read_session_mcap

    session = read_session_mcap(path)
    detections = read_detected_labelings(path)
    for index, labeling in enumerate(detections):
        problem = labeling_problem(labeling, session)
        if problem:
            raise InputError(path, f"/labels/detected message {index}", problem)
    return session, detections, read_anticipations(path), read_decisions(path)


def depth_source(folder: Path | None, given: bool):
    """The depth frames of `folder`; a folder the user gave (--depth checks it is one) must hold them."""
    from stages.export.rerun_replay import cad120_depth_frames

    if folder is None or not folder.is_dir():
        return None
    frames = cad120_depth_frames(folder)
    if frames is None and given:
        raise InputError(folder, None, "holds no Depth_<frame>.png", "a CAD-120 image folder")
    return frames


def run(args: argparse.Namespace) -> int:
    from stages.export.rerun_replay import choose_anticipations, spawn_replay, write_rrd
    from stages.ingest.cad120 import DEFAULT_DEPTH_SCALE

    if args.spawn and not has_display():
        raise UsageError(
            "--spawn needs a display (DISPLAY and WAYLAND_DISPLAY are unset): write a file with --out FILE.rrd "
            "and open it with `rerun FILE.rrd`"
        )
    target = find_target(args)
    depth_frames = depth_source(args.depth or target.depth_dir, given=args.depth is not None)
    depth_scale = args.depth_scale or target.depth_scale or DEFAULT_DEPTH_SCALE
    for note in target.notes:
        print(f"note: {note}", file=sys.stderr)
    session, detections, anticipations, decisions = read_mcap(target.mcap)
    anticipations = choose_anticipations(anticipations, args.anticipation, args.horizon)
    if args.spawn:
        notes = spawn_replay(session, detections, depth_frames, depth_scale, anticipations, decisions)
        where = "the Rerun viewer"
    else:
        out = args.out or target.default_out
        notes = write_rrd(out, session, detections, depth_frames, depth_scale, anticipations, decisions)
        where = str(out)
    for note in notes:
        print(f"note: {note}", file=sys.stderr)
    if args.json:
        doc = {
            "session": session.info.session_id,
            "frames": session.n_frames,
            "detected_labelings": len(detections),
            "anticipations": len(anticipations),
            "decisions": len(decisions),
        }
        print(json.dumps(doc | {"out": None if args.spawn else where, "spawned": args.spawn}))
        return 0
    print(
        f"replayed session {session.info.session_id} ({session.n_frames} frames, "
        f"{len(detections)} detected labelings) to {where}"
    )
    return 0
