"""Table 2 of the paper (anticipation) in Markdown, at 3 s as the paper and at every other horizon
scored: frame-level micro P/R, macro F1 and top-3 of the anticipated sub-activity and affordances,
mean ± standard error over folds (metrics rows of task 'anticipation', one per held-out subject),
in percent.

Rows are grouped by method, in the paper's order (ours: markov after co-occurrence), each with
one line of ours per segmentation of the observed past and the published line of the paper's row
it stands beside (reports.paper_values, which maps the rows); the paper's rows we have no method
for are shown as their published line alone. The paper's baselines segmented the past with KGS's
heuristic segmentation, so they stand beside our 'heuristic' lines. At 1 and 10 s the paper
prints only the full model's sub-activity top-3.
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
from reports.paper_values import NO_TYPES_NOTE, TABLE2, TABLE2_COLUMNS, TABLE2_HORIZON_S, find_value, rows_of
from reports.table1 import METRIC_NAMES, SEGMENTATION_NAMES, TARGET_NAMES

METHODS = (
    "chance",
    "nn_exemplar",
    "co_occurrence",
    "markov",
    "atcrf_discrete",
    "atcrf",
    "full",
    "full_no_types",
)
METHOD_NAMES = {
    "chance": "chance",
    "nn_exemplar": "nearest-neighbour exemplar",
    "co_occurrence": "co-occurrence (KGS + transitions)",
    "markov": "Markov + durations (ours)",
    "atcrf_discrete": "ATCRF-discrete",
    "atcrf": "ATCRF",
    "full": "full",
    "full_no_types": "full, no object types",
}
SEGMENTATIONS = ("ground_truth", "heuristic", "dp_moves")
HORIZONS_S = (TABLE2_HORIZON_S, 1.0, 10.0)  # the paper's table first

METRICS_SQL = (
    "select method, segmentation, target, metric, horizon_s, fold, value from metrics "
    f"where task = 'anticipation' and horizon_s is not null and {IN_CROSS_VALIDATION} order by all"
)

# (method, segmentation, target, metric, horizon_s) -> mean and standard error over folds
Cells = dict[tuple, Cell]
KEYS = ("method", "segmentation", "target", "metric", "horizon_s")


def row_name(method: str, segmentation: str) -> str:
    """How figures name a line of ours: "ATCRF-discrete, heuristic seg."."""
    return f"{METHOD_NAMES.get(method, method)}, {SEGMENTATION_NAMES.get(segmentation, segmentation)}"


def load_anticipation_cells(con) -> Cells:
    return fold_cells(query_rows(con, METRICS_SQL), KEYS)


def horizons(cells: Cells) -> list[float]:
    """The horizons scored, the paper's first, then the others in increasing order."""
    present = {h for *_, h in cells}
    rank = {h: i for i, h in enumerate(HORIZONS_S)}
    return sorted(present, key=lambda h: (rank.get(h, len(rank)), h))


def table2_markdown(cells: Cells, horizon_s: float, facts: DataFacts) -> str:
    """The table at one horizon, then its footnotes."""
    notes = Footnotes(f"t2-{horizon_s:g}s")
    lines = header_lines(
        ["method", "segmentation", "figures"], [f"{TARGET_NAMES[t]} {METRIC_NAMES[m]}" for t, m in TABLE2_COLUMNS]
    )
    ours = {(m, s) for m, s, *_, h in cells if h == horizon_s}
    published_segmentation = {m: s for s, m in rows_of(TABLE2, horizon_s)}
    for method in ordered({m for m, _ in ours} | set(published_segmentation), METHODS):
        name = METHOD_NAMES.get(method, method)
        for segmentation in ordered((s for m, s in ours if m == method), SEGMENTATIONS):
            row = [cells.get((method, segmentation, t, m, horizon_s)) for t, m in TABLE2_COLUMNS]
            lines.append(
                markdown_row(
                    [name, SEGMENTATION_NAMES.get(segmentation, segmentation), facts.ours_label(), *ours_cells(row)]
                )
            )
            name = ""
        if method in published_segmentation:
            segmentation = published_segmentation[method]
            published = [find_value(TABLE2, segmentation, method, t, m, horizon_s) for t, m in TABLE2_COLUMNS]
            label = published_label(published, notes)
        elif method == "full_no_types" and horizon_s == TABLE2_HORIZON_S:
            segmentation, published = "", [None] * len(TABLE2_COLUMNS)
            label = published_label(published, notes, [NO_TYPES_NOTE])
        else:
            continue
        lines.append(
            markdown_row([name, SEGMENTATION_NAMES.get(segmentation, segmentation), label, *published_cells(published)])
        )
    return "\n".join(lines) + "\n\n" + horizon_note(horizon_s) + notes.markdown() + "\n"


def horizon_note(horizon_s: float) -> str:
    """What the paper prints at a horizon other than its Table 2's ("" at 3 s)."""
    if horizon_s == TABLE2_HORIZON_S:
        return ""
    if rows_of(TABLE2, horizon_s):
        return (
            f"At {horizon_s:g} s the paper prints only the full model's sub-activity top-3 (its Fig. 11 plots the "
            "other methods without printing their values).\n\n"
        )
    return f"The paper prints no figures at {horizon_s:g} s.\n\n"
