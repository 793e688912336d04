"""Table 1 of the paper (detection) in Markdown: mean ± standard error over folds, in percent,
each row of ours with the paper's row under it.

Rows are the (segmentation, method) pairs found in the catalog's metrics_summary and those of the
paper's Table 1 (reports.paper_values.TABLE1, which says which row of ours each stands beside),
in the paper's order: ground-truth segmentation first (chance, max class, KGS, full model, only
additive features), then the segmentations of rows 6-9, any other segmentation or method after
them. The paper's KGS row has no row of ours (atcrf has no KGS model), and its Table 1 prints no
macro F1.
"""

from __future__ import annotations

from reports.catalog_data import DataFacts, ordered, query_rows
from reports.comparison import (
    Cell,
    Footnotes,
    header_lines,
    markdown_row,
    ours_cells,
    published_cells,
    published_label,
)
from reports.paper_values import TABLE1, find_value, rows_of

SEGMENTATIONS = ("ground_truth", "dp", "dp_moves", "heuristic", "combined")
SEGMENTATION_NAMES = {
    "ground_truth": "ground-truth segmentation",
    "dp": "DP seg.",
    "dp_moves": "DP seg. + moves",
    "heuristic": "heuristic seg.",
    "combined": "DP seg. + moves + heuristic seg.",
}
METHODS = ("chance", "max_class", "kgs", "full", "additive")
METHOD_NAMES = {
    "chance": "chance",
    "max_class": "max class",
    "kgs": "KGS",
    "additive": "only additive features",
    "full": "full model",
}
TARGETS = ("affordance", "sub_activity", "activity")
TARGET_NAMES = {"affordance": "affordance", "sub_activity": "sub-activity", "activity": "activity"}
METRICS = ("micro_pr", "macro_precision", "macro_recall", "macro_f1")
METRIC_NAMES = {
    "micro_pr": "micro P/R",
    "macro_precision": "macro prec.",
    "macro_recall": "macro recall",
    "macro_f1": "macro F1",
    "top3": "top-3",
}
NO_MACRO_F1 = "The paper's Table 1 prints no macro F1 (its cells are —)."

SUMMARY_SQL = (
    "select segmentation, method, target, metric, mean, stderr, folds from metrics_summary "
    "where task = 'detection' and horizon_s is null and target in ('affordance', 'sub_activity', 'activity')"
)

Summary = dict[tuple[str, str, str, str], Cell]  # (segmentation, method, target, metric) -> cell


def load_summary(con) -> Summary:
    return {
        (r["segmentation"], r["method"], r["target"], r["metric"]): Cell(r["mean"], r["stderr"], int(r["folds"]))
        for r in query_rows(con, SUMMARY_SQL)
    }


def table_rows(summary: Summary) -> list[tuple[str, str]]:
    """(segmentation, method) pairs of ours or of the paper, in the paper's order."""
    pairs = {(s, m) for s, m, _, _ in summary} | set(rows_of(TABLE1))
    rows = []
    for segmentation in ordered((s for s, _ in pairs), SEGMENTATIONS):
        rows += [(segmentation, m) for m in ordered((m for s, m in pairs if s == segmentation), METHODS)]
    return rows


def table1_markdown(summary: Summary, facts: DataFacts) -> str:
    """The table, then its footnotes."""
    notes = Footnotes("t1")
    columns = [(t, m) for t in TARGETS for m in METRICS]
    lines = header_lines(
        ["segmentation", "method", "figures"], [f"{TARGET_NAMES[t]} {METRIC_NAMES[m]}" for t, m in columns]
    )
    ours_pairs = {(s, m) for s, m, _, _ in summary}
    for segmentation, method in table_rows(summary):
        names = [SEGMENTATION_NAMES.get(segmentation, segmentation), METHOD_NAMES.get(method, method)]
        if (segmentation, method) in ours_pairs:
            ours = [summary.get((segmentation, method, t, m)) for t, m in columns]
            lines.append(markdown_row([*names, facts.ours_label(), *ours_cells(ours)]))
            names = ["", ""]
        published = [find_value(TABLE1, segmentation, method, t, m) for t, m in columns]
        if any(published):
            lines.append(markdown_row([*names, published_label(published, notes), *published_cells(published)]))
    return "\n".join(lines) + f"\n\n{NO_MACRO_F1}\n\n" + notes.markdown() + "\n"
