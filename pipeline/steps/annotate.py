"""annotate: a session MCAP + what atcrf detected in it -> the annotated MCAP (stages.export.annotate).

The session is brought to the model's nominal rate `rate_hz` first (stages.resample), the
frames the predictions number: a 30 Hz robot log is annotated at 14 Hz, CAD-120 as it is.

The detections are the predictions of the fold that tests the session (the per-fold `label`
step labels all of its test sessions at once), read with `sessions="fold"`. Every (method,
segmentation) of the chosen methods found in any predictions input goes in. By default only the
model's methods (full, additive): a replay shows what atcrf found, and the baselines (chance,
max_class) are noise on screen; list them in `methods` to see them too. The first labeling
colours the object boxes, so the order of `methods` matters.

Another source of predictions (e.g. a segmentation step's labels over detected segments) is
one more entry in PREDICTION_SOURCES, and one more input.
The fold's anticipations (the anticipate step's top-3 of every method, with their anticipated
trajectories) go in as /anticipation. A robot log's decisions (the respond step's, an optional
input: respond runs on robot logs only) go in as /decisions, its instructions as /instructions.
"""

from __future__ import annotations

from typing import Any

from pipeline.engine.step import Input, Step, StepContext
from pipeline.steps import code
from pipeline.steps.frames import NOMINAL_RATE_HZ
from schemas import messages as m
from schemas.files import ANTICIPATED_TRAJECTORIES_FILE, ANTICIPATIONS_FILE, DECISIONS_FILE, OBJECT_ANTICIPATIONS_FILE

ANNOTATED_MCAP = "annotated.mcap"

# input name -> (per-fold step writing a predictions table, its file name)
PREDICTION_SOURCES: dict[str, tuple[str, str]] = {
    "predictions": ("label", "predictions.parquet"),  # ground-truth segmentation
    "segmented": ("segment", "predictions.parquet"),  # dp, dp_moves, heuristic, combined
}


def run(ctx: StepContext) -> dict[str, Any]:
    import pyarrow.parquet as pq

    from schemas.files import SESSION_MCAP
    from stages.detection.predictions import labelings_from_predictions
    from stages.errors import InputError
    from stages.export.annotate import write_annotated_mcap
    from stages.export.frame_labels import labeling_name
    from stages.resample import resample_session
    from stages.session_mcap import read_session_mcap

    session = resample_session(read_session_mcap(ctx.inputs["session"] / SESSION_MCAP), ctx.params["rate_hz"])
    sid, methods = session.info.session_id, ctx.params["methods"]
    detections, origin = [], {}
    paths = [ctx.inputs[name] / filename for name, (_, filename) in PREDICTION_SOURCES.items()]
    for path in paths:
        for labeling in labelings_from_predictions(pq.read_table(path), sid, session.info.object_ids, methods, path):
            if labeling_name(labeling) in origin:
                raise InputError(
                    path,
                    f"session {sid}",
                    f"{labeling_name(labeling)} is also in {origin[labeling_name(labeling)]}",
                    "one source per (method, segmentation)",
                )
            origin[labeling_name(labeling)] = path
            detections.append(labeling)
    if not detections:
        raise InputError(
            paths[0],
            None,
            f"no predictions of methods {', '.join(methods) or '(none)'} for session {sid}",
            "rows of the session for a method in [steps.annotate] methods",
        )
    detections.sort(key=lambda d: methods.index(d.method))  # stable: each source's segmentations stay in order
    folder = ctx.inputs["anticipations"]
    only_this = [("session_id", "=", sid)]
    anticipations = tuple(
        pq.read_table(folder / name, filters=only_this)
        for name in (ANTICIPATIONS_FILE, OBJECT_ANTICIPATIONS_FILE, ANTICIPATED_TRAJECTORIES_FILE)
    )
    decisions = pq.read_table(ctx.inputs["decisions"] / DECISIONS_FILE) if "decisions" in ctx.inputs else None
    counts = write_annotated_mcap(ctx.output(ANNOTATED_MCAP), session, detections, anticipations, decisions)
    return {
        "subject": session.info.subject,
        "activity": session.info.activity,
        "detected": [labeling_name(d) for d in detections],
        "anticipation_rows": anticipations[0].num_rows,
        "decisions": counts.get(m.TOPIC_DECISIONS, 0),
    }


STEP = Step(
    name="annotate",
    version=6,  # 5: the anticipated trajectories in /anticipation; 6: /instructions and /decisions of a robot
    # log (other sessions: the same bytes as 5)
    expand="session",
    func=run,
    params={"methods": ["full", "additive"], "rate_hz": NOMINAL_RATE_HZ},
    inputs=(
        Input("session", "convert"),
        *(Input(name, step, sessions="fold") for name, (step, _) in PREDICTION_SOURCES.items()),
        Input("anticipations", "anticipate", sessions="fold"),
        Input("decisions", "respond", optional=True),  # robot logs only
    ),
    outputs=(ANNOTATED_MCAP,),
    publish={ANNOTATED_MCAP: "annotated/{session_id}.mcap"},
    code=(
        "pipeline.steps.annotate",
        *code.MODEL,
        *code.FEATURES,
        *code.SESSION_IO,
        "schemas.messages",
        "stages.detection.label",
        "stages.detection.predictions",
        "stages.export.annotate",
        "stages.export.anticipation_messages",
        "stages.export.decision_messages",
        "stages.export.frame_labels",
        "stages.export.palette",
    ),
    doc="the annotated MCAP: session topics + /labels/detected, /tf, /markers, /anticipation, /decisions",
)
