"""The canonical messages as ROS 2 types in a rosbags typestore, serialized as CDR.

A session MCAP is a valid ROS 2 recording: its schemas are `ros2msg` text generated from the
`.msg` files beside this module, so rosbags, Foxglove and Rerun can decode it. Standard types
(std_msgs, tf2_msgs, visualization_msgs) come from rosbags' bundled ROS 2 Humble store.
"""

from __future__ import annotations

from functools import cache, lru_cache
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from rosbags.typesys.store import Typestore

PACKAGE = "atcrf_msgs"
MSG_DIR = Path(__file__).with_name("msg")

SESSION_INFO = f"{PACKAGE}/msg/SessionInfo"
SKELETON = f"{PACKAGE}/msg/Skeleton"
OBJECTS = f"{PACKAGE}/msg/Objects"
SEGMENT = f"{PACKAGE}/msg/Segment"
SEGMENT_LABELS = f"{PACKAGE}/msg/SegmentLabels"
ANTICIPATION = f"{PACKAGE}/msg/Anticipation"
ANTICIPATION_HYPOTHESIS = f"{PACKAGE}/msg/AnticipationHypothesis"
ANTICIPATED_RUN = f"{PACKAGE}/msg/AnticipatedRun"
INSTRUCTION = f"{PACKAGE}/msg/Instruction"
DECISION = f"{PACKAGE}/msg/Decision"

# Topic names of a canonical session MCAP, one meaning per topic.
TOPIC_SESSION = "/session"
TOPIC_SKELETON = "/skeleton"
TOPIC_OBJECTS = "/objects"
TOPIC_GROUND_TRUTH = "/labels/ground_truth"
TOPIC_DETECTED = "/labels/detected"
TOPIC_ANTICIPATION = "/anticipation"
TOPIC_INSTRUCTIONS = "/instructions"  # robot logs only (schemas/msg/Instruction.msg)
TOPIC_DECISIONS = "/decisions"  # annotated robot logs only (schemas/msg/Decision.msg)
FRAME_ID = "kinect"

# Object flag bits (Objects.msg).
FLAG_BOX_VALID = 1
FLAG_CENTROID = 2
FLAG_LOST = 4
FLAG_EXTENT = 8


def _msg_files() -> dict[str, str]:
    return {f"{PACKAGE}/msg/{p.stem}": p.read_text() for p in sorted(MSG_DIR.glob("*.msg"))}


@lru_cache(maxsize=1)
def typestore() -> Typestore:
    """ROS 2 Humble types plus the atcrf_msgs package."""
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    store = get_typestore(Stores.ROS2_HUMBLE)
    types: dict[str, Any] = {}
    for name, text in _msg_files().items():
        types.update(get_types_from_msg(text, name))
    store.register(types)
    return store


def msg_class(typename: str) -> Any:
    return typestore().types[typename]


@cache
def schema_text(typename: str) -> str:
    """The ros2msg schema text (with its dependencies) that MCAP stores for `typename`."""
    text, _ = typestore().generate_msgdef(typename, ros_version=2)
    return text


def serialize(message: Any, typename: str) -> bytes:
    return bytes(typestore().serialize_cdr(message, typename))


def deserialize(data: bytes | memoryview, typename: str) -> Any:
    return typestore().deserialize_cdr(data, typename)


def time(stamp_ns: int) -> Any:
    """builtin_interfaces/Time of a stamp in nanoseconds."""
    return msg_class("builtin_interfaces/msg/Time")(
        sec=int(stamp_ns // 1_000_000_000), nanosec=int(stamp_ns % 1_000_000_000)
    )


def nanoseconds(t: Any) -> int:
    """The stamp in nanoseconds of a builtin_interfaces/Time."""
    return int(t.sec) * 1_000_000_000 + int(t.nanosec)


def header(stamp_ns: int, frame_id: str = FRAME_ID) -> Any:
    return msg_class("std_msgs/msg/Header")(stamp=time(stamp_ns), frame_id=frame_id)
