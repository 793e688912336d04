"""The online loop: anticipation points over a session, the past observed at each, the methods run.

Points: every `every_s` of observed time (rounded to whole frames at `rate_hz`) from the end of
the first segment to the session's last frame, the same for both segmentations: the end of the
first ground-truth segment where the session is labelled; for an unlabelled session, the first
frame at which the heuristic segmentation of the prefix (stages.anticipation.observe) has closed
a first segment; in either case not before every object has been seen in 3D at least once
(`all_objects_placed`: an object not yet seen has no features). Where the points fall is the
protocol's choice; what is anticipated at a point reads positions 0..t only
(stages.anticipation.observe), and its randomness is seeded by (seed, session, method, point)
alone, so it does not depend on which points ran before.

'full' and 'full_no_types' over the heuristic past see the past re-segmented online
(stages.anticipation.particles.resegmented), once per point for both, its moves seeded by (seed,
session, point). With a lookback the re-segmentation carries state from the earlier points of the
same session: at each protocol point, the segments that ended more than `lookback_s` before it are
committed with their labels (`committed_at`) and later points re-segment only what follows them.
The commitments are made at the protocol's points whichever points are asked for (`at`: the
re-segmentation also runs at the protocol's points before them), so an anticipation at t still
depends on positions 0..t and the protocol alone, not on which points ran.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from stages.anticipation.hypotheses import Anticipation, horizon_frames
from stages.anticipation.methods import METHODS, anticipate
from stages.anticipation.models import AnticipationModel, thresholds_digest
from stages.anticipation.motion import MotionModel
from stages.anticipation.observe import (
    DEFAULT_HEURISTIC_THRESHOLD,
    HEURISTIC_EDGE,
    SEGMENTATIONS,
    observe,
    observe_prefix,
    truncate_session,
)
from stages.anticipation.particles import (
    DEFAULT_KEEP,
    DEFAULT_N_PARTICLES,
    NOTHING_COMMITTED,
    committed_at,
    online_params,
    resegment,
)
from stages.detection.label import session_seed
from stages.detection.model import DetectionModel
from stages.features.frame import frame_quantities
from stages.resample import at_rate
from stages.segmentation.candidates import SegmentationParams
from stages.segmentation.heuristic import DEFAULT_MIN_LENGTH, graph_segmentation
from stages.session import Session

DEFAULT_LOOKBACK_S: float | None = 5.0  # seconds of the past re-segmented at each point (None: all)
RESEGMENTING = ("full", "full_no_types")  # the methods that see the past re-segmented online


def all_objects_placed(session: Session) -> int:
    """The first position by which every object has had a 3D centroid (before it, an object's
    whereabouts are unknown and no feature of it can be computed); 0 without objects, and the
    session's length when an object is never placed."""
    known = np.isfinite(session.object_centroids).all(axis=2)  # (N, K)
    if known.shape[1] == 0:
        return 0
    first = np.where(known.any(axis=0), known.argmax(axis=0), session.n_frames)
    return int(first.max())


def first_point(session: Session, heuristic_threshold: float = DEFAULT_HEURISTIC_THRESHOLD) -> int:
    """The position where anticipation starts (module docstring), not before every object has
    been placed."""
    placed = min(all_objects_placed(session), session.n_frames - 1)
    truth = session.ground_truth
    if truth is not None and truth.segments:
        end = int(np.searchsorted(session.frames, truth.segments[0].end_frame))
        return max(min(end, session.n_frames - 1), placed)
    for t in range(max(2 * DEFAULT_MIN_LENGTH - 1, placed), session.n_frames):
        joints = frame_quantities(truncate_session(session, t + 1)).joints_rel_head
        if len(graph_segmentation(joints, HEURISTIC_EDGE, heuristic_threshold)) > 1:
            return t
    return session.n_frames - 1


def anticipation_points(session: Session, every_s: float = 0.5, rate_hz: float = 14.0) -> list[int]:
    """Positions of the anticipation points of `session` (module docstring)."""
    step = max(1, int(round(every_s * rate_hz)))
    return list(range(first_point(session), session.n_frames, step))


def point_seed(seed: int, session_id: str, method: str, t: int) -> int:
    return session_seed(session_id, f"{seed}:{method}:{t}")


def check_inputs(
    session: Session,
    detection: DetectionModel,
    model: AnticipationModel,
    methods: Sequence[str],
    segmentation: str,
    rate_hz: float,
) -> None:
    sid = session.info.session_id
    unknown = [m for m in methods if m not in METHODS]
    if unknown:
        raise ValueError(f"unknown anticipation methods {unknown} (expected some of {METHODS})")
    if segmentation not in SEGMENTATIONS:
        raise ValueError(f"segmentation must be one of {SEGMENTATIONS}, got {segmentation!r}")
    if not at_rate(session, rate_hz) or abs(model.rate_hz - rate_hz) > 1e-6 * rate_hz:
        raise ValueError(
            f"session {sid} is at {session.info.rate_hz:g} Hz and the model at {model.rate_hz:g} Hz, expected "
            f"{rate_hz:g} Hz (resample the session first: stages.resample.resample_session)"
        )
    if model.thresholds_digest != thresholds_digest(detection.thresholds):
        raise ValueError("the anticipation model was fitted with other bin thresholds than the detection model's")


