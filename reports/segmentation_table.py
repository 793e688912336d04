"""Segmentation quality of Table 1 rows 6-9 in Markdown: boundary precision, recall and F1
(within the metrics' tolerance, percent) and the number of segments over the true number."""

from __future__ import annotations

from reports.catalog_data import DataFacts, ordered, query_rows
from reports.comparison import Cell, markdown_row
from reports.table1 import METHOD_NAMES, METHODS, SEGMENTATION_NAMES, SEGMENTATIONS

# metric -> (column title, scale, digits)
COLUMNS = {
    "boundary_precision": ("boundary precision (%)", 100.0, 1),
    "boundary_recall": ("boundary recall (%)", 100.0, 1),
    "boundary_f1": ("boundary F1 (%)", 100.0, 1),
    "segments_ratio": ("segments / true segments", 1.0, 2),
}

SQL = (
    "select segmentation, method, metric, mean, stderr, folds from metrics_summary "
    "where task = 'detection' and target = 'segmentation' and horizon_s is null"
)


def segmentation_markdown(con, facts: DataFacts) -> str | None:
    """The table, or None when no segmentation was scored."""
    cells = {
        (r["segmentation"], r["method"], r["metric"]): Cell(r["mean"], r["stderr"], int(r["folds"]))
        for r in query_rows(con, SQL)
    }
    if not cells:
        return None
    lines = [
        markdown_row(["segmentation", "method", "figures"] + [title for title, _, _ in COLUMNS.values()]),
        markdown_row(["---"] * 3 + ["---:"] * len(COLUMNS)),
    ]
    for segmentation in ordered((s for s, _, _ in cells), SEGMENTATIONS):
        for method in ordered((m for s, m, _ in cells if s == segmentation), METHODS):
            values = [cells.get((segmentation, method, metric)) for metric in COLUMNS]
            lines.append(
                markdown_row(
                    [
                        SEGMENTATION_NAMES.get(segmentation, segmentation),
                        METHOD_NAMES.get(method, method),
                        facts.ours_label(),
                    ]
                    + [
                        c.text(scale, digits) if c else "not computed"
                        for c, (_, scale, digits) in zip(values, COLUMNS.values())
                    ]
                )
            )
    return "\n".join(lines) + "\n"
