"""The one representation of a temporal segmentation, shared by features, detection, segmentation
and evaluation (so it sits below all of them).

A segmentation of n frames is a list of (start_frame, end_frame) pairs, 1-based and inclusive,
contiguous and covering 1..n. Internally it is often easier to hold only the start frames, so
the two conversions live here together with the validity check every producer is tested with,
and the spreading of segment labels over frames.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

Segment = tuple[int, int]
UNLABELLED = -1


def validate_segmentation(segments: Sequence[Segment], n_frames: int) -> None:
    """Raise ValueError unless `segments` are non-empty, contiguous and cover 1..n_frames exactly."""
    if n_frames < 1:
        raise ValueError(f"a segmentation needs at least one frame, got n_frames={n_frames}")
    if len(segments) == 0:
        raise ValueError("a segmentation needs at least one segment")
    bounds = np.asarray(segments, dtype=np.int64)
    if bounds.ndim != 2 or bounds.shape[1] != 2:
        raise ValueError(f"segments must be (start, end) pairs, got shape {bounds.shape}")
    starts, ends = bounds[:, 0], bounds[:, 1]
    if starts[0] != 1 or ends[-1] != n_frames:
        raise ValueError(f"segments cover {starts[0]}..{ends[-1]}, expected 1..{n_frames}")
    if np.any(ends < starts):
        bad = int(np.flatnonzero(ends < starts)[0])
        raise ValueError(f"segment {bad} is empty: {tuple(bounds[bad])}")
    if np.any(starts[1:] != ends[:-1] + 1):
        bad = int(np.flatnonzero(starts[1:] != ends[:-1] + 1)[0])
        raise ValueError(
            f"segments {bad} and {bad + 1} are not contiguous: {tuple(bounds[bad])}, {tuple(bounds[bad + 1])}"
        )


def segments_from_starts(starts: Sequence[int] | np.ndarray, n_frames: int) -> list[Segment]:
    """Segments from sorted, distinct 1-based start frames (the first must be 1)."""
    starts = np.asarray(starts, dtype=np.int64)
    ends = np.append(starts[1:] - 1, n_frames)
    segments = [(int(s), int(e)) for s, e in zip(starts, ends)]
    validate_segmentation(segments, n_frames)
    return segments


def starts_of(segments: Sequence[Segment]) -> np.ndarray:
    """The 1-based start frames of `segments` as an int64 array."""
    return np.asarray([s for s, _ in segments], dtype=np.int64)


def boundaries_of(segments: Sequence[Segment]) -> np.ndarray:
    """Internal boundaries: the start frame of every segment but the first."""
    return starts_of(segments)[1:]


def expand_sampled_segments(segments: Sequence[Segment], sampled_frames: np.ndarray, n_frames: int) -> list[Segment]:
    """Map a segmentation over sampled positions back to every frame.

    `sampled_frames` holds the 1-based frame of each position (increasing, the first being 1),
    e.g. 1, 6, 11, ... for a stride of 5. A segment of positions a..b covers the frames from the
    frame of a up to the frame before position b + 1 (or up to n_frames for the last segment),
    so the result covers 1..n_frames.
    """
    sampled_frames = np.asarray(sampled_frames, dtype=np.int64)
    validate_segmentation(segments, len(sampled_frames))
    if sampled_frames[0] != 1 or np.any(np.diff(sampled_frames) <= 0) or sampled_frames[-1] > n_frames:
        raise ValueError(f"sampled frames must increase from 1 to at most {n_frames}")
    return segments_from_starts(sampled_frames[starts_of(segments) - 1], n_frames)


def labels_from_segments(
    segments: Sequence[Segment], labels: Sequence[int] | np.ndarray, n_frames: int, fill: int = UNLABELLED
) -> np.ndarray:
    """Per-frame labels (n_frames,) or (n_frames, C) from labelled segments.

    Segments are 1-based inclusive, sorted and non-overlapping; they need not cover every frame
    (a ground truth may start after frame 1): uncovered frames get `fill`."""
    labels = np.asarray(labels, dtype=np.int64)
    bounds = np.asarray(segments, dtype=np.int64).reshape(-1, 2)
    if len(labels) != len(bounds):
        raise ValueError(f"{len(bounds)} segments but {len(labels)} labels")
    starts, ends = bounds[:, 0], bounds[:, 1]
    if len(bounds) and (
        np.any(ends < starts) or np.any(starts[1:] <= ends[:-1]) or starts[0] < 1 or ends[-1] > n_frames
    ):
        raise ValueError(f"segments must be non-empty, sorted, non-overlapping and within 1..{n_frames}")
    frames = np.arange(1, n_frames + 1)
    index = np.searchsorted(starts, frames, side="right") - 1
    inside = index >= 0
    inside[inside] = frames[inside] <= ends[index[inside]]
    out = np.full((n_frames,) + labels.shape[1:], fill, dtype=np.int64)
    out[inside] = labels[index[inside]]
    return out