def anticipate_methods(
    session: Session,
    detection: DetectionModel,
    model: AnticipationModel,
    methods: Sequence[str],
    segmentation: str,
    horizons_s: Sequence[float] = (1.0, 3.0, 10.0),
    every_s: float = 0.5,
    rate_hz: float = 14.0,
    seed: int = 0,
    at: Sequence[int] | None = None,
    n_hypotheses: int = 10,
    motion: MotionModel | None = None,
    n_particles: int = DEFAULT_N_PARTICLES,
    keep: int = DEFAULT_KEEP,
    segmentation_params: SegmentationParams | None = None,
    lookback_s: float | None = DEFAULT_LOOKBACK_S,
) -> dict[str, list[Anticipation]]:
    """`anticipate_session` for several methods, the past observed once per point (`motion`,
    `n_particles`, `keep`, `segmentation_params`: the particle methods', stages.anticipation.particles;
    `lookback_s`: the online re-segmentation's, module docstring; None re-segments the whole prefix
    at every point)."""
    check_inputs(session, detection, model, methods, segmentation, rate_hz)
    if lookback_s is not None and not lookback_s >= 0:
        raise ValueError(f"lookback_s must be None or at least 0, got {lookback_s}")
    sid = session.info.session_id
    resegmenting = segmentation == "heuristic" and any(m in RESEGMENTING for m in methods)
    lookback = None if lookback_s is None or not resegmenting else int(round(lookback_s * rate_hz))
    protocol = anticipation_points(session, every_s, rate_hz) if at is None or lookback is not None else []
    points = protocol if at is None else [int(t) for t in at]
    last = max(points, default=-1)
    visited = sorted(set(points) | {t for t in protocol if t <= last})
    commits, wanted = set(protocol), set(points)
    n_future = [horizon_frames(h, rate_hz) for h in horizons_s]
    found: dict[int, dict[str, list[Anticipation]]] = {}
    committed = NOTHING_COMMITTED
    observing = not resegmenting or any(m not in RESEGMENTING for m in methods)
    for t in visited:
        prefix = truncate_session(session, t + 1)
        frames = frame_quantities(prefix)
        segmented = None
        if resegmenting:
            params = online_params(segmentation_params, model.stride, point_seed(seed, sid, "online_segmentation", t))
            segmented = resegment(sid, frames, detection, params, model.contact_m, committed)
            if lookback is not None and t in commits:
                committed = committed_at(segmented, committed, lookback)
        if t not in wanted:
            continue
        # the observed past itself only where a method reads it ('full' reads the re-segmented one)
        past = segmented
        if observing or past is None:
            past = observe_prefix(prefix, frames, segmentation, detection, model.stride, model.contact_m)
        found[t] = {}
        for method in methods:
            rng = np.random.default_rng(point_seed(seed, sid, method, t))
            hypotheses = anticipate(
                method,
                past,
                model,
                detection,
                n_future,
                rng,
                n_hypotheses,
                False,
                motion,
                n_particles,
                keep,
                segmentation_params,
                segmented if method in RESEGMENTING else None,
            )
            found[t][method] = [
                Anticipation(sid, method, segmentation, t, float(h), x) for h, x in zip(horizons_s, hypotheses)
            ]
    return {m: [a for t in points for a in found[t][m]] for m in methods}


def anticipate_session(
    session: Session,
    detection: DetectionModel,
    model: AnticipationModel,
    method: str,
    segmentation: str,
    horizons_s: Sequence[float] = (1.0, 3.0, 10.0),
    every_s: float = 0.5,
    rate_hz: float = 14.0,
    seed: int = 0,
    at: Sequence[int] | None = None,
    n_hypotheses: int = 10,
    motion: MotionModel | None = None,
) -> list[Anticipation]:
    """One Anticipation per (point, horizon), points in order (`at`: exactly those positions)."""
    return anticipate_methods(
        session, detection, model, [method], segmentation, horizons_s, every_s, rate_hz, seed, at, n_hypotheses, motion
    )[method]


def next_segment_methods(
    session: Session,
    detection: DetectionModel,
    model: AnticipationModel,
    methods: Sequence[str],
    seed: int = 0,
    motion: MotionModel | None = None,
) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """The later literature's protocol for several methods, the past observed once per segment end:
    with the ground-truth segmentation, at the end of each segment i (0..S-2), knowing it is
    complete, the best hypothesis' labels of segment i + 1: sub-activities (S-1,) and affordances
    (S-1, K), none for a session of one segment; -1 after a segment that ended before every
    object had been seen in 3D (nothing can be said of an unseen object's features)."""
    check_inputs(session, detection, model, methods, "ground_truth", model.rate_hz)
    truth = session.ground_truth
    if truth is None or not truth.segments:
        raise ValueError(f"session {session.info.session_id}: next-segment anticipation needs labelled segments")
    n = len(truth.segments) - 1
    out = {m: (np.full(n, -1, dtype=np.int64), np.full((n, session.n_objects), -1, dtype=np.int64)) for m in methods}
    placed = all_objects_placed(session)
    for i, segment in enumerate(truth.segments[:-1]):
        t = int(np.searchsorted(session.frames, segment.end_frame))
        if t < placed:
            continue
        past = observe(session, t, "ground_truth", detection, model.stride, model.contact_m)
        for method, (sub, aff) in out.items():
            rng = np.random.default_rng(point_seed(seed, session.info.session_id, method, t))
            (hypotheses,) = anticipate(method, past, model, detection, [1], rng, current_ends=True, motion=motion)
            sub[i], aff[i] = hypotheses[0].sub_activity[0], hypotheses[0].affordance[0]
    return out


def next_segment_predictions(
    session: Session, detection: DetectionModel, model: AnticipationModel, method: str, seed: int = 0
) -> tuple[np.ndarray, np.ndarray]:
    """`next_segment_methods` for one method."""
    return next_segment_methods(session, detection, model, [method], seed)[method]
