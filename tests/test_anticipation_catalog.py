"""The anticipation tables in the catalog: views over a results folder laid out as the anticipate
and evaluate_anticipation steps publish it, and the named query for top-3 per subject."""

from __future__ import annotations

import shutil

from test_anticipation_scoring import run_evaluate_anticipation

from catalog.build import build_catalog
from catalog.query import run_query
from pipeline.engine.ledger import Ledger
from pipeline.steps.evaluate_anticipation import STEP
from schemas.files import ANTICIPATIONS_FILE, NEXT_SEGMENT_FILE, OBJECT_ANTICIPATIONS_FILE


def catalog_over_a_results_folder(tmp_path):
    """results/ as the engine would publish one fold: the anticipate step's tables under
    anticipations/, object_anticipations/, next_segment/ (one file per fold), the metrics where
    evaluate_anticipation's publish template puts them."""
    run_evaluate_anticipation(tmp_path)
    results = tmp_path / "results"
    for name, top in (
        (ANTICIPATIONS_FILE, "anticipations"),
        (OBJECT_ANTICIPATIONS_FILE, "object_anticipations"),
        (NEXT_SEGMENT_FILE, "next_segment"),
    ):
        (results / top).mkdir(parents=True)
        shutil.copyfile(tmp_path / "anticipate" / name, results / top / "1.parquet")
    for output, template in STEP.publish.items():
        dest = results / template.format(target="1")
        dest.parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(tmp_path / "out" / output, dest)
    ledger = Ledger(tmp_path / "runs")
    ledger.start("atcrf run", "serial", 1, "test").finish("ok", {})
    return build_catalog(tmp_path / "catalog.duckdb", results, ledger, tmp_path / "tmp")


def test_anticipation_views_hold_the_published_rows(tmp_path):
    catalog = catalog_over_a_results_folder(tmp_path)
    _, rows = run_query(
        catalog,
        "select rank, first_frame, last_frame, sub_activity, truth from anticipations "
        "where method = 'markov' and observed_until_frame = 5 order by rank, first_frame",
    )
    assert rows == [
        (0, 6, 6, "moving", "moving"),
        (0, 7, 7, "reaching", "moving"),
        (0, 8, 11, "reaching", None),
        (1, 6, 6, "reaching", "moving"),
        (1, 7, 7, "moving", "moving"),
        (1, 8, 11, "moving", None),
    ]
    # frame-weighted rank-0 accuracy in SQL equals the metrics row
    _, rows = run_query(
        catalog,
        "select sum((last_frame - first_frame + 1) * (affordance = truth)::int) / sum(last_frame - first_frame + 1) "
        "from object_anticipations where method = 'chance' and rank = 0 and truth is not null",
    )
    _, metric = run_query(
        catalog,
        "select value from metrics where method = 'chance' and target = 'affordance' and metric = 'micro_pr'",
    )
    assert rows[0][0] == metric[0][0] == 0.5
    _, rows = run_query(catalog, "select count(*), count(distinct object_index) from next_segment")
    assert rows == [(9, 3)]  # 3 sub-activity rows (object_index -1), 3 for each of 2 objects


def test_named_query_answers_top3_per_subject_at_3s_for_a_method(tmp_path):
    catalog = catalog_over_a_results_folder(tmp_path)
    names, rows = run_query(
        catalog,
        "select subject, top3, top3_non_null, frames from anticipation_top3 where method = 'markov' "
        "and horizon_s = 3 and target = 'sub_activity' and segmentation = 'ground_truth' order by subject",
    )
    assert names == ["subject", "top3", "top3_non_null", "frames"]
    assert rows == [("Subject1", 5 / 8, 5 / 6, 8)]
    _, rows = run_query(catalog, "select distinct task from metrics order by 1")
    assert rows == [("anticipation",), ("next_segment",)]
