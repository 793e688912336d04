"""The names of the files that one step writes and another step or a stage reads back: the convert
step's session MCAP, the features step's tables and the anticipate step's tables. They live here
because schemas/ is the one layer that both pipeline/ (the steps writing them) and stages/
(stages.detection.store reading a features folder) may import.
"""

from __future__ import annotations

from schemas.feature_tables import KINDS

SESSION_MCAP = "session.mcap"  # the convert step's canonical session MCAP


def feature_file(kind: str) -> str:
    """The features step's table of one kind (schemas.feature_tables.KINDS)."""
    return f"{kind}.parquet"


FEATURE_FILES = tuple(feature_file(kind) for kind in KINDS)
SEGMENTS_FILE = "segments.parquet"  # the ground truth of each segment the features describe
SESSION_FILE = "session.json"  # object ids and types, activity, `labelled`

# the anticipate step's tables (schemas.anticipation_tables), which evaluate_anticipation scores
ANTICIPATIONS_FILE = "anticipations.parquet"
OBJECT_ANTICIPATIONS_FILE = "object_anticipations.parquet"
NEXT_SEGMENT_FILE = "next_segment.parquet"
ANTICIPATED_TRAJECTORIES_FILE = "anticipated_trajectories.parquet"
# the detect_online step's tables (schemas.anticipation_tables)
ONLINE_DETECTION_FILE = "online_detection.parquet"
TRAJECTORY_ERRORS_FILE = "trajectory_errors.parquet"

# the respond step's decisions (schemas.response_tables), which evaluate_response scores
DECISIONS_FILE = "decisions.parquet"
