"""Confusion matrices (Fig. 8) and per-session timelines (Fig. 9) as PNG from the catalog."""

from __future__ import annotations

import struct

import duckdb
import numpy as np
import pytest
from reports_data import build_fake_catalog

from reports.confusion import DPI, FIGURE_INCHES, confusion_counts, row_normalised, write_confusion_figures
from reports.timeline import choose_sessions, session_strips, write_timelines
from schemas.vocab import AFFORDANCES

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


def png_size(path) -> tuple[int, int]:
    data = path.read_bytes()
    assert data[:8] == PNG_SIGNATURE and data[12:16] == b"IHDR"
    return struct.unpack(">II", data[16:24])


@pytest.fixture
def con(tmp_path):
    connection = duckdb.connect(str(build_fake_catalog(tmp_path)), read_only=True)
    yield connection
    connection.close()


def test_confusion_counts_rows_truth_columns_prediction(con):
    counts = confusion_counts(con, "affordance")
    assert counts.shape == (len(AFFORDANCES), len(AFFORDANCES)) and counts.sum() == 7
    reachable, movable, stationary = (AFFORDANCES.index(a) for a in ("reachable", "movable", "stationary"))
    # the full model misses each session's first affordance (tests.reports_data): reachable twice, stationary once
    assert counts[reachable, reachable] == 1 and counts[reachable, AFFORDANCES.index("pourable")] == 2
    assert counts[stationary, reachable] == 1 and counts[movable, movable] == 2
    shares = row_normalised(counts)
    assert shares[reachable, reachable] == pytest.approx(1 / 3) and np.allclose(
        shares.sum(axis=1)[counts.sum(axis=1) > 0], 1.0
    )


def test_confusion_pngs_per_target_with_the_figure_size(con, tmp_path):
    figures = write_confusion_figures(con, tmp_path)
    assert set(figures) == {"affordance", "sub_activity", "activity"}
    for path in figures.values():
        assert png_size(path) == (int(FIGURE_INCHES[0] * DPI), int(FIGURE_INCHES[1] * DPI))


def test_timeline_strips_ground_truth_then_each_method_and_segmentation(con):
    strips = session_strips(con, "1000000001")
    assert [s.name for s in strips] == [
        "ground truth",
        "chance, ground-truth segmentation",
        "full model, ground-truth segmentation",
        "full model, DP seg.",
    ]
    truth = strips[0]
    assert truth.start_frames.tolist() == [1, 31, 81] and truth.end_frames.tolist() == [30, 80, 120]
    assert truth.labels == ("reaching", "moving", "placing") == strips[2].labels
    assert strips[1].labels != truth.labels


def test_timeline_sessions_default_first_of_each_activity_or_a_glob(con, tmp_path):
    assert choose_sessions(con) == ["1000000002", "1000000001"]  # arranging_objects, picking_objects
    assert choose_sessions(con, "3*") == ["3000000001"]
    assert choose_sessions(con, "9*") == []
    figures = write_timelines(con, tmp_path, choose_sessions(con, "*"))
    assert sorted(figures) == sorted(["1000000001", "1000000002", "3000000001"])
    width, height = png_size(figures["3000000001"])
    assert width == 1000 and height > 100


def test_robot_logs_stay_out_of_the_confusion_matrices_and_folds(tmp_path):
    from reports.catalog_data import data_facts

    connection = duckdb.connect(str(build_fake_catalog(tmp_path, robot=True)), read_only=True)
    try:
        assert (
            connection.execute(
                "select count(*) from predictions where subject = 'robot' and method = 'full'"
            ).fetchone()[0]
            > 0
        )
        assert confusion_counts(connection, "affordance").sum() == 7
        assert data_facts(connection).folds == ("1", "3")
    finally:
        connection.close()
