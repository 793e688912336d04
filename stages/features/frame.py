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

Hands are named by role, not by side (`left_active`, `mirror_frames`): a segment whose active
hand is the left is described by the mirror image of the scene, so that a left-handed performance
gives the features of the right-handed one it mirrors, and the columns name the active hand (the
one acting or holding) and the other hand (stages.features.segment applies it per segment).
Mirroring rather than relabelling the hands alone: relabelling would swap the hands' columns but
leave every lateral coordinate (a hand's offset from the head, an object's centroid, box and
image shift, an object pair's dy) with the side's sign, so a left-handed subject would still
look unlike the training subjects in those columns; the mirror changes all of them at once, by
one rule, and it is exactly invertible, which makes "a session and its mirror image give equal
features" a testable identity. The mirror is the reflection y -> -y of the canonical frame (the
camera's vertical plane through its optical axis), with left and right joints swapped, and
u -> 2 CX - u in the image (boxes; the image shift t5 and the shear t2, t3 of the transforms
change sign). For a person facing the camera, as in CAD-120 and the simulator, that plane is
close to the body's sagittal plane; unlike a plane fitted to the shoulders it needs no
estimate, is the same for every frame, keeps the image quantities exactly mirrorable and the
torso lean's "farther from the sensor" test unchanged. Body-relative features (offsets from the
head or torso, distances) equal those of a mirror across the body's own plane up to the
person's few degrees of turn away from the camera.

The active hand is decided online, per frame t, from frames 0..t only: the hand whose path
relative to the torso is longer over frames 0..t (ties: the right). A segment takes the decision
at its last frame, so it depends on the segment's own frames and earlier ones, never on later
ones, and a prefix of a session gets the decision the whole session has at the same frames. The
running decision rather than one from the segment's frames alone: in a still segment (a rest,
a hold) the hands' motion is noise, and a per-segment choice would then flip the scene at random;
the running one settles on the subject's habitual hand within the first movements and still
follows a subject who changes hands for good.

Missing values (NaN) are filled per object (per joint) by carrying the last known value forward,
and the first known value backward over a leading gap; the `*_imputed` masks record which frames
were filled, and the feature tables report the share per segment. An object with no known
centroid in any frame, or a skeleton never tracked, raises MissingInputError naming what to supply.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from schemas.feature_tables import FEATURE_JOINTS
from schemas.vocab import JOINT_INDEX
from stages.errors import MissingInputError
from stages.geometry import CX
from stages.session import Session

_HEAD = JOINT_INDEX["HEAD"]
_TORSO = JOINT_INDEX["TORSO"]
_HIPS = [JOINT_INDEX["LEFT_HIP"], JOINT_INDEX["RIGHT_HIP"]]
_HANDS = [JOINT_INDEX["RIGHT_HAND"], JOINT_INDEX["LEFT_HAND"]]
_POSE_LIMBS = [JOINT_INDEX[j] for j in ("RIGHT_HAND", "LEFT_HAND", "RIGHT_FOOT", "LEFT_FOOT")]
_FEATURE_JOINTS = [JOINT_INDEX[j] for j in FEATURE_JOINTS]


def _side_swap(names: tuple[str, ...]) -> np.ndarray:
    """The permutation taking each joint of `names` to its counterpart on the other side."""
    other = {"LEFT_": "RIGHT_", "RIGHT_": "LEFT_"}
    swapped = [next((other[p] + n[len(p) :] for p in other if n.startswith(p)), n) for n in names]
    return np.array([names.index(n) for n in swapped])


_FEATURE_JOINT_SWAP = _side_swap(FEATURE_JOINTS)
_PAIR_SWAP = np.array([1, 0, 3, 2])  # limbs_rel_torso: (right, left) hand, then (right, left) foot
_MIRROR_AXES = np.array([1.0, -1.0, 1.0])  # canonical y -> -y
_MIRROR_TRANSFORM = np.array([1.0, -1.0, -1.0, 1.0, -1.0, 1.0])  # t2, t3 (shear) and t5 (shift in u)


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
    limbs_rel_torso: np.ndarray  # (N, 4, 3) m: right hand, left hand, right foot, left foot
    torso_lean: np.ndarray  # (N,) degrees
    hand_height_rel_head: np.ndarray  # (N, 2) m: right, left
    skeleton_imputed: np.ndarray  # (N,) bool: some joint was filled
    left_active: np.ndarray  # (N,) bool: the active hand at frame t is the left (`left_active`)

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


def left_active(limbs_rel_torso: np.ndarray) -> np.ndarray:
    """(N,) bool: over frames 0..t, the left hand's path relative to the torso is longer than the
    right's (module docstring). `limbs_rel_torso` (N, >= 2, 3): right hand, left hand first."""
    hands = limbs_rel_torso[:, :2]
    steps = np.zeros(hands.shape[:2])
    steps[1:] = np.linalg.norm(np.diff(hands, axis=0), axis=-1)
    path = np.cumsum(steps, axis=0)
    return path[:, 1] > path[:, 0]


def mirror_frames(q: FrameQuantities) -> FrameQuantities:
    """The mirror image of the scene (module docstring): canonical y negated, left and right
    joints swapped, boxes and transforms mirrored in the image; the active-hand decision is
    kept (it belongs to the observed scene, not to its image). Mirroring twice is the identity."""
    boxes = np.stack([2 * CX - q.boxes[..., 2], q.boxes[..., 1], 2 * CX - q.boxes[..., 0], q.boxes[..., 3]], axis=-1)
    return replace(
        q,
        centroids=q.centroids * _MIRROR_AXES,
        boxes=boxes,
        transforms=q.transforms * _MIRROR_TRANSFORM,
        joints=q.joints[:, _FEATURE_JOINT_SWAP] * _MIRROR_AXES,
        joints_rel_head=q.joints_rel_head[:, _FEATURE_JOINT_SWAP] * _MIRROR_AXES,
        limbs_rel_torso=q.limbs_rel_torso[:, _PAIR_SWAP] * _MIRROR_AXES,
        hand_height_rel_head=q.hand_height_rel_head[:, ::-1],
    )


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
    limbs_rel_torso = joints_all[:, _POSE_LIMBS] - torso[:, None]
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
        limbs_rel_torso=limbs_rel_torso,
        torso_lean=torso_lean_degrees(head, joints_all[:, _HIPS].mean(axis=1)),
        hand_height_rel_head=joints_all[:, _HANDS, 2] - head[:, None, 2],
        skeleton_imputed=~joint_known.all(axis=1),
        left_active=left_active(limbs_rel_torso),
    )
