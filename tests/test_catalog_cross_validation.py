"""The cross-validation's summaries leave out the evaluation-only folds (fold-robot, fold-unknown)."""

from __future__ import annotations

import duckdb
import pytest

from catalog.queries import NAMED_QUERIES
from schemas.vocab import UNKNOWN_SUBJECT


def test_metrics_summary_averages_the_cross_validation_folds_only() -> None:
    con = duckdb.connect()
    con.execute("create table sessions(session_id text, subject text, source text)")
    con.execute(
        "insert into sessions values ('a', 'Subject1', 'simulated'), ('b', 'Subject3', 'simulated'), "
        "('r', 'robot', 'rosbag'), ('m', 'Subject1', 'mcap')"
    )
    con.execute(
        "create table metrics(run_id int, method text, task text, target text, segmentation text, "
        "horizon_s double, metric text, value double, n int, subject text, fold text)"
    )
    for subject, value in (("Subject1", 0.8), ("Subject3", 0.6), ("robot", 0.1), (UNKNOWN_SUBJECT, 0.1)):
        con.execute(
            "insert into metrics values (1, 'full', 'detection', 'sub_activity', 'ground_truth', null, "
            "'micro_pr', ?, 10, ?, ?)",
            [value, subject, subject],
        )
    (row,) = con.execute(NAMED_QUERIES["metrics_summary"]).fetchall()
    names = [d[0] for d in con.description]
    summary = dict(zip(names, row))
    assert summary["folds"] == 2
    assert summary["mean"] == pytest.approx(0.7)
    assert summary["n"] == 20
