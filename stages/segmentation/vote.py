"""Combining candidate labelings by a per-frame majority vote (segments become per-frame labels
with stages.segments.labels_from_segments).

Each candidate segmentation (DP, moves, heuristics) is labelled by the full model; the labels
are spread over frames, and every frame takes the label most candidates gave it (or, with
weights, the label of the largest total weight). The vote runs
independently per column, so a (frames, 1 + objects) array votes the sub-activity and each
object's affordance separately. Ties go to the earliest candidate in the given order among the
tied labels, so putting the DP's best first makes it the tie-breaker.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from schemas.vocab import AFFORDANCE_INDEX, SUB_ACTIVITY_INDEX
from stages.segments import Segment, labels_from_segments, segments_from_starts
from stages.session import Labeling


def labeling_arrays(labeling: Labeling) -> tuple[list[Segment], np.ndarray]:
    """A Labeling's segments and an (S, 1 + K) int array per segment: the sub-activity index,
    then each object's affordance index (schemas.vocab order). Frames are the labeling's own
    1-based frame numbers."""
    segments = [(s.start_frame, s.end_frame) for s in labeling.segments]
    labels = np.array(
        [
            [SUB_ACTIVITY_INDEX[s.sub_activity], *(AFFORDANCE_INDEX[a] for a in s.affordances)]
            for s in labeling.segments
        ],
        dtype=np.int64,
    ).reshape(len(segments), 1 + len(labeling.object_ids))
    return segments, labels


def segments_from_labels(frame_labels: np.ndarray) -> tuple[list[Segment], np.ndarray]:
    """Maximal runs of equal rows of a (n_frames,) or (n_frames, C) label array: the segments
    covering 1..n_frames and each run's label (row)."""
    frame_labels = np.asarray(frame_labels)
    if len(frame_labels) == 0:
        raise ValueError("no frames to segment")
    changed = frame_labels[1:] != frame_labels[:-1]
    if changed.ndim > 1:
        changed = changed.any(axis=tuple(range(1, changed.ndim)))
    starts = np.concatenate([[0], np.flatnonzero(changed) + 1])
    return segments_from_starts(starts + 1, len(frame_labels)), frame_labels[starts]


def majority_vote(candidate_labels: np.ndarray, weights: Sequence[float] | None = None) -> np.ndarray:
    """Per-frame (and per-column) majority over candidates: input (M, n_frames, ...) of
    non-negative ints, output (n_frames, ...); `weights` (M,), default 1 each, are the candidates'
    votes. Ties: the earliest candidate's label."""
    candidates = np.asarray(candidate_labels)
    if candidates.ndim < 2 or candidates.shape[0] == 0:
        raise ValueError(f"need (candidates, frames, ...) labels, got shape {candidates.shape}")
    if not np.issubdtype(candidates.dtype, np.integer) or candidates.min() < 0:
        raise ValueError("candidate labels must be non-negative integers")
    m = candidates.shape[0]
    flat = candidates.reshape(m, -1)
    n_cells, n_values = flat.shape[1], int(flat.max()) + 1
    cell = np.broadcast_to(np.arange(n_cells), flat.shape)
    votes = None
    if weights is not None:
        votes = np.asarray(weights, dtype=np.float64)
        if votes.shape != (m,) or not np.all(votes > 0):
            raise ValueError(f"need {m} positive candidate weights, got {votes.tolist()}")
        votes = np.broadcast_to(votes[:, None], flat.shape).ravel()
    counts = np.bincount((cell * n_values + flat).ravel(), weights=votes, minlength=n_cells * n_values).reshape(
        n_cells, n_values
    )
    is_max = counts[cell, flat] == counts.max(axis=1)[None, :]
    first = np.argmax(is_max, axis=0)
    return flat[first, np.arange(n_cells)].reshape(candidates.shape[1:])


def vote_labelings(
    labelings: Sequence[tuple[Sequence[Segment], np.ndarray]], n_frames: int, weights: Sequence[float] | None = None
) -> tuple[np.ndarray, list[Segment], np.ndarray]:
    """Combine labelled candidate segmentations: each (segments, per-segment labels (S,) or
    (S, C)) is spread over frames, the frames vote (with the candidates' `weights`, default 1
    each), and the voted frames are cut into runs. Returns the per-frame labels, the resulting
    segments and their labels."""
    if not labelings:
        raise ValueError("no candidate labelings to vote over")
    frames = np.stack([labels_from_segments(segments, labels, n_frames) for segments, labels in labelings])
    if frames.min() < 0:
        raise ValueError(f"every candidate must cover frames 1..{n_frames}")
    voted = majority_vote(frames, weights)
    segments, labels = segments_from_labels(voted)
    return voted, segments, labels
