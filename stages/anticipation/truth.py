"""The ground truth that anticipations are scored against, per frame position.

A Labeling's segments are in the session's 1-based frame numbers (`Session.frames`), which are
the positions + 1 only for a session that was resampled to the nominal rate or recorded at it
without a lost frame; a source with gaps in its numbering (or one starting after frame 1) has
segment bounds that are not positions. So the bounds are mapped onto positions through the
frame numbers (stages.resample.segments_over: a segment covers the positions whose frame number
it covers), and spread over the positions with stages.segments.labels_from_segments.
"""

from __future__ import annotations

import numpy as np

from schemas.vocab import AFFORDANCE_INDEX, SUB_ACTIVITY_INDEX
from stages.resample import segments_over
from stages.segments import UNLABELLED, labels_from_segments
from stages.session import Labeling


def frame_truth(labeling: Labeling | None, frames: np.ndarray, n_objects: int) -> tuple[np.ndarray, np.ndarray]:
    """Per position, the true sub-activity (N,) and each object's affordance (N, K) as indices of
    schemas.vocab; UNLABELLED (-1) where no ground-truth segment covers the frame, everywhere for
    an unlabelled session (labeling None). `frames` are the session's 1-based frame numbers."""
    frames = np.asarray(frames, dtype=np.int64)
    n = frames.shape[0]
    if labeling is None or not labeling.segments:
        return np.full(n, UNLABELLED, dtype=np.int64), np.full((n, n_objects), UNLABELLED, dtype=np.int64)
    for i, s in enumerate(labeling.segments):
        if len(s.affordances) != n_objects:
            raise ValueError(
                f"ground-truth segment {i} (frames {s.start_frame}..{s.end_frame}) has {len(s.affordances)} "
                f"affordances, expected one per object ({n_objects})"
            )
        if s.sub_activity not in SUB_ACTIVITY_INDEX:
            raise ValueError(f"ground-truth segment {i}: unknown sub-activity {s.sub_activity!r}")
        unknown = [a for a in s.affordances if a not in AFFORDANCE_INDEX]
        if unknown:
            raise ValueError(f"ground-truth segment {i}: unknown affordance {unknown[0]!r}")
    over = segments_over(labeling.segments, frames)
    bounds = [(s.start_frame, s.end_frame) for s in over]
    sub = labels_from_segments(bounds, [SUB_ACTIVITY_INDEX[s.sub_activity] for s in over], n)
    affordances = np.array([[AFFORDANCE_INDEX[a] for a in s.affordances] for s in over], dtype=np.int64)
    aff = labels_from_segments(bounds, affordances.reshape(len(over), n_objects), n)
    return sub, aff
