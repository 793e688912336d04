"""segment: one fold's test sessions segmented and labelled without their ground truth (Table 1
rows 6-9): segmentations 'dp', 'dp_moves', 'heuristic', 'combined', method 'full'.

Reads the fold's model (`fit`) and the sessions' MCAPs (`convert`, brought to the model's
nominal rate `rate_hz` by stages.resample like the features step's; the ground truth of a test
session is never used to segment it, only to fill the predictions' `truth` column). Published
as results/segment_predictions/ (catalog view segment_predictions, the predictions schema), so
that the predictions view keeps the ground-truth segmentation's nodes only. The DP's
boundary evidence and length prior are learnt on the fold's training sessions: the boundary
model on up to `boundary_sessions` of them, its weight and the prior chosen on `prior_sessions`
others (evenly spaced in session-id order; stages.segmentation.training), and on those same
sessions the moves' temperature and the vote's weights; prior_sessions 0: none.
Candidate segments are described with the frame stride of the training features (read from
their tables), as the model expects. The learnt terms are written as segmentation_params.json
(stages.segmentation.params_file), for the anticipate step's online segmentation of the past.
"""

from __future__ import annotations

from typing import Any

from pipeline.engine.step import Input, Step, StepContext
from pipeline.steps import code
from pipeline.steps.frames import NOMINAL_RATE_HZ
from schemas.files import SESSION_MCAP

PREDICTIONS_FILE = "predictions.parquet"
TRUTH_FILE = "truth.parquet"  # the ground-truth segments of the labelled test sessions, for evaluate_segmentation
PARAMS_FILE = "segmentation_params.json"  # the terms learnt on the training sessions, for anticipate


def run(ctx: StepContext) -> dict[str, Any]:
    import pyarrow as pa
    import pyarrow.parquet as pq

    from schemas.detection_tables import PREDICTIONS_SCHEMA, TRUTH_SCHEMA
    from stages.detection.model import DetectionModel
    from stages.detection.store import has_ground_truth
    from stages.features.frame import frame_quantities
    from stages.resample import resample_session
    from stages.segmentation.candidates import SegmentationParams, labeling_from, segment_session
    from stages.segmentation.params_file import save_params
    from stages.segmentation.results import prediction_rows, truth_of, truth_rows
    from stages.segmentation.training import fitted_segmentation_params, scorer_facts, training_feature_stride
    from stages.session_mcap import read_session_mcap

    p = ctx.params
    model = DetectionModel.load(ctx.inputs["model"])
    params = SegmentationParams(
        boundary_stride=p["boundary_stride"],
        top_k=p["top_k"],
        n_moves=p["n_moves"],
        feature_stride=training_feature_stride(ctx.inputs["train_features"]),
        seed=p["seed"],
    )
    train_mcaps = [path / SESSION_MCAP for _, path in sorted(ctx.inputs["train"].items())]
    params, n_prior, n_boundary = fitted_segmentation_params(
        model, train_mcaps, params, p["prior_sessions"], p["boundary_sessions"], p["rate_hz"]
    )
    save_params(ctx.output(PARAMS_FILE), params)
    fold = ctx.fold.number
    columns: dict[str, list] = {f.name: [] for f in PREDICTIONS_SCHEMA}
    truths: dict[str, list] = {f.name: [] for f in TRUTH_SCHEMA}
    for _, path in sorted(ctx.inputs["test"].items()):
        session = resample_session(read_session_mcap(path / SESSION_MCAP), p["rate_hz"])
        frames = frame_quantities(session)
        results = segment_session(frames, model, params)
        labelings = [labeling_from(results[name], frames, model, name, params.feature_stride) for name in results]
        truth = truth_of(session.ground_truth, session.info.activity) if has_ground_truth(session) else None
        rows = prediction_rows(
            session.info.session_id, session.info.subject, fold, session.info.object_ids, labelings, truth
        )
        for name in columns:
            columns[name].extend(rows[name])
        if truth is not None:
            for name, values in truth_rows(session.info.session_id, session.info.object_ids, truth).items():
                truths[name].extend(values)
    pq.write_table(pa.table(columns, schema=PREDICTIONS_SCHEMA), ctx.output(PREDICTIONS_FILE), compression="zstd")
    pq.write_table(pa.table(truths, schema=TRUTH_SCHEMA), ctx.output(TRUTH_FILE), compression="zstd")
    return {
        "test_sessions": len(ctx.inputs["test"]),
        "prior_sessions": n_prior,
        "boundary_sessions": n_boundary,
        **scorer_facts(params),
    }


STEP = Step(
    name="segment",
    version=14,  # 12: features name hands by role, the DP's transition prior from the temporal skeleton bits;
    # 13: the learnt terms written as segmentation_params.json; 14: the activity from the result's features
    expand="fold",
    func=run,
    params={
        "boundary_stride": 5,
        "top_k": 2,
        "n_moves": 10,
        "seed": 0,
        "prior_sessions": 20,
        "boundary_sessions": 70,
        "rate_hz": NOMINAL_RATE_HZ,
    },
    inputs=(
        Input("model", "fit"),
        Input("test", "convert", sessions="test"),
        Input("train", "convert", sessions="train"),
        Input("train_features", "features", sessions="train"),
    ),
    outputs=(PREDICTIONS_FILE, TRUTH_FILE, PARAMS_FILE),
    publish={PREDICTIONS_FILE: "segment_predictions/{target}.parquet"},
    code=(
        "pipeline.steps.segment",
        *code.MODEL,
        *code.SESSION_IO,
        "stages.detection.store",
        "stages.evaluation",
        "stages.features",
        "stages.geometry",
        "stages.segmentation",
        "stages.segments",
        "stages.subsets",
    ),
    doc="test sessions segmented (DP, moves, heuristics, vote) and labelled by the full model",
)
