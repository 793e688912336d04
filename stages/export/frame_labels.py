"""A labeling (segments) spread over frames: which sub-activity and affordances hold at each frame.

Visual outputs show "the current label" per frame; computing it once as index arrays over all
frames keeps the per-frame writers free of searching.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from schemas.vocab import AFFORDANCE_INDEX, SUB_ACTIVITIES, SUB_ACTIVITY_INDEX
from stages.session import Labeling, Session

GROUND_TRUTH = "ground_truth"
NO_LABEL = "-"  # shown for a frame no segment covers


def labeling_name(labeling: Labeling) -> str:
    """`ground_truth`, or `<method>/<segmentation>` for a detected labeling."""
    if labeling.method == GROUND_TRUTH:
        return GROUND_TRUTH
    return f"{labeling.method}/{labeling.segmentation}"


def labeling_problem(labeling: Labeling, session: Session) -> str | None:
    """Why `labeling` cannot describe `session` (objects, vocabulary, frame ranges), or None."""
    if tuple(labeling.object_ids) != tuple(session.info.object_ids):
        return (
            f"labeling {labeling_name(labeling)} names objects {list(labeling.object_ids)}, "
            f"the session has {list(session.info.object_ids)}"
        )
    for i, s in enumerate(labeling.segments):
        where = f"labeling {labeling_name(labeling)} segment {i}"
        if s.sub_activity not in SUB_ACTIVITY_INDEX:
            return f"{where}: unknown sub-activity {s.sub_activity!r}"
        if len(s.affordances) != session.n_objects:
            return f"{where}: {len(s.affordances)} affordances for {session.n_objects} objects"
        unknown = [a for a in s.affordances if a not in AFFORDANCE_INDEX]
        if unknown:
            return f"{where}: unknown affordance {unknown[0]!r}"
        if s.end_frame < s.start_frame:
            return f"{where}: ends (frame {s.end_frame}) before it starts (frame {s.start_frame})"
        if i and s.start_frame <= labeling.segments[i - 1].end_frame:
            return f"{where}: starts at frame {s.start_frame}, inside the previous segment"
    return None


@dataclass(frozen=True)
class FrameLabels:
    """Per-frame label indices of one labeling; -1 where no segment covers the frame."""

    name: str
    segment: np.ndarray  # (N,) int64 index into labeling.segments
    sub_activity: np.ndarray  # (N,) int64 index into SUB_ACTIVITIES
    affordances: np.ndarray  # (N, K) int64 index into AFFORDANCES


def frame_labels(labeling: Labeling, frames: np.ndarray, n_objects: int) -> FrameLabels:
    """Spread `labeling` (checked by labeling_problem) over the 1-based frame numbers `frames`."""
    frames = np.asarray(frames, dtype=np.int64)
    n = frames.shape[0]
    if not labeling.segments:
        return FrameLabels(labeling_name(labeling), np.full(n, -1), np.full(n, -1), np.full((n, n_objects), -1))
    starts = np.array([s.start_frame for s in labeling.segments], dtype=np.int64)
    ends = np.array([s.end_frame for s in labeling.segments], dtype=np.int64)
    sub = np.array([SUB_ACTIVITY_INDEX[s.sub_activity] for s in labeling.segments], dtype=np.int64)
    aff = np.array([[AFFORDANCE_INDEX[a] for a in s.affordances] for s in labeling.segments], dtype=np.int64)
    aff = aff.reshape(len(starts), n_objects)
    seg = np.clip(np.searchsorted(starts, frames, side="right") - 1, 0, None)
    covered = (frames >= starts[seg]) & (frames <= ends[seg])
    return FrameLabels(
        name=labeling_name(labeling),
        segment=np.where(covered, seg, -1),
        sub_activity=np.where(covered, sub[seg], -1),
        affordances=np.where(covered[:, None], aff[seg], -1),
    )


def current_label_text(labels: list[FrameLabels], n: int, separator: str = "\n") -> np.ndarray:
    """(n,) per-frame text with one `<labeling>: <sub-activity>` line per labeling."""
    if not labels:
        return np.full(n, "no labels", dtype=object)
    names = np.array([*SUB_ACTIVITIES, NO_LABEL], dtype=object)  # index -1 picks NO_LABEL
    text = f"{labels[0].name}: " + names[labels[0].sub_activity]
    for fl in labels[1:]:
        text = text + f"{separator}{fl.name}: " + names[fl.sub_activity]
    return text
