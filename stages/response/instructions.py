"""The instructions of a robot log (`/instructions`, schemas/msg/Instruction.msg), and where they
fall in its session.

Read from the log itself: the conversion to a session MCAP does not carry the topic over. An
instruction falls at the last session position stamped at or before it (the converter keeps the
log's stamps): the robot has seen that frame and nothing later.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from stages.errors import InputError
from stages.ingest.robot_bag_writer import INSTRUCTION_TYPE, INSTRUCTIONS_TOPIC, Instruction
from stages.ingest.rosbag import bag_files, message_count
from stages.session import Session

KINDS = ("pour", "door")


def read_instructions(path: Path) -> tuple[Instruction, ...]:
    """Every instruction of the log at `path` in stamp order (none when it has no such topic);
    InputError for an instruction of an unknown kind or an unreadable message."""
    from rosbags.highlevel import AnyReader

    from stages.ingest import ros_types

    path = Path(path)
    bag_files(path)
    message_count(path)  # refuses what does not open as a bag, with the reader's message
    reader = AnyReader([path], default_typestore=ros_types.ros2_typestore())
    reader.open()
    out = []
    try:
        connections = [c for c in reader.connections if c.topic == INSTRUCTIONS_TOPIC]
        wrong = [c.msgtype for c in connections if not c.msgtype.endswith("/Instruction")]
        if wrong:
            raise InputError(path, INSTRUCTIONS_TOPIC, f"messages of type {wrong[0]}", INSTRUCTION_TYPE)
        if not connections:  # (rosbags reads every topic when given no connection)
            return ()
        for index, (conn, _, raw) in enumerate(reader.messages(connections=connections)):
            try:
                msg: Any = reader.deserialize(raw, conn.msgtype)
            except Exception as exc:  # a message that does not match its definition
                raise InputError(path, f"{INSTRUCTIONS_TOPIC} message {index}", f"cannot decode: {exc}") from None
            if msg.kind not in KINDS:
                raise InputError(
                    path, f"{INSTRUCTIONS_TOPIC} message {index}", f"unknown kind {msg.kind!r}", " or ".join(KINDS)
                )
            stamp = int(msg.header.stamp.sec) * 1_000_000_000 + int(msg.header.stamp.nanosec)
            out.append(Instruction(stamp, str(msg.kind), int(msg.object_id)))
    finally:
        reader.close()
    return tuple(sorted(out, key=lambda i: (i.stamp_ns, i.kind)))


def instruction_position(session: Session, stamp_ns: int) -> int:
    """The last position of `session` stamped at or before `stamp_ns`; -1 before its first frame."""
    return int(np.searchsorted(session.stamps_ns, stamp_ns, side="right")) - 1
