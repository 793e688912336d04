"""Next-segment anticipation (the later literature's protocol: S-RNN, CVPR 2016) in Markdown:
with the ground-truth segmentation, at the end of each segment, the labels of the next one,
scored per segment; mean ± standard error over folds (metrics rows of task 'next_segment'), in
percent, with S-RNN's multi-task figures under ours (the best published on that protocol; it
prints macro F1 only).
"""

from __future__ import annotations

from reports.catalog_data import IN_CROSS_VALIDATION, DataFacts, ordered, query_rows
from reports.comparison import (
    Cell,
    Footnotes,
    fold_cells,
    header_lines,
    markdown_row,
    ours_cells,
    published_cells,
    published_label,
)
from reports.paper_values import NOT_COMPARABLE_NOTE, SRNN_NEXT_SEGMENT, find_value, rows_of
from reports.table1 import METRIC_NAMES, SEGMENTATION_NAMES, TARGET_NAMES
from reports.table2 import METHOD_NAMES, METHODS, SEGMENTATIONS

COLUMNS = tuple(
    (target, metric)
    for target in ("sub_activity", "affordance")
    for metric in ("macro_f1", "micro_pr", "macro_precision", "macro_recall")
)
PAPER_METHOD_NAMES = {"srnn_multitask": "S-RNN (multi-task)"}

METRICS_SQL = (
    "select method, segmentation, target, metric, fold, value from metrics "
    f"where task = 'next_segment' and {IN_CROSS_VALIDATION} order by all"
)

Cells = dict[tuple, Cell]  # (method, segmentation, target, metric) -> mean and standard error over folds


def load_next_segment_cells(con) -> Cells:
    return fold_cells(query_rows(con, METRICS_SQL), ("method", "segmentation", "target", "metric"))


def next_segment_markdown(cells: Cells, facts: DataFacts) -> str:
    """The table, then its footnotes."""
    notes = Footnotes("ns")
    lines = header_lines(
        ["method", "segmentation", "figures"], [f"{TARGET_NAMES[t]} {METRIC_NAMES[m]}" for t, m in COLUMNS]
    )
    pairs = {(m, s) for m, s, _, _ in cells}
    for method in ordered((m for m, _ in pairs), METHODS):
        name = METHOD_NAMES.get(method, method)
        for segmentation in ordered((s for m, s in pairs if m == method), SEGMENTATIONS):
            row = [cells.get((method, segmentation, t, m)) for t, m in COLUMNS]
            lines.append(
                markdown_row(
                    [name, SEGMENTATION_NAMES.get(segmentation, segmentation), facts.ours_label(), *ours_cells(row)]
                )
            )
            name = ""
    for segmentation, method in rows_of(SRNN_NEXT_SEGMENT):
        published = [find_value(SRNN_NEXT_SEGMENT, segmentation, method, t, m) for t, m in COLUMNS]
        lines.append(
            markdown_row(
                [
                    PAPER_METHOD_NAMES.get(method, method),
                    SEGMENTATION_NAMES.get(segmentation, segmentation),
                    published_label(published, notes, [NOT_COMPARABLE_NOTE]),
                    *published_cells(published),
                ]
            )
        )
    return "\n".join(lines) + "\n\n" + notes.markdown() + "\n"
