"""Per-frame quantities of one session, from which every segment feature is taken.

Coordinates are the canonical frame of stages.geometry (metres, x forward, y left, z up): the
spec's world millimetres with their vertical z map to our z, so "height" and "vertical" mean z.
Units are metres rather than the original's mm; binning (stages.features.binning) is invariant to
the unit.

"Relative to the head" is the translation p_j - p_head in canonical axes, not the head-local frame
R_head^T (p_j - p_head) of FEATURES_SPEC 1.4: the orientation matrices are kept verbatim in
OpenNI axes with an unsettled row/column convention (CAD120.md) and robot logs may have none,
while the camera is static, so camera-aligned offsets from the head are well defined. Likewise
"rel torso" is p - p_torso.

Missing values (NaN) are filled per object (per joint) by carrying the last known value forward,
and the first known value backward over a leading gap; the `*_imputed` masks record which frames
were filled, and the feature tables report the share per segment. An object with no known
centroid in any frame, or a skeleton never tracked, raises MissingInputError naming what to supply.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from schemas.feature_tables import FEATURE_JOINTS
from schemas.vocab import JOINT_INDEX
from stages.errors import MissingInputError
from stages.session import Session

_HEAD = JOINT_INDEX["HEAD"]
_TORSO = JOINT_INDEX["TORSO"]
_HIPS = [JOINT_INDEX["LEFT_HIP"], JOINT_INDEX["RIGHT_HIP"]]
_HANDS = [JOINT_INDEX["LEFT_HAND"], JOINT_INDEX["RIGHT_HAND"]]
_POSE_LIMBS = [JOINT_INDEX[j] for j in ("LEFT_HAND", "RIGHT_HAND", "LEFT_FOOT", "RIGHT_FOOT")]
_FEATURE_JOINTS = [JOINT_INDEX[j] for j in FEATURE_JOINTS]


def fill_missing(values: np.ndarray, known: np.ndarray) -> np.ndarray:
    """Carry the last known entry forward along axis 0 (the first known one backward over a
    leading gap). `values` (N, ...) and `known` (N, ...) bool of the leading shape of `values`;
    an entry never known stays NaN."""
    n = values.shape[0]
    position = np.arange(n).reshape((n,) + (1,) * (known.ndim - 1))
    last = np.maximum.accumulate(np.where(known, position, -1), axis=0)
    first = np.argmax(known, axis=0)
    source = np.where(last >= 0, last, first[None])
    index = source.reshape(source.shape + (1,) * (values.ndim - known.ndim))
    filled = np.take_along_axis(values, np.broadcast_to(index, values.shape), axis=0)
    never = ~known.any(axis=0)
    if never.any():
        filled = filled.copy()
        filled[:, never] = np.nan
    return filled


@dataclass(frozen=True)
class FrameQuantities:
    """Shapes: N frames, K objects, J = len(FEATURE_JOINTS) joints."""

    session_id: str
    subject: str
    object_ids: tuple[int, ...]
    object_types: tuple[str, ...]
    frame_numbers: np.ndarray  # (N,) int64, 1-based source frame numbers
    centroids: np.ndarray  # (N, K, 3) m
    centroid_imputed: np.ndarray  # (N, K) bool
    boxes: np.ndarray  # (N, K, 4) px; NaN where the session never had a box
    transforms: np.ndarray  # (N, K, 6) verbatim
    joints: np.ndarray  # (N, J, 3) m, canonical
    joints_rel_head: np.ndarray  # (N, J, 3) m
    limbs_rel_torso: np.ndarray  # (N, 4, 3) m: left hand, right hand, left foot, right foot
    torso_lean: np.ndarray  # (N,) degrees
    hand_height_rel_head: np.ndarray  # (N, 2) m: left, right
    skeleton_imputed: np.ndarray  # (N,) bool: some joint was filled

    @property
    def n_frames(self) -> int:
        return int(self.frame_numbers.shape[0])

    @property
    def n_objects(self) -> int:
        return len(self.object_ids)


def torso_lean_degrees(head: np.ndarray, hip_centre: np.ndarray) -> np.ndarray:
    """Angle between hip-centre -> head and the vertical (FEATURES_SPEC 3.2.1), negative when the
    head is horizontally farther from the sensor than the hip centre. (N, 3) -> (N,)."""
    up = head - hip_centre
    angle = np.degrees(np.arctan2(np.linalg.norm(up[:, :2], axis=1), up[:, 2]))
    farther = np.linalg.norm(head[:, :2], axis=1) > np.linalg.norm(hip_centre[:, :2], axis=1)
    return np.where(farther, -angle, angle)


def frame_quantities(session: Session) -> FrameQuantities:
    """The per-frame quantities of `session` (see module docstring); vectorised over frames."""
    session.validate()
    info = session.info
    sid = info.session_id
    if session.n_frames == 0:
        raise MissingInputError(f"session {sid}: no frames")

    centroid_known = np.isfinite(session.object_centroids).all(axis=2)
    if session.n_objects and not centroid_known.any():
        raise MissingInputError(
            f"session {sid}: no object has a 3D centroid in any frame (features need them; "
            "convert with depth images, or from a source that records object positions)"
        )
    never = ~centroid_known.any(axis=0)
    if never.any():
        ids = [info.object_ids[i] for i in np.flatnonzero(never)]
        raise MissingInputError(
            f"session {sid}: objects {ids} have no 3D centroid in any frame (convert with depth images "
            "covering them, or drop them from the session)"
        )

    joint_known = np.isfinite(session.joint_positions).all(axis=2)
    if not joint_known.any(axis=0)[[_HEAD, _TORSO, *_HIPS, *_POSE_LIMBS, *_FEATURE_JOINTS]].all():
        raise MissingInputError(
            f"session {sid}: the skeleton has joints never tracked in any frame (supply skeleton data)"
        )
    joints_all = fill_missing(session.joint_positions, joint_known)

    box_known = np.isfinite(session.object_boxes).all(axis=2)
    transform_known = np.isfinite(session.object_transforms).all(axis=2)

    head = joints_all[:, _HEAD]
    torso = joints_all[:, _TORSO]
    joints = joints_all[:, _FEATURE_JOINTS]
    return FrameQuantities(
        session_id=sid,
        subject=info.subject,
        object_ids=tuple(int(i) for i in info.object_ids),
        object_types=tuple(info.object_types),
        frame_numbers=np.asarray(session.frames, dtype=np.int64),
        centroids=fill_missing(session.object_centroids, centroid_known),
        centroid_imputed=~centroid_known,
        boxes=fill_missing(session.object_boxes, box_known),
        transforms=fill_missing(session.object_transforms, transform_known),
        joints=joints,
        joints_rel_head=joints - head[:, None],
        limbs_rel_torso=joints_all[:, _POSE_LIMBS] - torso[:, None],
        torso_lean=torso_lean_degrees(head, joints_all[:, _HIPS].mean(axis=1)),
        hand_height_rel_head=joints_all[:, _HANDS, 2] - head[:, None, 2],
        skeleton_imputed=~joint_known.all(axis=1),
    )
