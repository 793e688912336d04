"""features: a session MCAP -> its segment feature tables under the ground-truth segmentation,
computed at the model's nominal rate `rate_hz` (stages.resample), as the frames step's tables.

Writes the six raw feature tables (schemas.feature_tables), `segments.parquet` with the ground
truth of each segment (sub-activity, and per object its affordance), and `session.json` (object
ids and types, activity, `labelled`), which the per-fold steps need to rebuild the CRF graphs.

A session without ground-truth segments (an unlabelled robot log) gets the same files, the
tables without rows and `"labelled": false`: failing it would fail its fold (all robot logs share
`fold-robot`); `fit` never trains on it, `label` skips it, and the segment step labels it over
detected segments.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from pipeline.engine.step import Input, NotRunnable, Ready, Step, StepContext
from pipeline.steps import code
from pipeline.steps.convert import UNPLACED_OBJECTS
from pipeline.steps.frames import NOMINAL_RATE_HZ
from schemas.files import FEATURE_FILES, SEGMENTS_FILE, SESSION_FILE, SESSION_MCAP, feature_file


def run(ctx: StepContext) -> dict[str, Any]:
    import pyarrow.parquet as pq

    from schemas.feature_tables import KINDS, feature_table_schema
    from stages.detection.store import has_ground_truth, segments_table, session_json
    from stages.features.segment import raw_features
    from stages.resample import resample_session
    from stages.session_mcap import read_session_mcap

    session = resample_session(read_session_mcap(ctx.inputs["session"] / SESSION_MCAP), ctx.params["rate_hz"])
    if has_ground_truth(session):
        segments = [(s.start_frame, s.end_frame) for s in session.ground_truth.segments]
        tables = raw_features(session, segments, stride=ctx.params["stride"]).tables()
    else:
        tables = {kind: feature_table_schema(kind).empty_table() for kind in KINDS}
    for kind, table in tables.items():
        pq.write_table(table, ctx.output(feature_file(kind)), compression="zstd")
    pq.write_table(segments_table(session), ctx.output(SEGMENTS_FILE), compression="zstd")
    ctx.output(SESSION_FILE).write_text(session_json(session))
    return {"subject": session.info.subject, "activity": session.info.activity, "labelled": has_ground_truth(session)}


# what to do about sessions without object positions, by source kind
REMEDIES = {
    "simulated": "the simulated source has depth = false (atcrf init --no-depth): re-create the workspace "
    "without --no-depth, or set depth = true in its atcrf.toml",
    "cad120": "add the videos' depth images (Depth_<frame>.png, or <video_id>_rgbd.txt) to the CAD-120 folder",
}
OTHER_REMEDY = "convert recordings whose /objects carry 3D centroids"


def needs_object_positions(ready: Sequence[Ready]) -> None:
    """Refuse, in one message, the sessions whose conversion placed some object nowhere in 3D
    (convert's `unplaced_objects` fact): their features cannot be computed."""
    lacking = [r for r in ready if r.facts["session"].get(UNPLACED_OBJECTS)]
    if not lacking:
        return
    ids = [r.target for r in lacking]
    shown = ", ".join(ids[:3]) + (f" and {len(ids) - 3} more" if len(ids) > 3 else "")
    kinds = dict.fromkeys(r.session.kind if r.session is not None else "" for r in lacking)
    remedies = "; ".join(dict.fromkeys(REMEDIES.get(kind, OTHER_REMEDY) for kind in kinds))
    raise NotRunnable(
        f"features need every object's 3D position, which comes from depth images; {len(ids)} of {len(ready)} "
        f"sessions have objects without one ({shown}): {remedies}; or stop before features with "
        "`atcrf run --until frames`",
        ids,
    )


# Frame stride of the strided features: 2. On 40 simulated sessions (4 leave-one-subject-out folds, full
# model) strides 1, 2 and 10 tie, the original's 5 is the worst, and extraction costs about the same at
# every stride (bench/RESULTS.md, "Feature stride"); 2 rather than 1: the same accuracy with half the
# sampled frames.
STEP = Step(
    name="features",
    version=5,  # 5: hands named by role (active, other; the scene mirrored where the left hand is active), temporal
    # edges carry distances moved (additive) and their per-frame ratios are non-additive
    expand="session",
    func=run,
    params={"stride": 2, "rate_hz": NOMINAL_RATE_HZ},
    inputs=(Input("session", "convert"),),
    outputs=(*FEATURE_FILES, SEGMENTS_FILE, SESSION_FILE),
    publish={
        f: f"features/{f.removesuffix('.parquet')}/subject={{subject}}/{{session_id}}.parquet" for f in FEATURE_FILES
    },
    check=needs_object_positions,
    code=(
        "pipeline.steps.features",
        *code.FEATURES,
        *code.SESSION_IO,
        "stages.crf.graph",
        "stages.detection.examples",
        "stages.detection.store",
        "stages.session",
    ),
    doc="segment node and edge features under the ground-truth segmentation (no rows for an unlabelled session)",
)
