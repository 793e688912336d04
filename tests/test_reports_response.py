"""The report's "Reactive response" section from response metrics rows, by known values."""

from __future__ import annotations

import duckdb

from reports.catalog_data import DataFacts
from reports.response_table import response_markdown

ROWS = [
    ("pour", "markov", "success_rate", 0.9, 40),
    ("pour", "markov", "false_negative_rate", 0.075, 40),
    ("pour", "markov", "false_positive_rate", 0.025, 40),
    ("pour", "always_pour", "success_rate", 0.6, 40),
    ("pour", "always_pour", "false_negative_rate", 0.0, 40),
    ("pour", "always_pour", "false_positive_rate", 0.4, 40),
    ("door", "markov", "success_rate", 0.75, 8),
    ("door", "markov", "false_negative_rate", 0.125, 8),
    ("door", "markov", "false_positive_rate", 0.125, 8),
    ("door", "markov", "opened_in_time_rate", 2 / 3, 3),
    ("door", "markov", "median_lead_time_s", 1.25, 2),
]


def catalog(rows: list[tuple]) -> duckdb.DuckDBPyConnection:
    con = duckdb.connect()
    con.execute(
        "create table metrics (target varchar, method varchar, task varchar, metric varchar, value double, n int)"
    )
    if rows:
        con.executemany("insert into metrics values (?, ?, 'response', ?, ?, ?)", rows)
    return con


def test_each_kind_and_policy_beside_the_papers_pour_row() -> None:
    table = response_markdown(catalog(ROWS), DataFacts(sessions=10, simulated_sessions=10, folds=(), run_id=1))
    assert table is not None
    lines = table.splitlines()
    assert lines[2] == "| pour | Markov (baseline) | ours (simulated) | 40 | 90.0 | 7.5 | 2.5 | – | – |"
    assert lines[3] == "| pour | always pour (baseline) | ours (simulated) | 40 | 60.0 | 0.0 | 40.0 | – | – |"
    assert lines[4] == "| pour | ATCRF on the PR2 | published | 40 | 85.0 | 7.5 | 7.5 | – | – |"  # 6 failures, 3 FN
    assert lines[5] == "| door | Markov (baseline) | ours (simulated) | 8 | 75.0 | 12.5 | 12.5 | 66.7 | 1.25 |"


def test_no_response_metrics_no_section() -> None:
    con = catalog([])
    con.execute("insert into metrics values ('sub_activity', 'full', 'detection', 'micro_pr', 0.8, 10)")
    assert response_markdown(con, DataFacts(sessions=1, simulated_sessions=1, folds=(), run_id=1)) is None
