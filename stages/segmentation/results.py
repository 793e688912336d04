"""Rows of the segmentation results: predictions (schemas.detection_tables.PREDICTIONS_SCHEMA) and
the frame-level metrics of Table 1 rows 6-9 (METRICS_SCHEMA).

Predictions keep the table's meaning, one row per labelled node: per predicted segment its
sub-activity and each object's affordance, and one activity row per session. A predicted
segment's `truth` is the ground-truth label of most of its frames (null where no frame of it has
ground truth); it is for reading, not for scoring: the metrics are computed per frame, since
predicted and true segments do not correspond one to one.

Metrics per fold and segmentation: sub-activity and affordance (each object in each frame) at
frame level, the activity per session, and for target 'segmentation' the boundary precision,
recall and F1 (tolerance 5 frames, counts pooled over the fold's sessions) and the mean segments
ratio (predicted over true count per session).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from schemas.detection_tables import PREDICTIONS_SCHEMA
from schemas.vocab import ACTIVITIES, AFFORDANCE_INDEX, AFFORDANCES, SUB_ACTIVITIES, SUB_ACTIVITY_INDEX
from stages.evaluation.metrics import BoundaryScores, boundary_scores, classification_scores, segments_ratio
from stages.segmentation.vote import labeling_arrays
from stages.segments import UNLABELLED, Segment, labels_from_segments
from stages.session import Labeling

PREDICTION_COLUMNS = tuple(PREDICTIONS_SCHEMA.names)
METRIC_COLUMNS = ("method", "task", "target", "segmentation", "fold", "subject", "horizon_s", "metric", "value", "n")


@dataclass(frozen=True)
class TruthFrames:
    """A session's ground truth as labelled segments (source frame numbers)."""

    segments: list[Segment]
    labels: np.ndarray  # (S, 1 + K) sub-activity index, then each object's affordance index
    activity: str

    def per_frame(self, n_frames: int) -> np.ndarray:
        """(n_frames, 1 + K) labels of frames 1..n_frames, UNLABELLED outside the truth."""
        return labels_from_segments(self.segments, self.labels, n_frames)


def truth_of(labeling: Labeling, activity: str) -> TruthFrames:
    segments, labels = labeling_arrays(labeling)
    return TruthFrames(segments, labels, activity)


def majority_truth(segments: Sequence[Segment], truth_frames: np.ndarray) -> np.ndarray:
    """(S, 1 + K) the most frequent true label of each segment's frames per column, UNLABELLED
    where none of its frames has one (ties: the lower label index)."""
    out = np.full((len(segments), truth_frames.shape[1]), UNLABELLED, dtype=np.int64)
    for t, (a, b) in enumerate(segments):
        inside = truth_frames[a - 1 : b]
        for c in range(inside.shape[1]):
            known = inside[:, c][inside[:, c] >= 0]
            if len(known):
                out[t, c] = int(np.bincount(known).argmax())
    return out


def prediction_rows(
    session_id: str,
    subject: str,
    fold: str,
    object_ids: Sequence[int],
    labelings: Sequence[Labeling],
    truth: TruthFrames | None,
) -> dict[str, list]:
    """Predictions columns of one session's segmentation results (method 'full')."""
    cols: dict[str, list] = {name: [] for name in PREDICTION_COLUMNS}

    def add(
        segmentation: str,
        target: str,
        segment: int,
        object_id: int,
        start: int,
        end: int,
        predicted: str,
        true: str | None,
    ) -> None:
        values = (
            session_id,
            subject,
            fold,
            "full",
            segmentation,
            target,
            segment,
            object_id,
            start,
            end,
            predicted,
            true,
            float("nan"),
            "vote",
        )
        for name, value in zip(PREDICTION_COLUMNS, values):
            cols[name].append(value)

    for labeling in labelings:
        segments, _ = labeling_arrays(labeling)
        last = segments[-1][1]
        n_frames = max(last, truth.segments[-1][1]) if truth is not None else last
        true = majority_truth(segments, truth.per_frame(n_frames)) if truth is not None else None
        for t, seg in enumerate(labeling.segments):
            row = true[t] if true is not None else None
            sub = SUB_ACTIVITIES[row[0]] if row is not None and row[0] >= 0 else None
            add(labeling.segmentation, "sub_activity", t, -1, seg.start_frame, seg.end_frame, seg.sub_activity, sub)
            for i, (object_id, affordance) in enumerate(zip(object_ids, seg.affordances)):
                aff = AFFORDANCES[row[1 + i]] if row is not None and row[1 + i] >= 0 else None
                add(labeling.segmentation, "affordance", t, object_id, seg.start_frame, seg.end_frame, affordance, aff)
        add(
            labeling.segmentation,
            "activity",
            -1,
            -1,
            segments[0][0],
            last,
            labeling.activity,
            (truth.activity or None) if truth else None,
        )
    return cols


