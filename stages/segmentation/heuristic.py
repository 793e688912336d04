"""Heuristic segmentations (paper section 7.1, after KGS): graph-based on the skeleton's motion,
and uniform.

Graph-based: frames are the vertices of a chain, edge t joins frames t and t + 1, and the
Felzenszwalb-Huttenlocher rule merges two neighbouring components when the edge weight is at
most each one's internal difference plus threshold / size. Two edge weights (FEATURES_SPEC 9.1):
- "distance": the sum over joints of the Euclidean distance each joint moves between the two
  frames (the paper's wording; the original code summed squared coordinate differences);
- "rate": the sum over joints of the Euclidean norm of the change of that displacement from the
  previous step to this one (the original squared it), so that a reversal at constant speed, as
  at the end of a reach, also makes a heavy edge.
Joints are the paper's list relative to the head (`FrameQuantities.joints_rel_head` of
stages.features.frame), median-filtered over 3 frames first (the original took the minimum of
the three by an indexing bug; this is the true median). Weights are divided by their mean over
the sequence so that thresholds are unit-free (metres or millimetres, slow or fast subjects):
a threshold c lets a component of s frames absorb an edge up to c / s mean steps above its
internal difference.

Post-processing (FEATURES_SPEC 9.2): segments shorter than `min_length` frames merge into the
previous one (the first into the next; runs of short segments fuse first), then a segment longer
than `max_length` is cut into equal pieces (the original cut every 50 frames, leaving a possibly
tiny remainder).

Uniform: segments of a fixed size, the first shortened by an offset, over a grid of both.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from stages.segments import Segment, segments_from_starts

EDGE_METHODS: tuple[str, ...] = ("distance", "rate")
# Unit-free FH thresholds (mean steps x frames), calibrated on the simulated corpus: with the
# 50-frame cap this grid goes from over-segmentation to about the true count for both edge weights;
# smaller thresholds cut far more finely (bench/segmentation.py: bench/RESULTS.md).
DEFAULT_THRESHOLDS: tuple[float, ...] = (5.0, 10.0, 20.0, 50.0)
DEFAULT_MIN_LENGTH = 4  # frames, as the original post-processing
DEFAULT_MAX_LENGTH = 50  # frames, as the original: about the mean CAD-120 segment (52 frames)
# Uniform grid around the CAD-120 segment lengths (medians 33-84 frames for all but cleaning).
DEFAULT_UNIFORM_SIZES: tuple[int, ...] = (35, 50, 80)
DEFAULT_UNIFORM_OFFSETS: tuple[float, ...] = (0.0, 0.5)  # fractions of the size


def median_filter3(values: np.ndarray) -> np.ndarray:
    """Median over each frame and its two neighbours along axis 0 (end frames kept as they are)."""
    if len(values) < 3:
        return values.copy()
    filtered = values.copy()
    filtered[1:-1] = np.median(np.stack([values[:-2], values[1:-1], values[2:]]), axis=0)
    return filtered


def edge_weights(joints_rel_head: np.ndarray, method: str) -> np.ndarray:
    """(N - 1,) weights of the chain edges between consecutive frames, for (N, J, 3) joints;
    an unknown (NaN) position counts as no motion."""
    if method not in EDGE_METHODS:
        raise ValueError(f"edge method must be one of {EDGE_METHODS}, got {method!r}")
    joints = median_filter3(np.asarray(joints_rel_head, dtype=np.float64))
    steps = np.nan_to_num(np.diff(joints, axis=0))  # (N - 1, J, 3)
    if method == "distance":
        return np.linalg.norm(steps, axis=2).sum(axis=1)
    previous = np.concatenate([steps[:1], steps[:-1]])
    return np.linalg.norm(steps - previous, axis=2).sum(axis=1)


def felzenszwalb_chain(weights: np.ndarray, threshold: float) -> np.ndarray:
    """1-based start frames of the Felzenszwalb-Huttenlocher components of a chain of
    len(weights) + 1 frames; weights[t] joins frames t and t + 1 (0-based).

    Edges are visited in ascending weight order (ties by position); the greedy merge order is
    the algorithm, so the loop runs over edges. Components are intervals, so each edge joins the
    component ending at t with the one starting at t + 1 in O(1)."""
    weights = np.asarray(weights, dtype=np.float64)
    n = len(weights) + 1
    start_of_end = np.arange(n)  # component ending at frame e starts at start_of_end[e]
    end_of_start = np.arange(n)
    size = np.ones(n, dtype=np.int64)  # indexed by component start
    internal = np.zeros(n)  # largest merged edge inside the component, by start
    merged = np.zeros(n - 1, dtype=bool)
    for t in np.argsort(weights, kind="stable"):
        left, right = start_of_end[t], t + 1
        w = weights[t]
        if w <= internal[left] + threshold / size[left] and w <= internal[right] + threshold / size[right]:
            end = end_of_start[right]
            size[left] += size[right]
            internal[left] = w  # edges come in ascending order: w is the new maximum
            end_of_start[left], start_of_end[end] = end, left
            merged[t] = True
    return np.concatenate([[1], np.flatnonzero(~merged) + 2])


def merge_short_segments(starts: np.ndarray, n_frames: int, min_length: int) -> np.ndarray:
    """Start frames with no segment shorter than min_length (unless there is only one): a run of
    consecutive short segments first fuses into one, then a fused run still too short merges
    into the previous segment (the first into the next). Fusing first keeps a burst of tiny
    segments (fast motion cut at every frame) as one segment instead of feeding them all to
    its left neighbour."""
    starts = np.asarray(starts, dtype=np.int64)
    short = np.diff(np.append(starts, n_frames + 1)) < min_length
    starts = starts[~(short & np.concatenate([[False], short[:-1]]))]
    keep = np.diff(np.append(starts, n_frames + 1)) >= min_length
    keep[0] = True
    starts = starts[keep]
    if len(starts) > 1 and starts[1] - starts[0] < min_length:
        starts = np.delete(starts, 1)
    return starts


def cap_segment_length(starts: np.ndarray, n_frames: int, max_length: int) -> np.ndarray:
    """Cut every segment longer than max_length into the fewest equal pieces that fit."""
    starts = np.asarray(starts, dtype=np.int64)
    lengths = np.diff(np.append(starts, n_frames + 1))
    pieces = -(-lengths // max_length)
    owner = np.repeat(np.arange(len(starts)), pieces)
    piece = np.arange(pieces.sum()) - np.repeat(np.cumsum(pieces) - pieces, pieces)
    return starts[owner] + piece * lengths[owner] // pieces[owner]


def postprocess(starts: np.ndarray, n_frames: int, min_length: int, max_length: int) -> list[Segment]:
    if max_length < 2 * min_length:
        raise ValueError(f"max_length ({max_length}) must be at least twice min_length ({min_length})")
    starts = merge_short_segments(starts, n_frames, min_length)
    return segments_from_starts(cap_segment_length(starts, n_frames, max_length), n_frames)


def graph_segmentation(
    joints_rel_head: np.ndarray,
    method: str,
    threshold: float,
    min_length: int = DEFAULT_MIN_LENGTH,
    max_length: int = DEFAULT_MAX_LENGTH,
) -> list[Segment]:
    """One graph-based segmentation of the frames of (N, J, 3) head-relative joints."""
    n_frames = len(joints_rel_head)
    if n_frames == 1:
        return [(1, 1)]
    weights = edge_weights(joints_rel_head, method)
    mean = weights.mean()
    if mean > 0:
        weights = weights / mean
    return postprocess(felzenszwalb_chain(weights, threshold), n_frames, min_length, max_length)


def uniform_segmentation(
    n_frames: int, size: int, offset: int = 0, min_length: int = DEFAULT_MIN_LENGTH
) -> list[Segment]:
    """Segments of `size` frames after a first one of `offset` frames (none when 0); a short
    last or first piece merges into its neighbour."""
    if size < 1 or offset < 0:
        raise ValueError(f"need size >= 1 and offset >= 0, got {size}, {offset}")
    starts = np.arange(1 + offset, n_frames + 1, size)
    if offset > 0:
        starts = np.concatenate([[1], starts])
    return segments_from_starts(merge_short_segments(starts, n_frames, min_length), n_frames)


def heuristic_segmentations(
    joints_rel_head: np.ndarray,
    thresholds: Sequence[float] = DEFAULT_THRESHOLDS,
    methods: Sequence[str] = EDGE_METHODS,
    uniform_sizes: Sequence[int] = DEFAULT_UNIFORM_SIZES,
    uniform_offsets: Sequence[float] = DEFAULT_UNIFORM_OFFSETS,
    min_length: int = DEFAULT_MIN_LENGTH,
    max_length: int = DEFAULT_MAX_LENGTH,
) -> dict[str, list[Segment]]:
    """Every heuristic candidate, by a name saying how it was made (e.g. 'fh_rate_c5',
    'uniform_50_25'), in a fixed order."""
    candidates: dict[str, list[Segment]] = {}
    for method in methods:
        for threshold in thresholds:
            candidates[f"fh_{method}_c{threshold:g}"] = graph_segmentation(
                joints_rel_head, method, threshold, min_length, max_length
            )
    n_frames = len(joints_rel_head)
    for size in uniform_sizes:
        for fraction in uniform_offsets:
            offset = int(round(fraction * size))
            candidates[f"uniform_{size}_{offset}"] = uniform_segmentation(n_frames, size, offset, min_length)
    return candidates
