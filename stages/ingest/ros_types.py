"""Typestores for reading and writing robot logs: the bundled ROS stores plus the types they lack.

rosbags' ROS1 Noetic store has neither tf nor tf2_msgs, and no bundled store has vision_msgs, so
their definitions are registered here from text. ROS1 bags and ROS 2 MCAP files carry their own
definitions (the reader uses those); these stores are the fallback for storage that does not
(ROS 2 sqlite3) and the source of definitions for the bag writer.

vision_msgs differs between distributions; the layouts below are the ones released for ROS1 Noetic
(class as `int64 id`, tracking id as `string tracking_id`) and for ROS 2 Humble (class as
`string hypothesis.class_id`, tracking id as `string id`).
"""

from __future__ import annotations

from functools import lru_cache
from typing import TYPE_CHECKING

from schemas import messages as atcrf_messages

if TYPE_CHECKING:
    from rosbags.typesys.store import Typestore

TF_TYPES_TEXT: dict[str, str] = {
    "tf/msg/tfMessage": "geometry_msgs/TransformStamped[] transforms\n",
    "tf2_msgs/msg/TFMessage": "geometry_msgs/TransformStamped[] transforms\n",
}

VISION_MSGS_ROS1: dict[str, str] = {
    "vision_msgs/msg/BoundingBox3D": "geometry_msgs/Pose center\ngeometry_msgs/Vector3 size\n",
    "vision_msgs/msg/ObjectHypothesisWithPose": "int64 id\nfloat64 score\ngeometry_msgs/PoseWithCovariance pose\n",
    "vision_msgs/msg/Detection3D": (
        "Header header\nObjectHypothesisWithPose[] results\nBoundingBox3D bbox\n"
        "sensor_msgs/PointCloud2 source_cloud\nbool is_tracking\nstring tracking_id\n"
    ),
    "vision_msgs/msg/Detection3DArray": "Header header\nDetection3D[] detections\n",
}

VISION_MSGS_ROS2: dict[str, str] = {
    "vision_msgs/msg/BoundingBox3D": "geometry_msgs/Pose center\ngeometry_msgs/Vector3 size\n",
    "vision_msgs/msg/ObjectHypothesis": "string class_id\nfloat64 score\n",
    "vision_msgs/msg/ObjectHypothesisWithPose": "ObjectHypothesis hypothesis\ngeometry_msgs/PoseWithCovariance pose\n",
    "vision_msgs/msg/Detection3D": (
        "std_msgs/Header header\nObjectHypothesisWithPose[] results\nBoundingBox3D bbox\nstring id\n"
    ),
    "vision_msgs/msg/Detection3DArray": "std_msgs/Header header\nDetection3D[] detections\n",
}

TF_MESSAGE = "tf2_msgs/msg/TFMessage"
TF_MESSAGE_ROS1 = "tf/msg/tfMessage"
DETECTION3D_ARRAY = "vision_msgs/msg/Detection3DArray"
CAMERA_INFO = "sensor_msgs/msg/CameraInfo"


def _register_missing(store: Typestore, texts: dict[str, str]) -> None:
    from rosbags.typesys import get_types_from_msg

    types: dict = {}
    for name, text in texts.items():
        if name not in store.types:
            types.update(get_types_from_msg(text, name))
    store.register(types)


@lru_cache(maxsize=1)
def ros1_typestore() -> Typestore:
    """ROS1 Noetic types plus tf, tf2_msgs, vision_msgs (Noetic layout) and atcrf_msgs."""
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS1_NOETIC)
    _register_missing(store, TF_TYPES_TEXT)
    _register_missing(store, VISION_MSGS_ROS1)
    _register_missing(store, atcrf_messages._msg_files())
    return store


@lru_cache(maxsize=1)
def ros2_typestore() -> Typestore:
    """ROS 2 Humble types (with atcrf_msgs, see schemas.messages) plus vision_msgs (Humble layout)."""
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_HUMBLE)
    _register_missing(store, VISION_MSGS_ROS2)
    _register_missing(store, atcrf_messages._msg_files())
    return store
