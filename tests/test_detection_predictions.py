"""Predictions rows back to Labelings: one per (method, segmentation), in method order, and clear
errors when the rows do not make whole labelings."""

from __future__ import annotations

import math

import pytest
from predictions_data import prediction_rows_of as rows_of
from predictions_data import predictions_table as table

from stages.detection.predictions import labelings_from_predictions
from stages.errors import InputError
from stages.session import Labeling, SegmentLabel

OBJECTS = (3, 7)


def labeling(method: str, segmentation: str, shift: int = 0) -> Labeling:
    segments = (
        SegmentLabel(1, 20 + shift, "reaching", ("movable", "stationary")),
        SegmentLabel(21 + shift, 50, "moving", ("movable", "reachable")),
    )
    return Labeling(method, segmentation, "stacking_objects", OBJECTS, segments)


def fields(d: Labeling) -> tuple:
    """Everything of `d` but the segment scores (NaN, which never compares equal)."""
    return (
        d.method,
        d.segmentation,
        d.activity,
        d.object_ids,
        [(s.start_frame, s.end_frame, s.sub_activity, s.affordances) for s in d.segments],
    )


def test_rows_become_the_labelings_they_came_from_in_method_order() -> None:
    made = [
        labeling("additive", "ground_truth"),
        labeling("full", "dp", 4),
        labeling("chance", "ground_truth", 2),
        labeling("full", "ground_truth", 1),
    ]
    rows = [r for d in made for r in rows_of("s1", d)] + rows_of("s2", labeling("full", "ground_truth", 9))
    got = labelings_from_predictions(table(rows[::-1]), "s1", OBJECTS)  # row order does not matter
    assert [(d.method, d.segmentation) for d in got] == [
        ("chance", "ground_truth"),
        ("full", "dp"),
        ("full", "ground_truth"),
        ("additive", "ground_truth"),
    ]
    by_name = {(d.method, d.segmentation): d for d in made}
    assert all(fields(d) == fields(by_name[(d.method, d.segmentation)]) for d in got)
    assert all(math.isnan(s.score) for d in got for s in d.segments)  # the table has no per-segment score
    only = labelings_from_predictions(table(rows), "s1", OBJECTS, methods=["additive", "full"])
    assert [(d.method, d.segmentation) for d in only] == [
        ("additive", "ground_truth"),
        ("full", "dp"),
        ("full", "ground_truth"),
    ]
    assert labelings_from_predictions(table(rows), "s3", OBJECTS) == []


@pytest.mark.parametrize(
    "damage, message",
    [
        (
            lambda rows: [
                r for r in rows if not (r["target"] == "affordance" and r["segment"] == 1 and r["object_id"] == 7)
            ],
            "no affordance row for segment 1 object 7",
        ),
        (lambda rows: rows + [dict(rows[1])], "two affordance rows for segment 0 object 3"),
        (
            lambda rows: [r for r in rows if not (r["target"] == "sub_activity" and r["segment"] == 0)],
            r"sub-activity rows for segments \[1\]",
        ),
        (lambda rows: rows + [{**rows[1], "object_id": 9}], "an affordance row for segment 0 object 9"),
        (lambda rows: rows + [dict(rows[-1])], "2 activity rows"),
    ],
)
def test_rows_that_make_no_whole_labeling_are_refused(damage, message) -> None:
    rows = damage(rows_of("s1", labeling("full", "ground_truth")))
    with pytest.raises(InputError, match=f"fold-1.parquet:session s1 full/ground_truth: {message}"):
        labelings_from_predictions(table(rows), "s1", OBJECTS, source="fold-1.parquet")
