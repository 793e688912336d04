"""The published figures transcribed in reports.paper_values: cells checked against the papers'
printed values (../shared/PAPER_RESULTS.md), every table complete, every figure placed once."""

from __future__ import annotations

import pytest

from reports.paper_values import (
    PAPER_VALUES,
    ROBOT_EXPERIMENT,
    SOURCES,
    SRNN_NEXT_SEGMENT,
    TABLE1,
    TABLE1_ROWS,
    TABLE2,
    TABLE2_ROWS,
    TABLE3,
    TABLE3_ROWS,
    find_value,
    rows_of,
)


@pytest.mark.parametrize(
    ("values", "place", "text"),
    [
        (TABLE1, ("ground_truth", "full", "affordance", "micro_pr"), "93.9 ± 0.4"),
        (TABLE1, ("ground_truth", "max_class", "affordance", "macro_recall"), "8.3 ± 0.0"),
        (TABLE1, ("ground_truth", "additive", "activity", "macro_recall"), "90.0 ± 3.9"),
        (TABLE1, ("dp_moves", "full", "sub_activity", "macro_recall"), "61.5 ± 4.5"),
        (TABLE1, ("combined", "full", "activity", "micro_pr"), "83.1 ± 3.0"),
        (TABLE2, ("heuristic", "nn_exemplar", "affordance", "top3", 3.0), "60.9 ± 1.1"),
        (TABLE2, ("heuristic", "co_occurrence", "sub_activity", "top3", 3.0), "34.6 ± 2.8"),
        (TABLE2, ("heuristic", "atcrf_discrete", "sub_activity", "micro_pr", 3.0), "34.3 ± 0.8"),
        (TABLE2, ("dp_moves", "full", "affordance", "macro_f1", 3.0), "41.4 ± 1.5"),
        (TABLE2, ("dp_moves", "full", "sub_activity", "top3", 1.0), "84.1"),
        (TABLE2, ("dp_moves", "full", "sub_activity", "top3", 10.0), "62.2"),
        (TABLE3, ("ground_truth", "kgs_online", "affordance", "macro_precision"), "80.7 ± 2.8"),
        (TABLE3, ("ground_truth", "atcrf", "sub_activity", "micro_pr"), "84.7 ± 1.4"),
        (SRNN_NEXT_SEGMENT, ("ground_truth", "srnn_multitask", "sub_activity", "macro_f1"), "65.6"),
        (SRNN_NEXT_SEGMENT, ("ground_truth", "srnn_multitask", "affordance", "macro_f1"), "80.9"),
    ],
)
def test_cells_read_in_the_papers(values, place, text):
    value = find_value(values, *place)
    assert value is not None and value.text() == text


def test_each_table_in_full_rows_in_the_papers_order():
    assert [r for _, _, r, _ in TABLE1_ROWS] == [
        "chance",
        "max class",
        "KGS",
        "full model (all features)",
        "only additive features",
        "DP seg.",
        "DP seg. + moves",
        "heuristic seg. (KGS)",
        "DP seg. + moves + heuristic seg.",
    ]
    assert len(TABLE1) == 9 * 9 and len(TABLE2_ROWS) == 6 and len(TABLE3) == 4 * 6
    assert rows_of(TABLE2, 3.0)[-1] == ("dp_moves", "full") and rows_of(TABLE2, 1.0) == [("dp_moves", "full")]
    # the abstract's 3 s figure is Table 2's full row
    assert find_value(TABLE2, "dp_moves", "full", "sub_activity", "top3", 3.0).percent == 74.4
    assert [r for _, _, r, _ in TABLE3_ROWS] == ["chance", "KGS online", "ATCRF-discrete", "ATCRF"]


def test_every_figure_has_its_place_once_and_a_known_paper():
    places = [(v.task, v.segmentation, v.method, v.target, v.metric, v.horizon_s) for v in PAPER_VALUES]
    assert len(places) == len(set(places))
    assert {v.source for v in PAPER_VALUES} == set(SOURCES)
    assert all(v.row and v.table for v in PAPER_VALUES)
    assert all(0.0 <= v.percent <= 100.0 for v in PAPER_VALUES)


def test_robot_experiment_figures_agree():
    robot = ROBOT_EXPERIMENT
    assert robot.tasks * robot.instructions_per_task == robot.decisions == 40
    assert 100.0 * (robot.decisions - robot.failures) / robot.decisions == robot.success_percent == 85.0
    assert robot.false_negatives == 3 and "section 8.4" in robot.source


def test_a_row_with_a_missing_figure_is_refused():
    from reports.paper_values import TABLE2_COLUMNS, _table

    with pytest.raises(ValueError, match="'short': 1 figures for 6 columns"):
        _table("Table 2", "anticipation", TABLE2_COLUMNS, (("heuristic", "chance", "short", ((1.0, 0.1),)),))
