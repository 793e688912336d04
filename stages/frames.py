"""A Session as Arrow tables: one row per frame (`frames`), one per frame and object
(`object_frames`), and one summary row (`sessions`), with the schemas of schemas.tables.

Columns are built from whole arrays (no loop over frames). Time is seconds from the session's
first stamp, so CAD-120 frame f sits at (f - 1) / rate and a robot log starts at zero.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pyarrow as pa

from schemas.messages import FLAG_BOX_VALID, FLAG_CENTROID, FLAG_EXTENT, FLAG_LOST
from schemas.tables import (
    FRAMES_SCHEMA,
    JOINT_CONFIDENCE_COLUMNS,
    JOINT_POSITION_COLUMNS,
    OBJECT_FRAMES_SCHEMA,
    PARTITION_COLUMN,
    SESSIONS_SCHEMA,
)
from stages.session import Session


def time_s(session: Session) -> np.ndarray:
    stamps = session.stamps_ns
    if stamps.size == 0:
        return np.zeros(0)
    return (stamps - stamps[0]).astype(np.float64) / 1e9


def frames_table(session: Session) -> pa.Table:
    n = session.n_frames
    info = session.info
    positions = session.joint_positions.reshape(n, -1)
    columns: dict[str, object] = {
        "session_id": pa.array([info.session_id] * n, pa.string()),
        "subject": pa.array([info.subject] * n, pa.string()),
        "activity": pa.array([info.activity] * n, pa.string()),
        "frame": session.frames.astype(np.int64),
        "time_s": time_s(session),
        "tracked": session.tracked.astype(bool),
    }
    columns.update({name: positions[:, i] for i, name in enumerate(JOINT_POSITION_COLUMNS)})
    columns.update({name: session.joint_confidence[:, i] for i, name in enumerate(JOINT_CONFIDENCE_COLUMNS)})
    return pa.table(columns, schema=FRAMES_SCHEMA)


def object_frames_table(session: Session) -> pa.Table:
    """Rows ordered by frame, then by the session's object order."""
    n, k = session.n_frames, session.n_objects
    info = session.info
    rows = n * k
    flags = session.object_flags.reshape(rows).astype(np.uint8)
    boxes = session.object_boxes.reshape(rows, 4)
    centroids = session.object_centroids.reshape(rows, 3)
    extents = session.object_extents.reshape(rows, 3)
    columns: dict[str, object] = {
        "session_id": pa.array([info.session_id] * rows, pa.string()),
        "subject": pa.array([info.subject] * rows, pa.string()),
        "frame": np.repeat(session.frames.astype(np.int64), k),
        "time_s": np.repeat(time_s(session), k),
        "object_id": np.tile(np.asarray(info.object_ids, dtype=np.int32), n),
        "object_type": pa.array(list(info.object_types) * n, pa.string()),
    }
    columns.update({f"box_{c}": boxes[:, i] for i, c in enumerate(("x1", "y1", "x2", "y2"))})
    columns.update({f"centroid_{a}": centroids[:, i] for i, a in enumerate("xyz")})
    columns.update({f"extent_{a}": extents[:, i] for i, a in enumerate("xyz")})
    columns.update(
        {
            "flags": flags,
            "box_valid": (flags & FLAG_BOX_VALID) != 0,
            "centroid_known": (flags & FLAG_CENTROID) != 0,
            "extent_known": (flags & FLAG_EXTENT) != 0,
            "lost": (flags & FLAG_LOST) != 0,
        }
    )
    return pa.table(columns, schema=OBJECT_FRAMES_SCHEMA)


def session_row(session: Session) -> pa.Table:
    info = session.info
    t = time_s(session)
    row = {
        "session_id": [info.session_id],
        "subject": [info.subject],
        "activity": [info.activity],
        "n_frames": [session.n_frames],
        "n_objects": [session.n_objects],
        "object_ids": [list(info.object_ids)],
        "object_types": [list(info.object_types)],
        "duration_s": [float(t[-1]) if t.size else 0.0],
        "rate_hz": [info.rate_hz],
        "source": [info.source],
        "source_digest": [info.source_digest],
        "simulated": [info.simulated],
        "has_depth": [info.has_depth],
        "has_ground_truth": [session.ground_truth is not None],
        "recovered": [info.recovered],
        "dropped_messages": [info.dropped_messages],
        "lost_seconds": [info.lost_seconds],
    }
    return pa.table(row, schema=SESSIONS_SCHEMA)


def write_partition_file(table: pa.Table, path: Path) -> None:
    """Write one file of a hive-partitioned dataset: the partition column lives in the path."""
    import pyarrow.parquet as pq

    if PARTITION_COLUMN in table.column_names:
        table = table.drop_columns([PARTITION_COLUMN])
    path.parent.mkdir(parents=True, exist_ok=True)
    pq.write_table(table, path, compression="zstd")
