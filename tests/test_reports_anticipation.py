"""Table 2 at each horizon, the next-segment table, Fig. 11 and Fig. 12 from the catalog: cells
from metrics rows with known means and standard errors, the papers' figures beside them, the
figures' PNGs and values, and workspaces without anticipation results."""

from __future__ import annotations

import math

import duckdb
import numpy as np
import pytest
from PIL import Image
from reports_data import build_fake_catalog

from reports.catalog_data import data_facts
from reports.report import NO_ANTICIPATION, write_report
from reports.table2 import load_anticipation_cells, table2_markdown


def table_lines(markdown: str) -> list[list[str]]:
    return [[c.strip() for c in line.strip("|").split("|")] for line in markdown.splitlines() if line.startswith("| ")]


@pytest.fixture
def con(tmp_path):
    # with the robot log's fold: its rows (all 0) must stay out of every mean
    connection = duckdb.connect(str(build_fake_catalog(tmp_path, anticipation=True, robot=True)), read_only=True)
    yield connection
    connection.close()


def line(rows: list[list[str]], method: str, segmentation: str, label: str) -> list[str]:
    """The line of `method` (named on its group's first line) with that segmentation and label."""
    current = ""
    for r in rows:
        current = r[0] or current
        if (current, r[1]) == (method, segmentation) and r[2].startswith(label):
            return r
    raise AssertionError(f"no line {method!r} / {segmentation!r} / {label!r}")


def test_table2_at_3_s_ours_mean_and_stderr_beside_the_papers_rows(con):
    markdown = table2_markdown(load_anticipation_cells(con), 3.0, data_facts(con))
    header, _, *rows = table_lines(markdown)
    assert header[3:] == [
        "sub-activity micro P/R",
        "sub-activity macro F1",
        "sub-activity top-3",
        "affordance micro P/R",
        "affordance macro F1",
        "affordance top-3",
    ]
    assert [r[0] for r in rows if r[0]] == [
        "chance",
        "nearest-neighbour exemplar",
        "co-occurrence (KGS + transitions)",
        "Markov + durations (ours)",
        "ATCRF-discrete",
        "ATCRF",
        "full",
    ]
    discrete = line(rows, "ATCRF-discrete", "heuristic seg.", "ours (simulated)")
    assert discrete[5] == "45.0 ± 5.0"  # folds 0.40 and 0.50
    # chance, ground truth, sub-activity micro P/R at 3 s: folds 0.094 and 0.114 (tests.reports_data)
    assert line(rows, "chance", "ground-truth segmentation", "ours")[3] == "10.4 ± 1.0"
    assert line(rows, "Markov + durations (ours)", "heuristic seg.", "ours")[3] == "44.4 (1 fold)"
    published = line(rows, "ATCRF-discrete", "heuristic seg.", "published")
    assert published[3:] == ["34.3 ± 0.8", "12.2 ± 0.2", "44.8 ± 1.1", "59.5 ± 1.5", "12.4 ± 0.3", "67.6 ± 1.3"]
    assert line(rows, "full", "DP seg. + moves", "published")[5] == "74.4 ± 1.6"
    assert not any(r[0] == "Markov + durations (ours)" and r[2].startswith("published") for r in rows)
    note = next(text for text in markdown.splitlines() if text.startswith(published[2].removeprefix("published")))
    assert "TPAMI 2016, Table 2" in note and 'row "ATCRF-discrete (no trajectories)"' in note


def test_table2_at_1_and_10_s_only_the_full_models_top3_is_published(con):
    cells = load_anticipation_cells(con)
    for horizon, top3 in ((1.0, "84.1"), (10.0, "62.2")):
        markdown = table2_markdown(cells, horizon, data_facts(con))
        rows = table_lines(markdown)[2:]
        assert [r for r in rows if r[2].startswith("published")] == [
            ["full", "DP seg. + moves", rows[-1][2], "—", "—", top3, "—", "—", "—"]
        ]
        assert "abstract" in markdown and f"At {horizon:g} s the paper prints only" in markdown
    # chance, ground truth, sub-activity micro P/R at 10 s: folds 0.08 and 0.10
    assert (
        line(table_lines(table2_markdown(cells, 10.0, data_facts(con))), "chance", "ground-truth segmentation", "ours")[
            3
        ]
        == "9.0 ± 1.0"
    )


