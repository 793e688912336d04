"""The observed past at frame t, from positions 0..t only (the online discipline).

The session is cut to its first t + 1 frames before anything is computed (`truncate_session`:
its ground truth keeps the segments that start at or before t, the one containing t ending at
t), so no quantity can see a later frame, a later label or the session's length. Then:
- segmentation 'ground_truth': the cut ground-truth segments (frames before the first segment,
  unlabelled in CAD-120, belong to no segment, as in the features step);
- segmentation 'heuristic': one graph-based segmentation of the prefix
  (stages.segmentation.heuristic, edge weight 'rate', threshold `heuristic_threshold`; the
  threshold whose segment count on the simulated corpus is closest to the truth's), a single
  candidate where the segment step votes over many: the paper's fixed structure of its
  baselines, at one labelling per point;
- the segments' features (stages.features.segment, the fold's stride), binned with the fold's
  thresholds and labelled by the fold's full CRF (exact MAP, as stages.detection.label does);
- hand contact per segment end (stages.anticipation.models.hand_contact).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from stages.anticipation.models import DEFAULT_CONTACT_M, hand_contact
from stages.crf.graph import Labels, SegmentGraph, allowed_from_types
from stages.crf.inference import predict
from stages.detection.examples import session_graph
from stages.detection.model import DetectionModel
from stages.features.frame import FrameQuantities, frame_quantities
from stages.features.segment import FeatureSet, SegmentFeatureBuilder, features_for_segments
from stages.segmentation.heuristic import graph_segmentation
from stages.session import Session

SEGMENTATIONS = ("ground_truth", "heuristic")
HEURISTIC_EDGE = "rate"
DEFAULT_HEURISTIC_THRESHOLD = 50.0


@dataclass(frozen=True)
class ObservedPast:
    """What the methods know at `observed_until` = t. S observed segments (the last one is the
    current segment, cut at t), K objects; positions are 0-based over the session's frames."""

    session_id: str
    segmentation: str
    observed_until: int
    object_types: tuple[str, ...]
    starts: np.ndarray  # (S,) first position of each segment
    ends: np.ndarray  # (S,) last position (ends[-1] == observed_until)
    frames: FrameQuantities  # of positions 0..t
    features: FeatureSet  # raw features of the S segments
    graph: SegmentGraph  # binned, as the full CRF sees it
    labels: Labels  # the full CRF's MAP labels of the segments
    contact: np.ndarray  # (S, K) bool: a hand touches the object at the segment's last frame

    @property
    def n_segments(self) -> int:
        return int(self.starts.shape[0])

    @property
    def n_objects(self) -> int:
        return len(self.object_types)

    @property
    def elapsed(self) -> int:
        """Frames spent so far in the current segment."""
        return int(self.observed_until - self.starts[-1] + 1)


def truncate_session(session: Session, n_frames: int) -> Session:
    """The session as it was when its first `n_frames` frames had been seen: per-frame arrays
    cut, ground-truth segments starting later dropped and the one running on cut at the last
    frame (its true end is not known yet)."""
    if not 1 <= n_frames <= session.n_frames:
        raise ValueError(f"session {session.info.session_id}: cannot observe {n_frames} frames of {session.n_frames}")
    index = np.arange(n_frames)
    truth = session.ground_truth
    if truth is not None:
        last = int(session.frames[n_frames - 1])
        kept = tuple(replace(s, end_frame=min(s.end_frame, last)) for s in truth.segments if s.start_frame <= last)
        truth = replace(truth, segments=kept)
    return Session(
        info=session.info,
        frames=session.frames[index],
        stamps_ns=session.stamps_ns[index],
        ground_truth=truth,
        extra={},  # reader details (e.g. per-frame source frame numbers) are not observations
        **session.frame_arrays(index),
    )


def observed_segments(
    prefix: Session, frames: FrameQuantities, segmentation: str, heuristic_threshold: float
) -> list[tuple[int, int]]:
    """(start_frame, end_frame) source frame numbers of the observed segments of a truncated session."""
    if segmentation == "ground_truth":
        truth = prefix.ground_truth
        if truth is None or not truth.segments:
            raise ValueError(
                f"session {prefix.info.session_id}: no ground-truth segment has started by frame "
                f"{int(prefix.frames[-1])} (segmentation 'ground_truth' needs one; use 'heuristic')"
            )
        return [(s.start_frame, s.end_frame) for s in truth.segments]
    if segmentation == "heuristic":
        positions = graph_segmentation(frames.joints_rel_head, HEURISTIC_EDGE, heuristic_threshold)
        numbers = frames.frame_numbers
        return [(int(numbers[a - 1]), int(numbers[b - 1])) for a, b in positions]
    raise ValueError(f"segmentation must be one of {SEGMENTATIONS}, got {segmentation!r}")


def observe(
    session: Session,
    t: int,
    segmentation: str,
    detection: DetectionModel,
    stride: int,
    contact_m: float = DEFAULT_CONTACT_M,
    heuristic_threshold: float = DEFAULT_HEURISTIC_THRESHOLD,
) -> ObservedPast:
    """The past at position `t` from positions 0..t of `session` only (module docstring)."""
    prefix = truncate_session(session, t + 1)
    return observe_prefix(
        prefix, frame_quantities(prefix), segmentation, detection, stride, contact_m, heuristic_threshold
    )


def observe_prefix(
    prefix: Session,
    frames: FrameQuantities,
    segmentation: str,
    detection: DetectionModel,
    stride: int,
    contact_m: float = DEFAULT_CONTACT_M,
    heuristic_threshold: float = DEFAULT_HEURISTIC_THRESHOLD,
) -> ObservedPast:
    """`observe` of a session already cut at t (`truncate_session`) and its frame quantities."""
    segments = observed_segments(prefix, frames, segmentation, heuristic_threshold)
    return observed_past(prefix.info.session_id, segmentation, frames, segments, detection, stride, contact_m)


def observed_past(
    session_id: str,
    segmentation: str,
    frames: FrameQuantities,
    segments: list[tuple[int, int]],
    detection: DetectionModel,
    stride: int,
    contact_m: float,
    builder: SegmentFeatureBuilder | None = None,
    labels: Labels | None = None,
) -> ObservedPast:
    """The past of the frame quantities of positions 0..t, `frames`, cut into `segments` (source
    frame numbers): their features (`builder`: one of `frames` shared by several calls), the full
    CRF's labels (or `labels`, where the segments' labels were decided already) and the hand
    contact."""
    features = features_for_segments(frames, segments, stride, builder)
    graph = session_graph(features, detection.thresholds, additive=False)
    if labels is None:
        labels = predict(graph, detection.weights["full"], allowed_from_types(graph)).labels
    bounds = np.searchsorted(frames.frame_numbers, np.asarray(segments, dtype=np.int64))
    return ObservedPast(
        session_id=session_id,
        segmentation=segmentation,
        observed_until=frames.n_frames - 1,
        object_types=frames.object_types,
        starts=bounds[:, 0],
        ends=bounds[:, 1],
        frames=frames,
        features=features,
        graph=graph,
        labels=labels,
        contact=hand_contact(features, contact_m),
    )
