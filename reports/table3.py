"""Table 3 of the paper (online detection of the past) in Markdown: micro P/R, macro precision
and recall of the sub-activity and affordances, mean ± standard error over folds (metrics rows
of task 'online_detection', ground-truth segmentation), in percent, each of our rows beside the
published row it stands for: 'full' without anticipation beside KGS online, the methods with
anticipation beside their own rows (reports.paper_values TABLE3).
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
from reports.paper_values import TABLE3, TABLE3_COLUMNS, find_value
from reports.table1 import METRIC_NAMES, TARGET_NAMES

# our method -> (its name, the paper's row it stands beside)
ROWS = {
    "chance": ("chance", "chance"),
    "full": ("full CRF over the past, without anticipation", "kgs_online"),
    "atcrf_discrete": ("ATCRF-discrete", "atcrf_discrete"),
    "atcrf": ("ATCRF", "atcrf"),
}
METRICS_SQL = (
    "select method, target, metric, fold, value from metrics "
    f"where task = 'online_detection' and segmentation = 'ground_truth' and {IN_CROSS_VALIDATION} order by all"
)
Cells = dict[tuple, Cell]


def load_online_cells(con) -> Cells:
    return fold_cells(query_rows(con, METRICS_SQL), ("method", "target", "metric"))


def table3_markdown(cells: Cells, facts: DataFacts) -> str:
    """Our rows and the published ones, then the footnotes."""
    notes = Footnotes("t3")
    lines = header_lines(["method", "figures"], [f"{TARGET_NAMES[t]} {METRIC_NAMES[m]}" for t, m in TABLE3_COLUMNS])
    ours = {m for m, *_ in cells}
    for method in ordered(ours | set(ROWS), tuple(ROWS)):
        name, paper = ROWS.get(method, (method, None))
        if method in ours:
            row = [cells.get((method, t, m)) for t, m in TABLE3_COLUMNS]
            lines.append(markdown_row([name, facts.ours_label(), *ours_cells(row)]))
        if paper is not None:
            published = [find_value(TABLE3, "ground_truth", paper, t, m) for t, m in TABLE3_COLUMNS]
            lines.append(
                markdown_row(
                    ["" if method in ours else name, published_label(published, notes), *published_cells(published)]
                )
            )
    return "\n".join(lines) + "\n\n" + notes.markdown() + "\n"