def test_next_segment_table_beside_s_rnn(con):
    from reports.next_segment_table import load_next_segment_cells, next_segment_markdown

    markdown = next_segment_markdown(load_next_segment_cells(con), data_facts(con))
    header, _, *rows = table_lines(markdown)
    assert header[3] == "sub-activity macro F1" and header[7] == "affordance macro F1"
    assert [r[0] for r in rows] == ["co-occurrence (KGS + transitions)", "ATCRF-discrete", "S-RNN (multi-task)"]
    assert rows[1][3] == "65.0 ± 5.0" and rows[0][7] == "41.0 ± 1.0"  # folds 0.40 and 0.42
    assert rows[2][3:] == ["65.6", "—", "—", "—", "80.9", "—", "—", "—"]
    assert "CVPR 2016" in markdown and "not comparable" in markdown


def titles(paths) -> dict[str, str]:
    out = {}
    for path in paths:
        with Image.open(path) as image:
            assert image.format == "PNG" and image.size[0] > 500
            out[path.name] = image.text["Title"]
    return out


def test_fig11_one_png_per_target_titled_and_labelled_simulated(con, tmp_path):
    from reports.anticipation_figures import write_horizon_figures

    figures = write_horizon_figures(load_anticipation_cells(con), tmp_path, note=data_facts(con).figure_note())
    assert sorted(figures) == ["affordance", "sub_activity"]
    assert titles(figures.values()) == {
        "anticipation_horizon_sub_activity.png": "Fig. 11: sub-activity anticipation against horizon\nsimulated data",
        "anticipation_horizon_affordance.png": "Fig. 11: affordance anticipation against horizon\nsimulated data",
    }


def test_fig12_macro_f1_by_tenth_of_the_session_for_the_best_method(con, tmp_path):
    from pipeline.steps.frames import NOMINAL_RATE_HZ
    from reports.anticipation_figures import OBSERVED_RATE_HZ, observed_time_scores, write_observed_time_figure

    assert OBSERVED_RATE_HZ == NOMINAL_RATE_HZ
    scores = observed_time_scores(con)
    assert [(s.method, s.segmentation) for s in scores] == [("atcrf_discrete", "heuristic"), ("chance", "heuristic")]
    best = scores[0]
    assert best.horizons_s == (1.0, 3.0)
    three = best.horizons_s.index(3.0)
    # fold 1: every best-hypothesis frame right (macro F1 1); fold 3: 29 null frames and 13 reaching frames, all
    # anticipated reaching: F1 of reaching 2 * (13/42) / (13/42 + 1) = 26/55, of null 0, macro F1 13/55
    assert best.mean[three, 2] == pytest.approx((1 + 13 / 55) / 2)
    assert best.stderr[three, 2] == pytest.approx((1 - 13 / 55) / 2)
    assert best.mean[three, 7] == 1.0 and math.isnan(
        best.stderr[three, 7]
    )  # fold 1 only; the run past the end unscored
    assert math.isnan(best.mean[three, 0]) and best.mean[best.horizons_s.index(1.0), 2] == 1.0
    assert scores[1].overall == 0.0
    path = write_observed_time_figure(best, tmp_path, note="simulated data")
    assert titles([path])[path.name] == (
        "Fig. 12: sub-activity macro F1 against observed time (ATCRF-discrete, heuristic seg.)\nsimulated data"
    )