def predicted_segmentations(
    predictions: dict[str, dict[str, list[dict]]], session_id: str, object_ids: Sequence[int]
) -> dict[str, tuple]:
    """{segmentation: (segments, labels (S, 1 + K), activity)} of one session from prediction rows
    grouped {session id: {segmentation: [row dicts]}} (the inverse of `prediction_rows`)."""
    column = {object_id: 1 + i for i, object_id in enumerate(object_ids)}
    out: dict[str, tuple] = {}
    rows = predictions.get(session_id, {})
    for segmentation, items in sorted(rows.items()):
        n_segments = 1 + max(r["segment"] for r in items)
        segments = [None] * n_segments
        labels = np.zeros((n_segments, 1 + len(object_ids)), dtype=np.int64)
        activity = ""
        for r in items:
            if r["target"] == "activity":
                activity = r["predicted"]
            elif r["target"] == "sub_activity":
                segments[r["segment"]] = (r["start_frame"], r["end_frame"])
                labels[r["segment"], 0] = SUB_ACTIVITY_INDEX[r["predicted"]]
            else:
                labels[r["segment"], column[r["object_id"]]] = AFFORDANCE_INDEX[r["predicted"]]
        out[segmentation] = (segments, labels, activity)
    return out


@dataclass
class FoldAccumulator:
    """Frame labels, activities and boundary counts of one segmentation over a fold's sessions."""

    sub_truth: list[np.ndarray]
    sub_pred: list[np.ndarray]
    aff_truth: list[np.ndarray]
    aff_pred: list[np.ndarray]
    activity_truth: list[int]
    activity_pred: list[int]
    boundaries: BoundaryScores
    ratios: list[float]

    @classmethod
    def empty(cls) -> FoldAccumulator:
        return cls([], [], [], [], [], [], BoundaryScores(0, 0, 0), [])

    def add(self, segments: list[Segment], labels: np.ndarray, activity: str, truth: TruthFrames) -> None:
        n_frames = max(segments[-1][1], truth.segments[-1][1])
        predicted = labels_from_segments(segments, labels, n_frames)
        true = truth.per_frame(n_frames)
        scored = (true[:, 0] >= 0) & (predicted[:, 0] >= 0)
        self.sub_truth.append(true[scored, 0])
        self.sub_pred.append(predicted[scored, 0])
        self.aff_truth.append(true[scored, 1:].ravel())
        self.aff_pred.append(predicted[scored, 1:].ravel())
        if truth.activity:
            self.activity_truth.append(ACTIVITIES.index(truth.activity))
            self.activity_pred.append(ACTIVITIES.index(activity))
        self.boundaries = self.boundaries + boundary_scores(segments, truth.segments)
        self.ratios.append(segments_ratio(segments, truth.segments))


def fold_metric_rows(accumulators: dict[str, FoldAccumulator], fold: str, subject: str) -> dict[str, list]:
    """Metrics columns (METRICS_SCHEMA) of every segmentation of one fold."""
    cols: dict[str, list] = {name: [] for name in METRIC_COLUMNS}

    def add(target: str, segmentation: str, metric: str, value: float, n: int) -> None:
        for name, v in zip(
            METRIC_COLUMNS,
            ("full", "detection", target, segmentation, fold, subject, None, metric, float(value), int(n)),
        ):
            cols[name].append(v)

    for segmentation, acc in accumulators.items():
        for target, truth, predicted, n_classes in (
            ("sub_activity", acc.sub_truth, acc.sub_pred, len(SUB_ACTIVITIES)),
            ("affordance", acc.aff_truth, acc.aff_pred, len(AFFORDANCES)),
            (
                "activity",
                [np.asarray(acc.activity_truth, dtype=np.int64)],
                [np.asarray(acc.activity_pred, dtype=np.int64)],
                len(ACTIVITIES),
            ),
        ):
            t, p = np.concatenate(truth), np.concatenate(predicted)
            if len(t) == 0:
                continue
            for metric, value in classification_scores(t, p, n_classes).as_dict().items():
                add(target, segmentation, metric, value, len(t))
        b = acc.boundaries
        add("segmentation", segmentation, "boundary_precision", b.precision, b.n_predicted)
        add("segmentation", segmentation, "boundary_recall", b.recall, b.n_true)
        add("segmentation", segmentation, "boundary_f1", b.f1, b.n_true)
        add("segmentation", segmentation, "segments_ratio", float(np.mean(acc.ratios)), len(acc.ratios))
    return cols


def truth_rows(session_id: str, object_ids: Sequence[int], truth: TruthFrames) -> dict[str, list]:
    """The columns of schemas.detection_tables.TRUTH_SCHEMA: one row per ground-truth segment
    (labels: the sub-activity index, then each object's affordance index)."""
    n = len(truth.segments)
    return {
        "session_id": [session_id] * n,
        "activity": [truth.activity] * n,
        "segment": list(range(n)),
        "start_frame": [int(a) for a, _ in truth.segments],
        "end_frame": [int(b) for _, b in truth.segments],
        "labels": [[int(x) for x in row] for row in truth.labels],
        "object_ids": [[int(i) for i in object_ids]] * n,
    }


def truths_from_rows(cols: dict[str, list]) -> dict[str, tuple[list[int], TruthFrames]]:
    """{session id: (object ids, ground truth)} from the columns of `truth_rows` (rows of one
    session in segment order)."""
    out: dict[str, tuple[list[int], TruthFrames]] = {}
    order = sorted(range(len(cols["session_id"])), key=lambda i: (cols["session_id"][i], cols["segment"][i]))
    grouped: dict[str, list[int]] = {}
    for i in order:
        grouped.setdefault(cols["session_id"][i], []).append(i)
    for session_id, rows in grouped.items():
        segments = [(cols["start_frame"][i], cols["end_frame"][i]) for i in rows]
        labels = np.array([cols["labels"][i] for i in rows], dtype=np.int64)
        out[session_id] = (list(cols["object_ids"][rows[0]]), TruthFrames(segments, labels, cols["activity"][rows[0]]))
    return out
