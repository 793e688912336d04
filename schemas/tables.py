"""Arrow schemas of the Parquet tables and of the run ledger tables.

Every table atcrf writes is declared here, once. Changing any of them (a column added, renamed,
retyped or reordered) must bump `schemas.SCHEMA_VERSION`: every cache key includes it, so old
cached tables are never mixed with new ones.

Frames tables are written hive-partitioned by subject (`.../subject=<S>/<session>.parquet`): the
Parquet files themselves leave the `subject` column out and readers (DuckDB, pyarrow datasets)
restore it from the path. `*_FILE_SCHEMA` is the schema of one such file.
"""

from __future__ import annotations

import pyarrow as pa

from schemas.vocab import JOINTS

PARTITION_COLUMN = "subject"


def joint_column(joint: str, axis: str) -> str:
    """`HEAD`, `x` -> `head_x`: the frames table's column for one joint coordinate."""
    return f"{joint.lower()}_{axis}"


def confidence_column(joint: str) -> str:
    return f"{joint.lower()}_conf"


JOINT_POSITION_COLUMNS: tuple[str, ...] = tuple(joint_column(j, a) for j in JOINTS for a in "xyz")
JOINT_CONFIDENCE_COLUMNS: tuple[str, ...] = tuple(confidence_column(j) for j in JOINTS)

FRAMES_SCHEMA = pa.schema(
    [
        pa.field("session_id", pa.string(), nullable=False),
        pa.field("subject", pa.string(), nullable=False),
        pa.field("activity", pa.string(), nullable=False),
        pa.field("frame", pa.int64(), nullable=False),
        pa.field("time_s", pa.float64(), nullable=False),
        pa.field("tracked", pa.bool_(), nullable=False),
        *(pa.field(c, pa.float64()) for c in JOINT_POSITION_COLUMNS),
        *(pa.field(c, pa.float64()) for c in JOINT_CONFIDENCE_COLUMNS),
    ]
)

OBJECT_FRAMES_SCHEMA = pa.schema(
    [
        pa.field("session_id", pa.string(), nullable=False),
        pa.field("subject", pa.string(), nullable=False),
        pa.field("frame", pa.int64(), nullable=False),
        pa.field("time_s", pa.float64(), nullable=False),
        pa.field("object_id", pa.int32(), nullable=False),
        pa.field("object_type", pa.string(), nullable=False),
        *(pa.field(f"box_{c}", pa.float64()) for c in ("x1", "y1", "x2", "y2")),
        *(pa.field(f"centroid_{a}", pa.float64()) for a in "xyz"),
        *(pa.field(f"extent_{a}", pa.float64()) for a in "xyz"),
        pa.field("flags", pa.uint8(), nullable=False),
        pa.field("box_valid", pa.bool_(), nullable=False),
        pa.field("centroid_known", pa.bool_(), nullable=False),
        pa.field("extent_known", pa.bool_(), nullable=False),
        pa.field("lost", pa.bool_(), nullable=False),
    ]
)

# One row per session, written by the frames step beside the frames tables.
SESSIONS_SCHEMA = pa.schema(
    [
        pa.field("session_id", pa.string(), nullable=False),
        pa.field("subject", pa.string(), nullable=False),
        pa.field("activity", pa.string(), nullable=False),
        pa.field("n_frames", pa.int64(), nullable=False),
        pa.field("n_objects", pa.int32(), nullable=False),
        pa.field("object_ids", pa.list_(pa.int32()), nullable=False),
        pa.field("object_types", pa.list_(pa.string()), nullable=False),
        pa.field("duration_s", pa.float64(), nullable=False),
        pa.field("rate_hz", pa.float64(), nullable=False),
        pa.field("source", pa.string(), nullable=False),
        pa.field("source_digest", pa.string(), nullable=False),
        pa.field("simulated", pa.bool_(), nullable=False),
        pa.field("has_depth", pa.bool_(), nullable=False),
        pa.field("has_ground_truth", pa.bool_(), nullable=False),
        # read from a damaged recording as far as valid; what was lost (null: unknown)
        pa.field("recovered", pa.bool_(), nullable=False),
        pa.field("dropped_messages", pa.int64()),
        pa.field("lost_seconds", pa.float64()),
    ]
)

# The run ledger as tables (catalog `runs` and `steps`); the ledger itself is JSON lines.
RUNS_SCHEMA = pa.schema(
    [
        pa.field("run_id", pa.int64(), nullable=False),
        pa.field("started_at", pa.timestamp("us", tz="UTC"), nullable=False),
        pa.field("finished_at", pa.timestamp("us", tz="UTC")),
        pa.field("status", pa.string(), nullable=False),  # running | finished | failed | interrupted
        pa.field("command", pa.string(), nullable=False),
        pa.field("executor", pa.string(), nullable=False),
        pa.field("jobs", pa.int32(), nullable=False),
        pa.field("host", pa.string(), nullable=False),
        pa.field("pid", pa.int64(), nullable=False),
        pa.field("atcrf_version", pa.string(), nullable=False),
        pa.field("steps", pa.int64()),
        pa.field("ran", pa.int64()),
        pa.field("cached", pa.int64()),
        pa.field("failed", pa.int64()),
        pa.field("seconds", pa.float64()),
    ]
)

STEPS_SCHEMA = pa.schema(
    [
        pa.field("run_id", pa.int64(), nullable=False),
        pa.field("step", pa.string(), nullable=False),
        pa.field("target", pa.string(), nullable=False),  # session id, fold name, or "all"
        pa.field("key", pa.string()),  # null when an upstream failure left no key to compute
        pa.field("status", pa.string(), nullable=False),  # ran | cached | failed
        pa.field("seconds", pa.float64(), nullable=False),
        pa.field("error", pa.string()),
        pa.field("finished_at", pa.timestamp("us", tz="UTC"), nullable=False),
    ]
)


def file_schema(schema: pa.Schema) -> pa.Schema:
    """The schema of one hive-partitioned file: the table's without the partition column."""
    return schema.remove(schema.get_field_index(PARTITION_COLUMN))


FRAMES_FILE_SCHEMA = file_schema(FRAMES_SCHEMA)
OBJECT_FRAMES_FILE_SCHEMA = file_schema(OBJECT_FRAMES_SCHEMA)
