"""openni_tracker's skeleton on /tf: frame names, the frame convention, quaternions.

openni_tracker publishes one transform per joint and tracked user, parent `openni_depth_frame`
(ROS1) or `camera_depth_frame` (ROS 2 ports), child `<joint>_<user>` (e.g. `left_hand_1`), at the
sensor rate (about 30 Hz), each stamped with its own `now()`. Its translations are the OpenNI
millimetres rotated into x = depth, y = left, z = up, in metres (x = Z/1000, y = -X/1000,
z = Y/1000): exactly atcrf's canonical frame (schemas/msg/SessionInfo.msg), so positions copy over
unchanged. Joint names follow OpenNI's `left`/`right` as CAD-120 does, so `left_hand` is LEFT_HAND.

Orientations: the tf rotation of a joint frame relative to the parent frame, as the 3x3 matrix R
of its unit quaternion (x, y, z, w), R mapping child-frame coordinates into the parent (canonical)
frame, stored row by row. CAD-120's matrices are kept verbatim in OpenNI axes; these are in
canonical axes, and SessionInfo.notes says so. OpenNI's axes are mirrored against the canonical
ones (the position map above has determinant -1), so openni_tracker publishes an OpenNI joint
matrix R_o as the rotation M R_o F, with M the position map and F = diag(-1, 1, 1) the mirror of
x (it negates the quaternion's y and z, then rotates by its fixed change of frame);
`openni_rotation_to_tf` does the same.
"""

from __future__ import annotations

import numpy as np

from schemas.vocab import JOINT_INDEX

# openni_tracker's frame names, in the order it publishes them, and their CAD-120 joints.
OPENNI_JOINTS: dict[str, str] = {
    "head": "HEAD",
    "neck": "NECK",
    "torso": "TORSO",
    "left_shoulder": "LEFT_SHOULDER",
    "left_elbow": "LEFT_ELBOW",
    "left_hand": "LEFT_HAND",
    "right_shoulder": "RIGHT_SHOULDER",
    "right_elbow": "RIGHT_ELBOW",
    "right_hand": "RIGHT_HAND",
    "left_hip": "LEFT_HIP",
    "left_knee": "LEFT_KNEE",
    "left_foot": "LEFT_FOOT",
    "right_hip": "RIGHT_HIP",
    "right_knee": "RIGHT_KNEE",
    "right_foot": "RIGHT_FOOT",
}
PUBLISH_ORDER: tuple[int, ...] = tuple(JOINT_INDEX[j] for j in OPENNI_JOINTS.values())
ROS1_PARENT_FRAME = "openni_depth_frame"
ROS2_PARENT_FRAME = "camera_depth_frame"
JOINT_FRAME_PATTERN = r"^(?P<joint>[a-z_]+)_(?P<user>\d+)$"
OPENNI_TO_CANONICAL = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])  # per metre, after /1000
MIRROR_X = np.diag([-1.0, 1.0, 1.0])


def joint_frame_name(openni_joint: str, user: int) -> str:
    return f"{openni_joint}_{user}"


def openni_rotation_to_tf(r: np.ndarray) -> np.ndarray:
    """(..., 3, 3) OpenNI joint matrices (columns = the joint's axes) -> the rotations on /tf."""
    return OPENNI_TO_CANONICAL @ np.asarray(r, dtype=np.float64) @ MIRROR_X


def quaternion_to_matrix(q: np.ndarray) -> np.ndarray:
    """(..., 4) quaternions x, y, z, w (normalised here) -> (..., 3, 3) rotation matrices."""
    q = np.asarray(q, dtype=np.float64)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    x, y, z, w = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    rows = [
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ]
    return np.stack([np.stack(r, axis=-1) for r in rows], axis=-2)


def matrix_to_quaternion(r: np.ndarray) -> np.ndarray:
    """(..., 3, 3) rotation matrices -> (..., 4) unit quaternions x, y, z, w with w >= 0.

    Shepperd's method: take the largest of 4w^2, 4x^2, 4y^2, 4z^2 as the pivot for accuracy.
    """
    r = np.asarray(r, dtype=np.float64)
    m00, m11, m22 = r[..., 0, 0], r[..., 1, 1], r[..., 2, 2]
    candidates = np.stack([1 + m00 - m11 - m22, 1 - m00 + m11 - m22, 1 - m00 - m11 + m22, 1 + m00 + m11 + m22], axis=-1)
    pivot = np.argmax(candidates, axis=-1)
    s = np.sqrt(np.maximum(np.take_along_axis(candidates, pivot[..., None], axis=-1)[..., 0], 1e-300)) * 2
    d21, d12 = r[..., 2, 1], r[..., 1, 2]
    d02, d20 = r[..., 0, 2], r[..., 2, 0]
    d10, d01 = r[..., 1, 0], r[..., 0, 1]
    by_pivot = np.stack(
        [
            np.stack([s / 4, (d01 + d10) / s, (d02 + d20) / s, (d21 - d12) / s], axis=-1),
            np.stack([(d01 + d10) / s, s / 4, (d12 + d21) / s, (d02 - d20) / s], axis=-1),
            np.stack([(d02 + d20) / s, (d12 + d21) / s, s / 4, (d10 - d01) / s], axis=-1),
            np.stack([(d21 - d12) / s, (d02 - d20) / s, (d10 - d01) / s, s / 4], axis=-1),
        ],
        axis=-2,
    )
    q = np.take_along_axis(by_pivot, pivot[..., None, None], axis=-2)[..., 0, :]
    q = np.where(q[..., 3:4] < 0, -q, q)
    return q / np.linalg.norm(q, axis=-1, keepdims=True)
