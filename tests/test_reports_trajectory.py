"""Fig. 13 from the trajectory_errors view: per method, horizon and progress tenth the mean over
folds of each fold's mean MHD, with its standard error; the PNG titled with the data's label."""

from __future__ import annotations

import math

import duckdb
import pytest
from PIL import Image

from reports.trajectory_figure import trajectory_errors, write_trajectory_figure

ROWS = [  # method, fold, progress, horizon_s, mhd_cm
    ("full_map", "fold-Subject1", 0.05, 3.0, 10.0),
    ("full_map", "fold-Subject1", 0.08, 3.0, 20.0),  # same tenth, same fold: averaged first (15)
    ("full_map", "fold-Subject3", 0.02, 3.0, 25.0),
    ("full_map", "fold-Subject1", 1.0, 3.0, 4.0),  # progress 1 falls in the last tenth
    ("kalman", "fold-Subject1", 0.55, 3.0, 30.0),
    ("kalman", "fold-Subject1", 0.55, 1.0, 6.0),
]


@pytest.fixture
def con():
    connection = duckdb.connect()
    connection.execute(
        "create table trajectory_errors (method varchar, fold varchar, progress double, horizon_s double, "
        "mhd_cm double)"
    )
    connection.executemany("insert into trajectory_errors values (?, ?, ?, ?, ?)", ROWS)
    yield connection
    connection.close()


def test_fold_means_then_mean_and_stderr_over_folds(con) -> None:
    errors = trajectory_errors(con)
    assert errors is not None and errors.methods == ("full_map", "kalman") and errors.horizons_s == (1.0, 3.0)
    full, kalman = 0, 1
    assert errors.mean[full, 1, 0] == pytest.approx(20.0)  # folds 15 and 25
    assert errors.stderr[full, 1, 0] == pytest.approx(5.0)  # sample sd 7.07 / sqrt(2)
    assert errors.mean[full, 1, 9] == 4.0 and math.isnan(errors.stderr[full, 1, 9])
    assert errors.mean[kalman, 0, 5] == 6.0 and errors.mean[kalman, 1, 5] == 30.0
    assert math.isnan(errors.mean[full, 0, 0]) and errors.queries == len(ROWS)


def test_the_png_is_titled_and_labelled(con, tmp_path) -> None:
    path = write_trajectory_figure(trajectory_errors(con), tmp_path, note="simulated data")
    assert Image.open(path).info["Title"] == (
        "Fig. 13: trajectory error (modified Hausdorff distance) against progress\nsimulated data"
    )


def test_no_trajectory_errors_no_figure() -> None:
    connection = duckdb.connect()
    assert trajectory_errors(connection) is None
    connection.execute(
        "create table trajectory_errors (method varchar, fold varchar, progress double, "
        "horizon_s double, mhd_cm double)"
    )
    assert trajectory_errors(connection) is None
