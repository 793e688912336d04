"""`failed_steps` lists the latest run's failures (with its run id), not every past run's."""

from __future__ import annotations

from catalog.build import build_catalog
from catalog.query import run_query
from pipeline.engine.ledger import Ledger


def record_run(ledger: Ledger, outcomes: list[tuple[str, str, str, str | None]]) -> None:
    run = ledger.start("atcrf run", "serial", 1, "test")
    for step, target, status, error in outcomes:
        run.record(step, target, None, status, 0.0, error)
    failed = sum(status == "failed" for _, _, status, _ in outcomes)
    run.finish("failed" if failed else "finished", {"steps": len(outcomes), "ran": 0, "cached": 0, "failed": failed})


def test_failed_steps_are_the_latest_runs(tmp_path) -> None:
    ledger = Ledger(tmp_path / "runs")
    record_run(ledger, [("convert", "s1", "failed", "s1.txt:3: bad number"), ("convert", "s2", "failed", "no file")])
    record_run(ledger, [("convert", "s1", "ran", None), ("convert", "s2", "failed", "still no file")])
    path = build_catalog(tmp_path / "catalog.duckdb", tmp_path / "results", ledger, tmp_path / "tmp")
    names, rows = run_query(path, "select * from failed_steps")
    assert names == ["run_id", "step", "target", "error"]
    assert rows == [(2, "convert", "s2", "still no file")]
    _, history = run_query(path, "select run_id, target from steps where status = 'failed' order by 1, 2")
    assert history == [(1, "s1"), (1, "s2"), (2, "s2")]  # the ledger's tables keep every run's


def test_no_failures_in_the_latest_run(tmp_path) -> None:
    ledger = Ledger(tmp_path / "runs")
    record_run(ledger, [("convert", "s1", "failed", "bad")])
    record_run(ledger, [("convert", "s1", "ran", None)])
    path = build_catalog(tmp_path / "catalog.duckdb", tmp_path / "results", ledger, tmp_path / "tmp")
    assert run_query(path, "select * from failed_steps")[1] == []
