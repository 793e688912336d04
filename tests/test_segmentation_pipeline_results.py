"""Rows and metrics of the segmentation results: predictions read back as written, majority truth
per predicted segment, frame-level metrics and boundary scores against hand-made truth."""

from __future__ import annotations

import numpy as np
import pytest

from schemas.vocab import AFFORDANCES, SUB_ACTIVITIES
from stages.segmentation.results import (
    FoldAccumulator,
    TruthFrames,
    fold_metric_rows,
    majority_truth,
    predicted_segmentations,
    prediction_rows,
    truth_rows,
    truths_from_rows,
)
from stages.session import Labeling, SegmentLabel

OBJECT_IDS = (4, 7)
TRUTH = TruthFrames([(1, 10), (11, 30), (31, 40)], np.array([[0, 1, 2], [3, 1, 4], [5, 0, 0]]), "making_cereal")


def labeling(segments, labels, segmentation: str) -> Labeling:
    rows = tuple(
        SegmentLabel(a, b, SUB_ACTIVITIES[r[0]], tuple(AFFORDANCES[x] for x in r[1:]))
        for (a, b), r in zip(segments, labels)
    )
    return Labeling("full", segmentation, "making_cereal", OBJECT_IDS, rows)


def grouped(cols: dict[str, list]) -> dict[str, dict[str, list[dict]]]:
    out: dict[str, dict[str, list[dict]]] = {}
    for row in (dict(zip(cols, values)) for values in zip(*cols.values())):
        out.setdefault(row["session_id"], {}).setdefault(row["segmentation"], []).append(row)
    return out


def test_predictions_read_back_with_majority_truth() -> None:
    segments = [(1, 12), (13, 40)]
    labels = np.array([[0, 1, 2], [3, 1, 4]])
    cols = prediction_rows("s1", "Subject1", "1", OBJECT_IDS, [labeling(segments, labels, "dp")], TRUTH)
    assert len(cols["session_id"]) == 2 * (1 + len(OBJECT_IDS)) + 1
    # frames 13..40: 18 of sub-activity 3, 10 of 5
    assert [t for t, target in zip(cols["truth"], cols["target"]) if target == "sub_activity"] == [
        SUB_ACTIVITIES[0],
        SUB_ACTIVITIES[3],
    ]
    back_segments, back_labels, activity = predicted_segmentations(grouped(cols), "s1", OBJECT_IDS)["dp"]
    assert back_segments == segments and activity == "making_cereal"
    np.testing.assert_array_equal(back_labels, labels)


def test_majority_truth_leaves_uncovered_segments_unlabelled() -> None:
    frames = TRUTH.per_frame(50)
    np.testing.assert_array_equal(
        majority_truth([(1, 10), (11, 45), (46, 50)], frames), [[0, 1, 2], [3, 1, 4], [-1, -1, -1]]
    )


def test_truth_rows_round_trip() -> None:
    object_ids, back = truths_from_rows(truth_rows("s1", OBJECT_IDS, TRUTH))["s1"]
    assert object_ids == list(OBJECT_IDS) and back.segments == TRUTH.segments and back.activity == TRUTH.activity
    np.testing.assert_array_equal(back.labels, TRUTH.labels)


def test_metrics_of_a_perfect_and_of_a_coarse_segmentation() -> None:
    perfect, coarse = FoldAccumulator.empty(), FoldAccumulator.empty()
    perfect.add(TRUTH.segments, TRUTH.labels, "making_cereal", TRUTH)
    coarse.add([(1, 40)], TRUTH.labels[1:2], "making_cereal", TRUTH)
    cols = fold_metric_rows({"dp": perfect, "heuristic": coarse}, "1", "Subject1")
    value = {(s, t, m): v for s, t, m, v in zip(cols["segmentation"], cols["target"], cols["metric"], cols["value"])}
    assert value[("dp", "sub_activity", "micro_pr")] == 1.0 and value[("dp", "segmentation", "boundary_f1")] == 1.0
    assert value[("heuristic", "sub_activity", "micro_pr")] == pytest.approx(20 / 40)
    assert value[("heuristic", "segmentation", "segments_ratio")] == pytest.approx(1 / 3)
    assert value[("heuristic", "segmentation", "boundary_recall")] == 0.0
