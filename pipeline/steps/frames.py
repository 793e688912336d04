"""frames: a session MCAP -> the frames, object_frames and sessions Parquet tables, at the
model's nominal rate `rate_hz` (stages.resample: a 30 Hz robot log comes out at 14 Hz like
CAD-120; a session already at the rate is written as it is)."""

from __future__ import annotations

from typing import Any

from pipeline.engine.step import Input, Step, StepContext

FRAMES_FILE = "frames.parquet"
OBJECT_FRAMES_FILE = "object_frames.parquet"
SESSION_FILE = "session.parquet"
# CAD-120's rate: the default `rate_hz` of every step that reads a session MCAP (frames,
# features, segment, annotate), so that frame numbers mean the same in all their outputs
NOMINAL_RATE_HZ = 14.0


def run(ctx: StepContext) -> dict[str, Any]:
    import pyarrow.parquet as pq

    from schemas.files import SESSION_MCAP
    from stages.frames import frames_table, object_frames_table, session_row, write_partition_file
    from stages.resample import resample_session
    from stages.session_mcap import read_session_mcap

    session = resample_session(read_session_mcap(ctx.inputs["session"] / SESSION_MCAP), ctx.params["rate_hz"])
    write_partition_file(frames_table(session), ctx.output(FRAMES_FILE))
    write_partition_file(object_frames_table(session), ctx.output(OBJECT_FRAMES_FILE))
    pq.write_table(session_row(session), ctx.output(SESSION_FILE), compression="zstd")
    return {"subject": session.info.subject, "activity": session.info.activity}


STEP = Step(
    name="frames",
    version=3,  # 3: the sessions row says whether the recording was recovered from damage, and what it lost
    expand="session",
    func=run,
    params={"rate_hz": NOMINAL_RATE_HZ},
    inputs=(Input("session", "convert"),),
    outputs=(FRAMES_FILE, OBJECT_FRAMES_FILE, SESSION_FILE),
    publish={
        FRAMES_FILE: "frames/subject={subject}/{session_id}.parquet",
        OBJECT_FRAMES_FILE: "object_frames/subject={subject}/{session_id}.parquet",
        SESSION_FILE: "sessions/{session_id}.parquet",
    },
    code=(
        "pipeline.steps.frames",
        "stages.fileio",
        "stages.frames",
        "stages.mcap_chunk_writer",
        "stages.recovery",
        "stages.resample",
        "stages.salvage",
        "stages.session",
        "stages.session_mcap",
    ),
    doc="per-frame skeleton and object tables at the nominal rate, hive-partitioned by subject",
)
