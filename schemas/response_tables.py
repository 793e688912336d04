"""Arrow schema of the respond step's decisions (stages.response): one row per instruction and policy."""

from __future__ import annotations

import pyarrow as pa

DECISIONS_SCHEMA = pa.schema(
    [
        ("session_id", pa.string()),
        ("subject", pa.string()),
        ("fold", pa.string()),
        ("instruction_stamp_ns", pa.int64()),  # the robot clock's stamp of the instruction
        ("kind", pa.string()),  # pour | door
        ("policy", pa.string()),  # the anticipation method it used, or always_pour
        ("decision", pa.string()),  # pour | wait | open | keep_closed
        ("object_id", pa.int64()),
        ("observed_until_frame", pa.int64()),  # 0-based position at 14 Hz of the last frame seen
        ("window_s", pa.float64()),
        ("anticipations", pa.list_(pa.string())),  # the top-3 it rested on, best first
        ("truth", pa.bool_()),  # used (pour) / reached (door) within the window, by the ground truth
        ("first_use_frame", pa.int64()),  # -1 when not used
        ("lead_s", pa.float64()),  # seconds from a correct wait/open to the use; NaN otherwise
        ("correct", pa.bool_()),
    ]
)
