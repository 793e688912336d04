"""Arrow schemas of the anticipation results (catalog views `anticipations`, `object_anticipations`).

One row per (method, segmentation, fold, session, anticipation point, horizon, hypothesis rank,
run of future frames): the top-3 distinct hypotheses of an anticipation (stages.anticipation.
hypotheses.Anticipation.top), each cut into runs of consecutive future frames first_frame..
last_frame (0-based positions, inclusive) over which both its label and the truth stay the same.
A run is the table's unit instead of a single frame because a 10 s horizon has 140 frames:
per-frame rows would make the table two orders of magnitude larger, while every per-frame metric
is a sum over runs weighted by `last_frame - first_frame + 1`.

truth is the ground-truth label of those frames; null where no ground-truth segment covers them
or they lie past the session's end (such frames are not scored). object_anticipations adds the
object (its index in the session's object order and its id) and holds affordances.
"""

from __future__ import annotations

import pyarrow as pa

_KEYS = [
    ("method", pa.string()),
    ("segmentation", pa.string()),
    ("fold", pa.string()),
    ("subject", pa.string()),
    ("session_id", pa.string()),
    ("observed_until_frame", pa.int64()),
    ("horizon_s", pa.float64()),
    ("rank", pa.int32()),
    ("weight", pa.float64()),
    ("first_frame", pa.int64()),
    ("last_frame", pa.int64()),
]

ANTICIPATIONS_SCHEMA = pa.schema([*_KEYS, ("sub_activity", pa.string()), ("truth", pa.string())])

OBJECT_ANTICIPATIONS_SCHEMA = pa.schema(
    [
        *_KEYS,
        ("object_index", pa.int32()),
        ("object_id", pa.int64()),
        ("affordance", pa.string()),
        ("truth", pa.string()),
    ]
)

ANTICIPATION_METRICS = ("micro_pr", "macro_precision", "macro_recall", "macro_f1", "top3")
NON_NULL_SUFFIX = "_non_null"

# The later literature's protocol (S-RNN, CVPR 2016): with the ground-truth segmentation, at the
# end of each segment but the last, the labels of the next one. `segment` is the index of the
# predicted segment (1..S-1) in the session's ground truth; object_index is -1 for the
# sub-activity row and the object's index in the session's object order for its affordance.
NEXT_SEGMENT_SCHEMA = pa.schema(
    [
        ("method", pa.string()),
        ("fold", pa.string()),
        ("subject", pa.string()),
        ("session_id", pa.string()),
        ("segment", pa.int32()),
        ("target", pa.string()),
        ("object_index", pa.int32()),
        ("predicted", pa.string()),
        ("truth", pa.string()),
    ]
)

# Online detection of the past (Table 3, stages.anticipation.online_detection): per anticipation
# point, the three most recent ended ground-truth segments' online labels; `segment` indexes the
# session's ground truth, object_index is -1 for the sub-activity row.
ONLINE_DETECTION_SCHEMA = pa.schema(
    [
        ("method", pa.string()),
        ("segmentation", pa.string()),
        ("fold", pa.string()),
        ("subject", pa.string()),
        ("session_id", pa.string()),
        ("observed_until_frame", pa.int64()),
        ("segment", pa.int32()),
        ("target", pa.string()),
        ("object_index", pa.int32()),
        ("predicted", pa.string()),
        ("truth", pa.string()),
    ]
)

# Trajectory error (Fig. 13, stages.anticipation.trajectory_error): one row per (method, query,
# horizon): the modified Hausdorff distance in cm between the anticipated and the true trajectory
# of the segment's moved thing (mover: object index, -1 right hand, -2 left hand) over the
# n_frames after observed_until_frame within the segment and the horizon; progress in tenths.
TRAJECTORY_ERRORS_SCHEMA = pa.schema(
    [
        ("method", pa.string()),
        ("fold", pa.string()),
        ("subject", pa.string()),
        ("session_id", pa.string()),
        ("segment", pa.int32()),
        ("sub_activity", pa.string()),
        ("mover", pa.int32()),
        ("observed_until_frame", pa.int64()),
        ("progress", pa.float64()),
        ("horizon_s", pa.float64()),
        ("n_frames", pa.int64()),
        ("mhd_cm", pa.float64()),
    ]
)

# The anticipated trajectories (stages.anticipation.trajectory_outputs): one row per top-3
# hypothesis with a trajectory (the particle methods'), keyed as the anticipations rows are:
# mover (object index, -1 right hand, -2 left hand) and its object_id (null for a hand),
# positions of future frames first_frame..last_frame (observed_until_frame + 1 .. + H), row-major
# x, y, z in metres (canonical frame), and the target: where its motion ends within the horizon
# (the heatmap's sampled target, or the centroid a hand reaches for), null where it is still
# moving at the horizon.
ANTICIPATED_TRAJECTORIES_SCHEMA = pa.schema(
    [
        *_KEYS,
        ("mover", pa.int32()),
        ("object_id", pa.int64()),
        ("positions", pa.list_(pa.float64())),
        ("target_x", pa.float64()),
        ("target_y", pa.float64()),
        ("target_z", pa.float64()),
    ]
)
