"""anticipate: one fold's test sessions anticipated online by every method (paper section 8.3;
../shared/ANTICIPATION.md's protocol), with the past segmented by the ground truth up to the
observed frame (labelled sessions) and by the heuristic segmentation of the observed prefix.

Reads the fold's detection, anticipation and motion models (`fit`), the segmentation terms the
fold's `segment` step learnt (for 'full', which segments the observed past online with them), and
the test sessions' MCAPs (`convert`, at the model's nominal rate like the features step). Writes the top-3 hypotheses of
every anticipation as runs with their truth (anticipations, object_anticipations), the
trajectories of those hypotheses that have one (anticipated_trajectories), and the
next-segment protocol's predictions of the labelled sessions (next_segment), for
evaluate_anticipation. An unlabelled session has no ground-truth segmentation: it is anticipated
over the heuristic one only, its truth null.
"""

from __future__ import annotations

from typing import Any

from pipeline.engine.step import Input, Step, StepContext
from pipeline.steps import code
from pipeline.steps.frames import NOMINAL_RATE_HZ
from pipeline.steps.segment import PARAMS_FILE
from schemas.files import (
    ANTICIPATED_TRAJECTORIES_FILE,
    ANTICIPATIONS_FILE,
    NEXT_SEGMENT_FILE,
    OBJECT_ANTICIPATIONS_FILE,
    SESSION_MCAP,
)

METHODS = ["chance", "nn_exemplar", "co_occurrence", "markov", "atcrf_discrete", "atcrf", "full", "full_no_types"]
SEGMENTATIONS = ["ground_truth", "heuristic"]


def run(ctx: StepContext) -> dict[str, Any]:
    import pyarrow as pa
    import pyarrow.parquet as pq

    from schemas.anticipation_tables import (
        ANTICIPATED_TRAJECTORIES_SCHEMA,
        ANTICIPATIONS_SCHEMA,
        NEXT_SEGMENT_SCHEMA,
        OBJECT_ANTICIPATIONS_SCHEMA,
    )
    from stages.anticipation.models import AnticipationModel
    from stages.anticipation.motion import MotionModel
    from stages.anticipation.online import anticipate_methods, next_segment_methods
    from stages.anticipation.scoring import anticipation_tables, next_segment_rows
    from stages.anticipation.trajectory_outputs import trajectory_table
    from stages.anticipation.truth import frame_truth
    from stages.detection.model import DetectionModel
    from stages.detection.store import has_ground_truth
    from stages.features.frame import frame_quantities
    from stages.resample import resample_session
    from stages.segmentation.params_file import load_params
    from stages.session_mcap import read_session_mcap

    p = ctx.params
    detection = DetectionModel.load(ctx.inputs["model"])
    model = AnticipationModel.load(ctx.inputs["model"])
    motion = MotionModel.load(ctx.inputs["model"])
    segmentation_params = load_params(ctx.inputs["segmentation"] / PARAMS_FILE)
    fold = ctx.fold.number
    tables: list[pa.Table] = []
    object_tables: list[pa.Table] = []
    next_tables: list[pa.Table] = []
    trajectory_tables: list[pa.Table] = []
    points = 0
    for _, path in sorted(ctx.inputs["test"].items()):
        session = resample_session(read_session_mcap(path / SESSION_MCAP), p["rate_hz"])
        info = session.info
        labelled = has_ground_truth(session)
        truth_sub, truth_aff = frame_truth(session.ground_truth, session.frames, session.n_objects)
        anticipations = []
        for segmentation in p["segmentations"]:
            if segmentation == "ground_truth" and not labelled:
                continue
            by_method = anticipate_methods(
                session,
                detection,
                model,
                p["methods"],
                segmentation,
                horizons_s=p["horizons_s"],
                every_s=p["every_s"],
                rate_hz=p["rate_hz"],
                seed=p["seed"],
                n_hypotheses=p["n_hypotheses"],
                motion=motion,
                n_particles=p["n_particles"],
                keep=p["keep_particles"],
                segmentation_params=segmentation_params,
                lookback_s=p["lookback_s"],
            )
            for method in p["methods"]:
                anticipations.extend(by_method[method])
        points += len(anticipations)
        table, object_table = anticipation_tables(
            anticipations, truth_sub, truth_aff, fold, info.subject, info.object_ids, k=p["top_k"]
        )
        tables.append(table)
        object_tables.append(object_table)
        trajectory_tables.append(
            trajectory_table(
                anticipations, frame_quantities(session), fold, info.subject, info.object_ids, k=p["top_k"]
            )
        )
        if labelled and session.ground_truth is not None:
            predicted = next_segment_methods(session, detection, model, p["methods"], seed=p["seed"], motion=motion)
            for method, (sub, aff) in predicted.items():
                next_tables.append(
                    next_segment_rows(
                        session.ground_truth,
                        sub,
                        aff,
                        method=method,
                        session_id=info.session_id,
                        fold=fold,
                        subject=info.subject,
                    )
                )
    for name, parts, schema in (
        (ANTICIPATIONS_FILE, tables, ANTICIPATIONS_SCHEMA),
        (OBJECT_ANTICIPATIONS_FILE, object_tables, OBJECT_ANTICIPATIONS_SCHEMA),
        (NEXT_SEGMENT_FILE, next_tables, NEXT_SEGMENT_SCHEMA),
        (ANTICIPATED_TRAJECTORIES_FILE, trajectory_tables, ANTICIPATED_TRAJECTORIES_SCHEMA),
    ):
        table = pa.concat_tables(parts) if parts else schema.empty_table()
        pq.write_table(table.cast(schema), ctx.output(name), compression="zstd")
    return {"test_sessions": len(ctx.inputs["test"]), "anticipations": points}