def test_fig12_halves_table_and_a_second_figure_named_by_its_method(tmp_path):
    from reports.anticipation_figures import ObservedTimeScores, observed_time_markdown, write_observed_time_figure

    rising = np.array([[0.1, 0.1, 0.2, 0.2, 0.3, 0.4, 0.4, 0.5, 0.5, 0.6], [math.nan] * 9 + [0.25]])
    full = ObservedTimeScores("full", "heuristic", (1.0, 3.0), rising, np.full_like(rising, math.nan), 0.3)
    lines = observed_time_markdown([full]).splitlines()
    assert lines[0].startswith("| method | 1 s: 1st half | 1 s: 2nd half | 1 s: last tenth | 3 s: 1st half")
    assert lines[2] == "| full, heuristic seg. | 18.0 | 48.0 | 60.0 | — | 25.0 | 25.0 |"
    path = write_observed_time_figure(full, tmp_path, note="simulated data", best=False)
    assert path.name == "anticipation_observed_time_full_heuristic.png"
    assert titles([path])[path.name].endswith("(full, heuristic seg.)\nsimulated data")


def test_report_with_anticipation_sections_and_figures(tmp_path):
    catalog = build_fake_catalog(tmp_path, anticipation=True)
    report = write_report(catalog, tmp_path / "reports", tmp_path)
    first = {p.name: p.read_bytes() for p in sorted(report.parent.rglob("*")) if p.is_file()}
    write_report(catalog, tmp_path / "reports", tmp_path)
    assert {p.name: p.read_bytes() for p in sorted(report.parent.rglob("*")) if p.is_file()} == first
    text = report.read_text()
    for heading in ("### 3 s ahead", "### 1 s ahead", "### 10 s ahead", "(Fig. 11)", "(Fig. 12)", "beside S-RNN"):
        assert heading in text
    assert text.index("### 3 s ahead") < text.index("### 1 s ahead") < text.index("### 10 s ahead")
    assert "](figures/anticipation_observed_time.png)" in text and "from anticipations where session_id" in text
    assert "| ATCRF-discrete, heuristic seg. |" in text.split("(Fig. 12)")[1]  # the halves table
    assert NO_ANTICIPATION not in text


def test_report_without_anticipation_results_says_so_in_one_line_each(tmp_path):
    catalog = build_fake_catalog(tmp_path)  # an older workspace: no anticipation metrics, no anticipations view
    report = write_report(catalog, tmp_path / "reports", tmp_path)
    text = report.read_text()
    sections = text.split("\n## ")
    for title, message in (
        ("Table 2", NO_ANTICIPATION.strip()),
        ("Top-3 and macro F1 against horizon", NO_ANTICIPATION.strip()),
        ("Macro F1 against observed time", "No anticipations in the catalog (view `anticipations`): nothing to draw."),
        ("Next-segment anticipation", "No next-segment metrics in this workspace."),
    ):
        section = next(s for s in sections if s.startswith(title))
        assert section.strip().splitlines()[-1] == message, section
    assert not list((report.parent / "figures").glob("anticipation_*"))
    assert "from anticipations" not in text
    assert "Table 3 of the ATCRF paper" in text and "85.0% correct" in text  # the published figures stay


def test_an_empty_anticipations_view_draws_no_fig12(tmp_path):
    from reports.anticipation_figures import observed_time_scores

    catalog = build_fake_catalog(tmp_path)  # the catalog's view over no files: empty
    connection = duckdb.connect(str(catalog))
    try:
        assert connection.execute("select count(*) from anticipations").fetchall() == [(0,)]
        assert observed_time_scores(connection) == []
    finally:
        connection.close()


def test_unknown_anticipated_label_is_a_clear_error(tmp_path):
    from reports.anticipation_figures import observed_time_scores
    from stages.errors import InputError

    catalog = build_fake_catalog(tmp_path, anticipation=True)
    connection = duckdb.connect(str(catalog))
    try:
        pattern = tmp_path / "results" / "anticipations" / "*.parquet"
        connection.execute(
            "create or replace view anticipations as select * replace ('dancing' as sub_activity) "
            f"from read_parquet('{pattern}')"
        )
        with pytest.raises(InputError, match="dancing"):
            observed_time_scores(connection)
    finally:
        connection.close()
