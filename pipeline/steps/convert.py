"""convert: one recording -> its canonical session MCAP.

How depends on the session's source kind (CONVERTERS); a simulated video is a CAD-120 folder
the simulate step wrote. Conversion findings that make the input invalid fail the step with the
reader's message; the other findings are kept as `findings.txt` beside the MCAP. A damaged
recording is read as far as valid: what was lost is in the session, findings.txt and the fact
DAMAGE_FACT, which `atcrf run --strict` refuses (so strict and lenient runs share cache entries).
"""

from __future__ import annotations

import shutil
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from pipeline.engine.step import DAMAGE_FACT, SOURCE, Input, Step, StepContext
from schemas.files import SESSION_MCAP
from stages.errors import InputError
from stages.recovery import recovery_notes

if TYPE_CHECKING:
    from stages.session import Session

FINDINGS = "findings.txt"
# the fact (in the manifest) naming the objects without a 3D position in any frame, which the
# features step checks before it runs
UNPLACED_OBJECTS = "unplaced_objects"


def convert_cad120(ctx: StepContext, root: Path) -> dict[str, Any]:
    from stages.ingest.cad120 import convert_video, find_videos

    ref = ctx.session.locator
    if ctx.session.kind == "simulated":  # the simulate step's entry: a CAD-120 folder of one video
        refs = [r for r in find_videos(root) if r.video_id == ctx.session.session_id]
        if not refs:
            raise InputError(root, None, f"no video {ctx.session.session_id}", "the simulated video's files")
        ref = refs[0]
    result = convert_video(
        ref, ctx.output(SESSION_MCAP), rate_hz=ctx.params["rate_hz"], depth_scale=ctx.params["depth_scale"]
    )
    if result.problems:
        raise InputError(ref.skeleton_path, None, "; ".join(result.problems))
    ctx.output(FINDINGS).write_text("".join(f"{w}\n" for w in result.warnings))
    return conversion_facts(ref.subject_name, ref.activity_folder, list(result.unplaced_objects), result.recoveries)


def convert_mcap(ctx: StepContext, root: Path) -> dict[str, Any]:
    """A session MCAP source is checked by reading it, then taken as it is."""
    from stages.session_mcap import read_session_mcap, write_session_mcap

    path = ctx.session.locator
    session = read_session_mcap(path)
    if session.info.recovered:  # read from a damaged file: what was read, written whole
        write_session_mcap(ctx.output(SESSION_MCAP), session)
    else:
        shutil.copyfile(path, ctx.output(SESSION_MCAP))
    ctx.output(FINDINGS).write_text("".join(f"{n}\n" for n in recovery_notes(session.info.notes)))
    return session_facts(session)


def convert_rosbag(ctx: StepContext, root: Path) -> dict[str, Any]:
    """A robot log keeps its own stamps and rate (rate_hz applies to CAD-120 only)."""
    from stages.ingest.rosbag import read_rosbag
    from stages.session_mcap import write_session_mcap

    session, report = read_rosbag(ctx.session.locator)
    write_session_mcap(ctx.output(SESSION_MCAP), session)
    ctx.output(FINDINGS).write_text("".join(f"{line}\n" for line in report.summary_lines()))
    return session_facts(session)


def session_facts(session: Session) -> dict[str, Any]:
    """A converted recording's facts, from its session (`conversion_facts`)."""
    info = session.info
    return conversion_facts(info.subject, info.activity, session.unplaced_objects(), recovery_notes(info.notes))


def conversion_facts(subject: str, activity: str, unplaced: list[int], recoveries: Sequence[str]) -> dict[str, Any]:
    """Subject, activity, the unplaced objects, and the first Recovery line as DAMAGE_FACT when
    the recording was read from damaged input."""
    facts: dict[str, Any] = {"subject": subject, "activity": activity, UNPLACED_OBJECTS: unplaced}
    if recoveries:
        facts[DAMAGE_FACT] = recoveries[0]
    return facts


CONVERTERS = {"cad120": convert_cad120, "simulated": convert_cad120, "mcap": convert_mcap, "rosbag": convert_rosbag}


def run(ctx: StepContext) -> dict[str, Any]:
    return CONVERTERS[ctx.session.kind](ctx, ctx.inputs["source"])


STEP = Step(
    name="convert",
    version=7,  # 7: the depth-scale check falls back from held frames no scale brings to a hand (sessions
    # it passed before give the same bytes, so what depends on them stays cached); earlier: this file's git log
    expand="session",
    func=run,
    params={"rate_hz": 14.0, "depth_scale": 1.0},
    inputs=(Input("source", SOURCE),),
    outputs=(SESSION_MCAP, FINDINGS),
    source_kinds=frozenset(CONVERTERS),
    publish={SESSION_MCAP: "mcap/{session_id}.mcap"},
    code=(
        "pipeline.steps.convert",
        "stages.fileio",
        "stages.geometry",
        "stages.ingest.cad120",
        "stages.ingest.depth_lift",
        "stages.ingest.openni_tf",
        "stages.ingest.ros_types",
        "stages.ingest.rosbag",
        "stages.ingest.rosbag_profile",
        "stages.ingest.tf_decode",
        "stages.mcap_chunk_writer",
        "stages.recovery",
        "stages.salvage",
        "stages.session",
        "stages.session_mcap",
    ),
    doc="a recording -> its canonical session MCAP",
)