STEP = Step(
    name="anticipate",
    version=7,  # 2: features name hands by role, temporal edges carry distances moved; 3: futures from the
    # current segment's likely labels, one median length per segment; 4: the particle methods atcrf, full,
    # full_no_types (the motion model); 5: anticipated_trajectories; 6: full segments the past with the
    # segment step's learnt terms; 7: full re-segments only the last lookback_s of the past at each point
    # (earlier segments committed), full and full_no_types share it, its moves seeded per (session, point)
    expand="fold",
    func=run,
    params={
        "methods": METHODS,
        "segmentations": SEGMENTATIONS,
        "horizons_s": [1.0, 3.0, 10.0],
        "every_s": 0.5,
        "n_hypotheses": 10,
        "n_particles": 40,
        "keep_particles": 20,
        "lookback_s": 5.0,  # of the past 'full' re-segments at each point; longer than a session: all of it
        "top_k": 3,
        "seed": 0,
        "rate_hz": NOMINAL_RATE_HZ,
    },
    inputs=(
        Input("model", "fit"),
        Input("segmentation", "segment"),
        Input("test", "convert", sessions="test"),
    ),
    outputs=(ANTICIPATIONS_FILE, OBJECT_ANTICIPATIONS_FILE, NEXT_SEGMENT_FILE, ANTICIPATED_TRAJECTORIES_FILE),
    publish={
        ANTICIPATIONS_FILE: "anticipations/{target}.parquet",
        OBJECT_ANTICIPATIONS_FILE: "object_anticipations/{target}.parquet",
        NEXT_SEGMENT_FILE: "next_segment/{target}.parquet",
        ANTICIPATED_TRAJECTORIES_FILE: "anticipated_trajectories/{target}.parquet",
    },
    code=(
        "pipeline.steps.anticipate",
        *code.MODEL,
        *code.FEATURES,
        *code.SESSION_IO,
        *code.ANTICIPATION,
        "stages.detection.evaluate",
        "stages.detection.store",
        "stages.evaluation",
    ),
    doc="every anticipation method's top-3 futures of the fold's test sessions, every 0.5 s, at 1, 3 and 10 s",
)
