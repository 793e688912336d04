"""segment: one fold's test sessions segmented and labelled without their ground truth (Table 1
rows 6-9): segmentations 'dp', 'dp_moves', 'heuristic', 'combined', method 'full'.

Reads the fold's model (`fit`) and the sessions' MCAPs (`convert`, brought to the model's
nominal rate `rate_hz` by stages.resample like the features step's; the ground truth of a test
session is never used to segment it, only to fill the predictions' `truth` column). Published
as results/segment_predictions/ (catalog view segment_predictions, the predictions schema), so
that the predictions view keeps the ground-truth segmentation's nodes only. The DP's
boundary evidence and length prior are learnt on the fold's training sessions: the boundary
model on up to `boundary_sessions` of them, its weight and the prior chosen on `prior_sessions`
others (evenly spaced in session-id order; stages.segmentation.candidates.choose_scorer_terms),
and on those same sessions the moves' temperature and the vote's weights (choose_vote_weights);
prior_sessions 0: none.
Candidate segments are described with the frame stride of the training features (read from
their tables), as the model expects.
"""

from __future__ import annotations

from typing import Any

from pipeline.engine.step import Input, Step, StepContext
from pipeline.steps.frames import NOMINAL_RATE_HZ

PREDICTIONS_FILE = "predictions.parquet"
TRUTH_FILE = "truth.parquet"  # the ground-truth segments of the labelled test sessions, for evaluate_segmentation


def evenly_spaced(items: list, count: int) -> list:
    """`count` items spread over `items` (all of them when there are fewer)."""
    if count >= len(items):
        return list(items)
    step = len(items) / count
    return [items[int(i * step)] for i in range(count)]


def labelled_sessions(paths: list, rate_hz: float) -> list:
    """(frames, ground truth) of the sessions at `paths` that have ground truth."""
    from pipeline.steps.convert import SESSION_MCAP
    from stages.detection.store import has_ground_truth
    from stages.features.frame import frame_quantities
    from stages.resample import resample_session
    from stages.session_mcap import read_session_mcap

    out = []
    for path in paths:
        session = resample_session(read_session_mcap(path / SESSION_MCAP), rate_hz)
        if has_ground_truth(session):
            out.append((frame_quantities(session), session.ground_truth))
    return out


def fitted_segmentation_params(model, train_paths: list, p: dict, params):
    """`params` with the DP's boundary evidence and length prior, then the moves' temperature and
    the vote's weights, learnt on the fold's training sessions
    (stages.segmentation.candidates.choose_scorer_terms and choose_vote_weights): all are chosen
    on `prior_sessions` of them, the boundary model fitted on up to `boundary_sessions` of the
    others (both evenly spaced in session-id order).
    Unchanged when prior_sessions is 0."""
    from stages.segmentation.candidates import choose_scorer_terms, choose_vote_weights

    chosen = evenly_spaced(train_paths, p["prior_sessions"]) if p["prior_sessions"] > 0 else []
    train = labelled_sessions(chosen, p["rate_hz"])
    if not train:
        return params, 0, 0
    others = (
        evenly_spaced([path for path in train_paths if path not in chosen], p["boundary_sessions"])
        if p["boundary_sessions"] > 0
        else []
    )
    boundary_train = labelled_sessions(others, p["rate_hz"])
    params = choose_scorer_terms(train, boundary_train, model, params)
    return choose_vote_weights(train, model, params), len(train), len(boundary_train)


def training_feature_stride(train_features: dict) -> int:
    """The frame stride of the features the fold's model was trained on (their table metadata),
    so that candidates are described exactly as the training segments were."""
    import pyarrow.parquet as pq

    from stages.errors import MissingInputError

    if not train_features:
        raise MissingInputError("segment: the fold has no training sessions with features")
    first = sorted(train_features.items())[0][1]
    return int(pq.read_schema(first / "skeleton.parquet").metadata[b"atcrf.stride"])


def truth_schema():
    import pyarrow as pa

    return pa.schema(
        [
            ("session_id", pa.string()),
            ("activity", pa.string()),
            ("segment", pa.int32()),
            ("start_frame", pa.int64()),
            ("end_frame", pa.int64()),
            ("labels", pa.list_(pa.int64())),
            ("object_ids", pa.list_(pa.int64())),
        ]
    )


def scorer_facts(params) -> dict[str, float]:
    if params.prior is None:
        return {}
    return {
        "boundary_weight": params.boundary_weight,
        "temperature": params.temperature,
        "dp_best_votes": params.votes.dp_best,
        "heuristic_share": params.votes.heuristic_share,
        **{f"prior_{name}": round(value, 6) for name, value in vars(params.prior).items()},
    }


def run(ctx: StepContext) -> dict[str, Any]:
    import pyarrow as pa
    import pyarrow.parquet as pq

    from pipeline.steps.convert import SESSION_MCAP
    from pipeline.steps.label import fold_number
    from schemas.detection_tables import PREDICTIONS_SCHEMA
    from stages.detection.model import DetectionModel
    from stages.detection.store import has_ground_truth
    from stages.features.frame import frame_quantities
    from stages.resample import resample_session
    from stages.segmentation.candidates import SegmentationParams, labeling_from, segment_session
    from stages.segmentation.results import TRUTH_COLUMNS, prediction_rows, truth_of, truth_rows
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
    train_paths = [path for _, path in sorted(ctx.inputs["train"].items())]
    params, n_prior, n_boundary = fitted_segmentation_params(model, train_paths, p, params)
    fold = fold_number(ctx.fold.test_subject)
    columns: dict[str, list] = {f.name: [] for f in PREDICTIONS_SCHEMA}
    truths: dict[str, list] = {name: [] for name in TRUTH_COLUMNS}
    for _, path in sorted(ctx.inputs["test"].items()):
        session = resample_session(read_session_mcap(path / SESSION_MCAP), p["rate_hz"])
        frames = frame_quantities(session)
        results = segment_session(frames, model, params)
        labelings = [labeling_from(results[name], frames, model, name) for name in results]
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
    pq.write_table(pa.table(truths, schema=truth_schema()), ctx.output(TRUTH_FILE), compression="zstd")
    return {
        "test_sessions": len(ctx.inputs["test"]),
        "prior_sessions": n_prior,
        "boundary_sessions": n_boundary,
        **scorer_facts(params),
    }


STEP = Step(
    name="segment",
    version=11,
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
    outputs=(PREDICTIONS_FILE, TRUTH_FILE),
    publish={PREDICTIONS_FILE: "segment_predictions/{target}.parquet"},
    code=(
        "pipeline.steps.segment",
        "stages.resample",
        "stages.segmentation",
        "stages.detection",
        "stages.features",
        "stages.crf",
    ),
    doc="test sessions segmented (DP, moves, heuristics, vote) and labelled by the full model",
)
