"""Table 1 in Markdown: rows in the paper's order, mean ± stderr over folds, the simulated label,
the published figures with their sources."""

from __future__ import annotations

import duckdb
import pytest
from reports_data import build_fake_catalog

from reports.catalog_data import DataFacts, data_facts
from reports.comparison import Cell
from reports.table1 import load_summary, table1_markdown


@pytest.fixture
def catalog(tmp_path):
    return build_fake_catalog(tmp_path)


def table_lines(markdown: str) -> list[list[str]]:
    return [[c.strip() for c in line.strip("|").split("|")] for line in markdown.splitlines() if line.startswith("| ")]


def render(catalog) -> tuple[str, DataFacts]:
    con = duckdb.connect(str(catalog), read_only=True)
    try:
        facts = data_facts(con)
        return table1_markdown(load_summary(con), facts), facts
    finally:
        con.close()


def ours_lines(markdown: str) -> list[list[str]]:
    """Our lines with their segmentation and method filled in (a published line leaves them empty)."""
    lines = table_lines(markdown)[2:]
    return [r for r in lines if r[2].startswith("ours")]


def test_rows_in_the_papers_order_with_the_papers_row_under_each(catalog):
    markdown, _ = render(catalog)
    header, rule, *rows = table_lines(markdown)
    assert len(header) == 3 + 3 * 4 and header[3] == "affordance micro P/R" and header[-1] == "activity macro F1"
    assert [(r[0], r[1], r[2].split("[")[0]) for r in rows] == [
        ("ground-truth segmentation", "chance", "ours (simulated)"),
        ("", "", "published"),
        ("ground-truth segmentation", "max class", "ours (simulated)"),
        ("", "", "published"),
        ("ground-truth segmentation", "KGS", "published"),  # the paper's row only
        ("ground-truth segmentation", "full model", "ours (simulated)"),
        ("", "", "published"),
        ("ground-truth segmentation", "only additive features", "ours (simulated)"),
        ("", "", "published"),
        ("DP seg.", "full model", "ours (simulated)"),
        ("", "", "published"),
        ("DP seg. + moves", "full model", "published"),
        ("heuristic seg.", "full model", "ours (simulated)"),
        ("", "", "published"),
        ("DP seg. + moves + heuristic seg.", "full model", "published"),
    ]
    assert all(len(r) == len(header) for r in rows)


def test_mean_and_standard_error_over_folds_in_percent(catalog):
    markdown, _ = render(catalog)
    rows = {tuple(r[:2]): r for r in ours_lines(markdown)}
    full = rows[("ground-truth segmentation", "full model")]
    assert full[3] == "85.0 ± 5.0"  # folds 0.8 and 0.9: mean 0.85, std 0.0707 / sqrt(2) = 0.05
    chance = rows[("ground-truth segmentation", "chance")]
    assert chance[3] == "12.0 ± 1.0"  # folds 0.11 and 0.13 (tests.reports_data.metric_value)
    assert rows[("DP seg.", "full model")][3] == "80.0 (1 fold)"


def published_under(markdown: str, segmentation: str, method: str) -> list[str]:
    lines = table_lines(markdown)
    i = next(i for i, r in enumerate(lines) if r[:2] == [segmentation, method])
    return lines[i + 1] if lines[i][2].startswith("ours") else lines[i]


def test_the_papers_figures_beside_their_row_with_paper_table_and_row(catalog):
    markdown, _ = render(catalog)
    full = published_under(markdown, "ground-truth segmentation", "full model")
    # Table 1, "full model (all features)": affordance micro 93.9 (0.4), sub-activity macro recall 84.9 (1.5)
    assert full[3] == "93.9 ± 0.4" and full[9] == "84.9 ± 1.5" and full[6] == "—"  # no macro F1 in the paper
    heuristic = published_under(markdown, "heuristic seg.", "full model")
    assert heuristic[7] == "68.2 ± 0.3" and heuristic[13] == "80.0 ± 1.2"
    kgs = published_under(markdown, "ground-truth segmentation", "KGS")
    assert kgs[11] == "84.7 ± 2.4" and kgs[13] == "84.2 ± 2.5"
    note = next(line for line in markdown.splitlines() if line.startswith(full[2].removeprefix("published") + ":"))
    assert "TPAMI 2016" in note and "Table 1" in note and 'row "full model (all features)"' in note
    assert "prints no macro F1" in markdown
    assert "not available" not in markdown and "could not be read" not in markdown


@pytest.mark.parametrize("simulated", [True, False])
def test_simulated_label_follows_the_sessions(tmp_path, simulated):
    markdown, facts = render(build_fake_catalog(tmp_path, simulated=simulated))
    assert facts == DataFacts(sessions=3, simulated_sessions=3 if simulated else 0, folds=("1", "3"), run_id=1)
    labels = {r[2] for r in ours_lines(markdown)}
    assert labels == ({"ours (simulated)"} if simulated else {"ours"})
    assert ("simulated" in markdown) == simulated


def test_partly_simulated_label():
    facts = DataFacts(sessions=4, simulated_sessions=1, folds=("1",), run_id=2)
    assert facts.ours_label() == "ours (partly simulated: 1 of 4 sessions)"


def test_cell_text():
    assert Cell(0.5, 0.0123, 4).text() == "50.0 ± 1.2"
    assert Cell(0.5, None, 1).text() == "50.0 (1 fold)"


def test_segmentation_quality_table(catalog):
    from reports.segmentation_table import segmentation_markdown

    con = duckdb.connect(str(catalog), read_only=True)
    try:
        markdown = segmentation_markdown(con, data_facts(con))
    finally:
        con.close()
    header, _, *rows = table_lines(markdown)
    assert header[3:] == [
        "boundary precision (%)",
        "boundary recall (%)",
        "boundary F1 (%)",
        "segments / true segments",
    ]
    assert [r[0] for r in rows] == ["DP seg.", "heuristic seg."]
    assert rows[1][3:] == ["60.0 ± 10.0", "70.0 ± 0.0", "65.0 ± 5.0", "1.10 ± 0.10"]
    assert rows[0][5] == "60.0 (1 fold)"


def test_no_segmentation_quality_table_without_segmentation_metrics(tmp_path):
    from reports.segmentation_table import segmentation_markdown

    catalog = build_fake_catalog(tmp_path, extra_segmentations=())
    con = duckdb.connect(str(catalog), read_only=True)
    try:
        assert load_summary(con) and segmentation_markdown(con, data_facts(con)) is None
    finally:
        con.close()
