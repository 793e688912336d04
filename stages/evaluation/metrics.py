"""The paper's evaluation metrics (section 8) and segmentation quality, over plain label arrays.

Labels (single-label classification):
- confusion matrix: rows are the truth, columns the prediction; truth < 0 marks an unlabelled
  item (e.g. a frame outside the ground truth's labelled range) and is ignored.
- micro P/R: with one label per item micro precision = micro recall = accuracy.
- macro precision, recall, F1: the mean over the classes present in the truth or in the
  prediction (the union); a class never predicted has precision 0, a class absent from the truth
  has recall 0, and F1 is the mean of the per-class F1 = 2PR / (P + R) (0 when P + R = 0), not
  the harmonic mean of macro P and macro R.
- mean and standard error over folds: sample standard deviation (ddof = 1) / sqrt(folds).

Segmentation quality:
- boundaries are the start frames of all segments but the first; a predicted boundary matches a
  true one within `tolerance` frames, one-to-one (maximum matching, found greedily in frame
  order, which is optimal for points on a line). Only predicted boundaries inside the truth's
  labelled span (after its first start, up to its last end) are judged: frames outside it have
  no truth. No predicted boundary gives precision 1, no true boundary gives recall 1.
- segments ratio: number of predicted segments over number of true segments.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from stages.segments import Segment, boundaries_of, labels_from_segments

BOUNDARY_TOLERANCE_FRAMES = 5


def confusion_matrix(truth: np.ndarray, predicted: np.ndarray, n_classes: int) -> np.ndarray:
    """(n_classes, n_classes) int64 counts [true class, predicted class]; items with truth < 0 skipped."""
    truth = np.asarray(truth, dtype=np.int64).ravel()
    predicted = np.asarray(predicted, dtype=np.int64).ravel()
    if truth.shape != predicted.shape:
        raise ValueError(f"{truth.size} true labels but {predicted.size} predicted")
    labelled = truth >= 0
    truth, predicted = truth[labelled], predicted[labelled]
    if np.any(truth >= n_classes) or np.any((predicted < 0) | (predicted >= n_classes)):
        raise ValueError(f"labels must lie in 0..{n_classes - 1}")
    return np.bincount(truth * n_classes + predicted, minlength=n_classes * n_classes).reshape(n_classes, n_classes)


@dataclass(frozen=True)
class ClassificationScores:
    micro_pr: float
    macro_precision: float
    macro_recall: float
    macro_f1: float
    n: int  # labelled items counted
    classes: tuple[int, ...]  # the classes the macro averages ran over

    def as_dict(self) -> dict[str, float]:
        """Metric name -> value, with the names of the metrics table."""
        return {
            "micro_pr": self.micro_pr,
            "macro_precision": self.macro_precision,
            "macro_recall": self.macro_recall,
            "macro_f1": self.macro_f1,
        }


def scores_from_confusion(confusion: np.ndarray) -> ClassificationScores:
    """Micro and macro scores of a confusion matrix (conventions in the module docstring)."""
    confusion = np.asarray(confusion, dtype=np.int64)
    total = int(confusion.sum())
    if total == 0:
        return ClassificationScores(math.nan, math.nan, math.nan, math.nan, 0, ())
    hits = np.diag(confusion).astype(float)
    true_counts = confusion.sum(axis=1)
    predicted_counts = confusion.sum(axis=0)
    used = np.flatnonzero((true_counts > 0) | (predicted_counts > 0))
    precision = np.divide(hits, predicted_counts, out=np.zeros_like(hits), where=predicted_counts > 0)[used]
    recall = np.divide(hits, true_counts, out=np.zeros_like(hits), where=true_counts > 0)[used]
    denominator = precision + recall
    f1 = np.divide(2 * precision * recall, denominator, out=np.zeros_like(denominator), where=denominator > 0)
    return ClassificationScores(
        micro_pr=float(hits.sum() / total),
        macro_precision=float(precision.mean()),
        macro_recall=float(recall.mean()),
        macro_f1=float(f1.mean()),
        n=total,
        classes=tuple(int(c) for c in used),
    )


def classification_scores(truth: np.ndarray, predicted: np.ndarray, n_classes: int) -> ClassificationScores:
    return scores_from_confusion(confusion_matrix(truth, predicted, n_classes))


def frame_level_scores(
    predicted_frames: np.ndarray,
    true_segments: Sequence[Segment],
    true_labels: Sequence[int] | np.ndarray,
    n_classes: int,
) -> ClassificationScores:
    """Scores of a per-frame predicted labeling (n_frames,) against labelled ground-truth
    segments; frames outside the ground truth's segments are not counted."""
    truth = labels_from_segments(true_segments, true_labels, len(predicted_frames))
    return classification_scores(truth, predicted_frames, n_classes)


def mean_and_stderr(values: Sequence[float] | np.ndarray) -> tuple[float, float]:
    """Mean and standard error of the mean (NaN standard error for fewer than two values)."""
    values = np.asarray(values, dtype=float)
    if values.size == 0:
        raise ValueError("no values to average")
    if values.size < 2:
        return float(values.mean()), math.nan
    return float(values.mean()), float(values.std(ddof=1) / math.sqrt(values.size))


@dataclass(frozen=True)
class BoundaryScores:
    """Boundary matching counts; add them to pool sessions before taking the ratios."""

    matched: int
    n_predicted: int
    n_true: int

    def __add__(self, other: BoundaryScores) -> BoundaryScores:
        return BoundaryScores(
            self.matched + other.matched, self.n_predicted + other.n_predicted, self.n_true + other.n_true
        )

    @property
    def precision(self) -> float:
        return self.matched / self.n_predicted if self.n_predicted else 1.0

    @property
    def recall(self) -> float:
        return self.matched / self.n_true if self.n_true else 1.0

    @property
    def f1(self) -> float:
        p, r = self.precision, self.recall
        return 2 * p * r / (p + r) if p + r > 0 else 0.0


def matched_boundaries(predicted: np.ndarray, true: np.ndarray, tolerance: int) -> int:
    """Size of a maximum one-to-one matching of boundaries at most `tolerance` frames apart."""
    predicted, true = np.sort(predicted), np.sort(true)
    i = j = matched = 0
    while i < len(predicted) and j < len(true):
        if abs(int(predicted[i]) - int(true[j])) <= tolerance:
            matched, i, j = matched + 1, i + 1, j + 1
        elif predicted[i] < true[j]:
            i += 1
        else:
            j += 1
    return matched


def boundary_scores(
    predicted_segments: Sequence[Segment],
    true_segments: Sequence[Segment],
    tolerance: int = BOUNDARY_TOLERANCE_FRAMES,
) -> BoundaryScores:
    """Boundary precision/recall counts of a predicted segmentation against the truth."""
    if len(true_segments) == 0:
        raise ValueError("boundary_scores: the ground truth has no segments")
    true = boundaries_of(true_segments)
    predicted = boundaries_of(predicted_segments)
    span_start, span_end = true_segments[0][0], true_segments[-1][1]
    predicted = predicted[(predicted > span_start) & (predicted <= span_end)]
    return BoundaryScores(matched_boundaries(predicted, true, tolerance), len(predicted), len(true))


def segments_ratio(predicted_segments: Sequence[Segment], true_segments: Sequence[Segment]) -> float:
    """Number of predicted segments over number of true segments."""
    return len(predicted_segments) / len(true_segments)
