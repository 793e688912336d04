"""Small synthetic sessions with closed-form feature values, for the features tests."""

from __future__ import annotations

import numpy as np

from schemas.vocab import JOINT_INDEX, N_JOINTS, N_ORIENTED_JOINTS
from stages.session import Labeling, SegmentLabel, Session, SessionInfo, empty_object_arrays

HAND_VELOCITY = np.array([0.01, -0.02, 0.005])  # metres per frame, right hand
HEAD = np.array([2.0, 0.0, 1.6])


def synthetic_session(
    n_frames: int = 40,
    object_positions: tuple[tuple[float, float, float], ...] = ((2.0, 0.5, 0.8), (2.5, -0.5, 0.9)),
    segments: tuple[tuple[int, int], ...] = ((1, 10), (11, 25), (26, 40)),
    session_id: str = "synthetic",
    subject: str = "1",
    seed: int | None = None,
) -> Session:
    """A still person whose right hand moves at HAND_VELOCITY; objects at fixed positions except
    the first, which rides 0.1 m in front of the right hand. With `seed`, every position gets
    small deterministic noise (for binning and determinism tests)."""
    n, k = n_frames, len(object_positions)
    t = np.arange(n, dtype=np.float64)
    offsets = {
        "HEAD": (0, 0, 0),
        "NECK": (0, 0, -0.2),
        "TORSO": (0, 0, -0.5),
        "LEFT_SHOULDER": (0, 0.2, -0.25),
        "RIGHT_SHOULDER": (0, -0.2, -0.25),
        "LEFT_ELBOW": (0, 0.25, -0.5),
        "RIGHT_ELBOW": (0, -0.25, -0.5),
        "LEFT_HIP": (0, 0.1, -0.9),
        "RIGHT_HIP": (0, -0.1, -0.9),
        "LEFT_KNEE": (0, 0.1, -1.2),
        "RIGHT_KNEE": (0, -0.1, -1.2),
        "LEFT_HAND": (-0.1, 0.3, -0.7),
        "RIGHT_HAND": (-0.2, -0.3, -0.6),
        "LEFT_FOOT": (0, 0.1, -1.55),
        "RIGHT_FOOT": (0, -0.1, -1.55),
    }
    joints = np.zeros((n, N_JOINTS, 3))
    for name, offset in offsets.items():
        joints[:, JOINT_INDEX[name]] = HEAD + np.asarray(offset)
    joints[:, JOINT_INDEX["RIGHT_HAND"]] += t[:, None] * HAND_VELOCITY
    objects = empty_object_arrays(n, k)
    centroids = np.broadcast_to(np.asarray(object_positions, dtype=np.float64), (n, k, 3)).copy()
    if k:
        centroids[:, 0] = joints[:, JOINT_INDEX["RIGHT_HAND"]] + np.array([0.1, 0.0, 0.0])
    if seed is not None:
        rng = np.random.default_rng(seed)
        joints += rng.normal(0.0, 0.01, joints.shape)
        centroids += rng.normal(0.0, 0.01, centroids.shape)
    objects["object_centroids"] = centroids
    objects["object_boxes"][:] = np.array([100.0, 120.0, 180.0, 200.0]) + np.arange(k)[None, :, None]
    objects["object_transforms"][:] = np.array([1.0, 0.0, 0.0, 1.0, 2.0, -1.0])
    object_ids = tuple(range(1, k + 1))
    types = tuple(["cup", "bowl", "box", "plate", "book"][:k])
    info = SessionInfo(
        session_id,
        subject,
        "having_meal",
        object_ids,
        types,
        "simulated",
        "0" * 64,
        14.0,
        simulated=True,
        has_depth=True,
    )
    labels = tuple(SegmentLabel(a, b, "reaching", ("stationary",) * k) for a, b in segments)
    return Session(
        info=info,
        frames=np.arange(1, n + 1, dtype=np.int64),
        stamps_ns=(t * 1e9 / 14.0).astype(np.int64),
        tracked=np.ones(n, dtype=bool),
        joint_positions=joints,
        joint_confidence=np.ones((n, N_JOINTS)),
        joint_orientations=np.full((n, N_ORIENTED_JOINTS, 9), np.nan),
        orientation_confidence=np.zeros((n, N_ORIENTED_JOINTS)),
        ground_truth=Labeling("ground_truth", "ground_truth", "having_meal", object_ids, labels),
        **objects,
    )
