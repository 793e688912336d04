"""A session brought to the model's nominal rate, so that per-frame quantities, strides and
"per frame" temporal features mean the same for a 30 Hz robot log as for CAD-120's 14 Hz.

Frame selection, not interpolation: output frame f (numbered 1..M) is the state at
t0 + (f - 1) / rate, taken from the latest source frame stamped at or before that time (a
quarter of a source period of stamp jitter allowed). Every value is one the sensor really
reported, orientations and flags included, and a frame the tracker lost stays lost: nothing is
interpolated across a tracker loss. Where the nearest earlier source frame is older than
`GAP_FACTOR` source periods (the source has a hole in time, not filled with lost frames), the
output frame is marked lost (tracked False, NaN values, zero confidence, objects FLAG_LOST).

Output frames are numbered at the nominal rate, like CAD-120's (frame f at (f - 1) / rate from
the first stamp), and stamped on that grid. Ground-truth segments are renumbered to the output
frames whose chosen source frame they cover; a segment shorter than an output period may cover
none and is dropped (counted in the session's notes). A session already at the rate is returned
as it is (the same object), so CAD-120 at 14 Hz comes out byte-identical.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from schemas.messages import FLAG_LOST
from stages.session import SegmentLabel, Session

JITTER = 0.25  # source periods a stamp may run late and still count as "at or before"
GAP_FACTOR = 1.5  # a chosen source frame older than this many source periods: the frame is lost
RATE_TOLERANCE = 1e-6  # relative; a session this close to the rate is already at it


def at_rate(session: Session, rate_hz: float) -> bool:
    return abs(session.info.rate_hz - rate_hz) <= RATE_TOLERANCE * rate_hz


def resample_session(session: Session, rate_hz: float) -> Session:
    """`session` at `rate_hz` (see the module docstring); unchanged when already at it."""
    if rate_hz <= 0:
        raise ValueError(f"rate_hz must be positive, got {rate_hz}")
    if at_rate(session, rate_hz) or session.n_frames == 0:
        return session
    stamps = session.stamps_ns
    source_period_ns = 1e9 / session.info.rate_hz
    n_out = int(np.floor((stamps[-1] - stamps[0]) * rate_hz / 1e9 + 1e-9)) + 1
    grid = stamps[0] + np.rint(np.arange(n_out) * 1e9 / rate_hz).astype(np.int64)
    chosen = np.searchsorted(stamps, grid + int(JITTER * source_period_ns), side="right") - 1
    chosen = np.maximum(chosen, 0)
    lost = grid - stamps[chosen] > GAP_FACTOR * source_period_ns
    arrays = session.frame_arrays(chosen)
    if lost.any():
        arrays["tracked"][lost] = False
        for name in (
            "joint_positions",
            "joint_orientations",
            "object_boxes",
            "object_transforms",
            "object_centroids",
            "object_extents",
        ):
            arrays[name][lost] = np.nan
        for name in ("joint_confidence", "orientation_confidence"):
            arrays[name][lost] = 0.0
        arrays["object_flags"][lost] = FLAG_LOST
    ground_truth, dropped = session.ground_truth, 0
    if ground_truth is not None:
        segments = segments_over(ground_truth.segments, session.frames[chosen])
        dropped = len(ground_truth.segments) - len(segments)
        ground_truth = replace(ground_truth, segments=segments)
    note = (
        f"resampled from {session.info.rate_hz:.3f} Hz to {rate_hz:g} Hz by latest-earlier frame: "
        f"{session.n_frames} -> {n_out} frames, {int(lost.sum())} marked lost where the source had no frame, "
        f"{dropped} ground-truth segments shorter than a frame dropped"
    )
    out = Session(
        info=replace(session.info, rate_hz=float(rate_hz), notes=(*session.info.notes, note)),
        frames=np.arange(1, n_out + 1, dtype=np.int64),
        stamps_ns=grid,
        ground_truth=ground_truth,
        extra={**session.extra, "source_frames": session.frames[chosen]},
        **arrays,
    )
    out.validate()
    return out


def segments_over(
    segments: tuple[SegmentLabel, ...] | list[SegmentLabel], source_frames: np.ndarray
) -> tuple[SegmentLabel, ...]:
    """Each segment over the output frames (1-based) whose source frame number it covers.

    `source_frames` (M,) holds, per output frame, the source frame number it was taken from
    (non-decreasing). Segments covering no output frame are left out.
    """
    if not segments:
        return ()
    bounds = np.array([(s.start_frame, s.end_frame) for s in segments], dtype=np.int64)
    first = np.searchsorted(source_frames, bounds[:, 0], side="left")
    last = np.searchsorted(source_frames, bounds[:, 1], side="right") - 1
    return tuple(
        replace(s, start_frame=int(a) + 1, end_frame=int(b) + 1) for s, a, b in zip(segments, first, last) if b >= a
    )
