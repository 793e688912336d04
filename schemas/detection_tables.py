"""Arrow schemas of the detection results: predictions (one row per labelled node) and metrics.

predictions: per (session, method, segmentation) one row per segment's sub-activity node, one per
segment and object for the affordance node, and one for the session's high-level activity
(segment = -1, object_id = -1). `truth` is null where the session is unlabelled.

metrics: one row per (method, task, target, segmentation, fold, subject, horizon_s, metric) with
value and n (how many items it was computed over); horizon_s is null for detection. The catalog's
`metrics` view adds run_id.

truth: the ground-truth segments of a fold's labelled test sessions (the segment step's
truth.parquet), labels holding the sub-activity index then each object's affordance index, so
that evaluating a segmentation reads no session file.
"""

from __future__ import annotations

import pyarrow as pa

TASKS = ("detection", "anticipation", "next_segment", "online_detection", "trajectory")
TARGETS = ("sub_activity", "affordance", "activity", "segmentation", "trajectory")
DETECTION_METRICS = ("micro_pr", "macro_precision", "macro_recall", "macro_f1")

PREDICTIONS_SCHEMA = pa.schema(
    [
        ("session_id", pa.string()),
        ("subject", pa.string()),
        ("fold", pa.string()),
        ("method", pa.string()),
        ("segmentation", pa.string()),
        ("target", pa.string()),
        ("segment", pa.int32()),
        ("object_id", pa.int32()),
        ("start_frame", pa.int64()),
        ("end_frame", pa.int64()),
        ("predicted", pa.string()),
        ("truth", pa.string()),
        ("energy", pa.float64()),
        ("backend", pa.string()),
    ]
)

METRICS_SCHEMA = pa.schema(
    [
        ("method", pa.string()),
        ("task", pa.string()),
        ("target", pa.string()),
        ("segmentation", pa.string()),
        ("fold", pa.string()),
        ("subject", pa.string()),
        ("horizon_s", pa.float64()),
        ("metric", pa.string()),
        ("value", pa.float64()),
        ("n", pa.int64()),
    ]
)

# the fit step's inner cross-validation (stages.detection.selection): one row per (inner fold, grid
# point), held_out_subject naming the inner fold's held-out training subject, and per fold one row
# with held_out_subject null giving the chosen values (scores null)
HYPERPARAMETERS_SCHEMA = pa.schema(
    [
        ("fold", pa.string()),
        ("held_out_subject", pa.string()),
        ("C", pa.float64()),
        ("loss", pa.string()),
        ("sub_activity_micro", pa.float64()),
        ("affordance_micro", pa.float64()),
        ("criterion", pa.float64()),  # the mean of the two micro P/R
        ("iterations", pa.int64()),
        ("converged", pa.bool_()),
        ("chosen", pa.bool_()),
    ]
)

TRUTH_SCHEMA = pa.schema(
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
