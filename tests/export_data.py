"""Synthetic sessions for the export tests and bench/export.py: a person standing in front of the
camera moving a hand, objects that follow the hand or rest, ground truth and a detected labeling.

Not a simulator (that is stages/ingest/simulate): just enough structure to exercise every layer,
including untracked frames, objects without a centroid and frames no segment covers.
"""

from __future__ import annotations

import numpy as np

from schemas import messages as m
from schemas.vocab import SUB_ACTIVITIES, TYPE_AFFORDANCES
from stages.geometry import canonical_to_openni_mm, openni_mm_to_pixel
from stages.session import Labeling, SegmentLabel, Session, SessionInfo

# A standing pose in canonical metres (x forward from the camera, y left, z up), CAD-120 joint order.
POSE = np.array(
    [
        [0.0, 0.0, 0.75],
        [0.0, 0.0, 0.5],
        [0.0, 0.0, 0.25],
        [0.0, 0.2, 0.5],
        [0.0, 0.3, 0.25],
        [0.0, -0.2, 0.5],
        [0.0, -0.3, 0.25],
        [0.0, 0.1, 0.0],
        [0.0, 0.1, -0.45],
        [0.0, -0.1, 0.0],
        [0.0, -0.1, -0.45],
        [0.0, 0.3, 0.0],
        [0.0, -0.3, 0.0],
        [0.0, 0.1, -0.9],
        [0.0, -0.1, -0.9],
    ]
) + [2.5, 0.0, 0.2]
TYPES = ("bowl", "box", "milk", "cup", "plate")


def segments(
    n: int, k: int, types: tuple[str, ...], rng: np.random.Generator, first: int = 1
) -> tuple[SegmentLabel, ...]:
    out = []
    start = first
    while start <= n:
        end = min(n, start + int(rng.integers(20, 90)))
        affordances = tuple(sorted(TYPE_AFFORDANCES[t])[int(rng.integers(len(TYPE_AFFORDANCES[t])))] for t in types[:k])
        out.append(SegmentLabel(start, end, SUB_ACTIVITIES[int(rng.integers(len(SUB_ACTIVITIES)))], affordances))
        start = end + 1
    return tuple(out)


def synthetic_session(n: int = 60, k: int = 2, seed: int = 0, session_id: str = "0510175411") -> Session:
    rng = np.random.default_rng(seed)
    types = TYPES[:k]
    t = np.arange(n) / 14.0
    pos = np.broadcast_to(POSE, (n, 15, 3)).copy() + rng.normal(scale=0.01, size=(n, 15, 3))
    pos[:, 12] += np.stack(
        [-0.3 * np.abs(np.sin(t)), -0.1 * np.sin(0.7 * t), 0.3 * np.sin(t)], axis=1
    )  # right hand reaches
    tracked = np.ones(n, bool)
    tracked[n // 3 : n // 3 + 3] = False
    pos[~tracked] = np.nan
    rest = POSE[12] + np.stack([-0.5 * np.ones(k), 0.25 * np.arange(k) - 0.3, np.zeros(k)], axis=1)
    centroids = np.broadcast_to(rest, (n, k, 3)).copy()
    if k:
        near_hand = np.nan_to_num(pos[:, 12], nan=0.0) + [0.0, 0.0, -0.05]
        centroids[:, 0] = np.where(np.sin(t)[:, None] > 0.5, near_hand, rest[0])
    flags = np.full((n, k), m.FLAG_BOX_VALID | m.FLAG_CENTROID, np.uint8)
    flags[: min(n, 5), :] = m.FLAG_BOX_VALID  # no centroid yet in the first frames
    centroids[flags & m.FLAG_CENTROID == 0] = np.nan
    u, v = openni_mm_to_pixel(canonical_to_openni_mm(np.broadcast_to(rest, (n, k, 3))))
    boxes = np.stack([u - 30, v - 30, u + 30, v + 30], axis=-1)
    object_ids = tuple(range(1, k + 1))
    return Session(
        info=SessionInfo(session_id, "Subject1", "making_cereal", object_ids, types, "synthetic", "0" * 64, 14.0),
        frames=np.arange(1, n + 1),
        stamps_ns=(np.arange(n) * 1_000_000_000 // 14).astype(np.int64),
        tracked=tracked,
        joint_positions=pos,
        joint_confidence=np.ones((n, 15)),
        joint_orientations=np.full((n, 11, 9), np.nan),
        orientation_confidence=np.zeros((n, 11)),
        object_boxes=boxes,
        object_transforms=np.zeros((n, k, 6)),
        object_centroids=centroids,
        object_extents=np.full((n, k, 3), np.nan),
        object_flags=flags,
        ground_truth=Labeling(
            "ground_truth", "ground_truth", "making_cereal", object_ids, segments(n, k, types, rng, first=3)
        ),
    )


def detected(session: Session, method: str = "full", segmentation: str = "dp", seed: int = 1) -> Labeling:
    """A labeling of `session` as a method might give it: its own segments with scores."""
    rng = np.random.default_rng(seed)
    segs = segments(session.n_frames, session.n_objects, session.info.object_types, rng)
    scored = tuple(
        SegmentLabel(s.start_frame, s.end_frame, s.sub_activity, s.affordances, float(rng.normal())) for s in segs
    )
    return Labeling(method, segmentation, session.info.activity, session.info.object_ids, scored)
