"""A smooth synthetic session at any rate, for the resampling and robot workspace tests."""

from __future__ import annotations

import numpy as np

from schemas.messages import FLAG_CENTROID
from schemas.vocab import JOINT_INDEX, N_JOINTS, N_ORIENTED_JOINTS
from stages.session import Labeling, SegmentLabel, Session, SessionInfo, empty_object_arrays

START_NS = 1_700_000_000_000_000_000
HAND = JOINT_INDEX["RIGHT_HAND"]


def session_at(rate_hz: float, duration_s: float = 6.0, cut_s: tuple[float, ...] = (1.0, 2.5, 4.0)) -> Session:
    """A person whose right hand moves smoothly (a function of time, so any rate sees the same
    motion); one object riding in the hand; ground-truth segments cut at `cut_s` seconds."""
    n = int(round(duration_s * rate_hz)) + 1
    t = np.arange(n) / rate_hz
    joints = np.broadcast_to(np.linspace([2.0, -0.3, 0.1], [2.2, 0.3, 1.6], N_JOINTS), (n, N_JOINTS, 3)).copy()
    joints[:, HAND] += np.stack([0.2 * np.sin(t), 0.3 * np.sin(0.7 * t), 0.1 * t], axis=1)
    objects = empty_object_arrays(n, 1)
    objects["object_centroids"][:, 0] = joints[:, HAND] + [0.1, 0.0, 0.0]
    objects["object_flags"][:] = FLAG_CENTROID
    frames = np.arange(1, n + 1, dtype=np.int64)
    bounds = [1, *(int(np.searchsorted(t, c)) + 1 for c in cut_s), n + 1]
    segments = tuple(
        SegmentLabel(a, b - 1, "reaching" if i % 2 else "moving", ("movable",))
        for i, (a, b) in enumerate(zip(bounds, bounds[1:]))
    )
    info = SessionInfo("s", "robot", "arranging_objects", (1,), ("box",), "rosbag", "0" * 64, rate_hz, simulated=True)
    return Session(
        info=info,
        frames=frames,
        stamps_ns=START_NS + np.rint(t * 1e9).astype(np.int64),
        tracked=np.ones(n, dtype=bool),
        joint_positions=joints,
        joint_confidence=np.ones((n, N_JOINTS)),
        joint_orientations=np.zeros((n, N_ORIENTED_JOINTS, 9)),
        orientation_confidence=np.ones((n, N_ORIENTED_JOINTS)),
        ground_truth=Labeling("ground_truth", "ground_truth", "arranging_objects", (1,), segments),
        **objects,
    )
