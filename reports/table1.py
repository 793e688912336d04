"""Table 1 of the paper (detection) in Markdown: mean ± standard error over folds, in percent.

Rows are (segmentation, method) pairs found in the catalog's metrics_summary, in the paper's
order (ground-truth segmentation first; chance, max class, only additive features, full model),
with any other segmentation or method after them; under each row of ours, the published row.
"""

from __future__ import annotations

from dataclasses import dataclass

from reports.catalog_data import DataFacts, ordered, query_rows
from reports.paper_values import UNAVAILABLE, DetectionValue, detection_value

SEGMENTATIONS = ("ground_truth", "dp", "dp_moves", "heuristic", "combined")
SEGMENTATION_NAMES = {
    "ground_truth": "ground-truth segmentation",
    "dp": "DP seg.",
    "dp_moves": "DP seg. + moves",
    "heuristic": "heuristic seg.",
    "combined": "DP seg. + moves + heuristic seg.",
}
METHODS = ("chance", "max_class", "additive", "full")
METHOD_NAMES = {
    "chance": "chance",
    "max_class": "max class",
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
}

SUMMARY_SQL = (
    "select segmentation, method, target, metric, mean, stderr, folds from metrics_summary "
    "where task = 'detection' and horizon_s is null and target in ('affordance', 'sub_activity', 'activity')"
)


@dataclass(frozen=True)
class Cell:
    """One metric of one row: fractions as in the metrics table (0..1)."""

    mean: float
    stderr: float | None  # None with a single fold
    folds: int

    def text(self, scale: float = 100.0, digits: int = 1) -> str:
        """Percent by default; a ratio with scale 1."""
        if self.stderr is None:
            return f"{scale * self.mean:.{digits}f} (1 fold)"
        return f"{scale * self.mean:.{digits}f} ± {scale * self.stderr:.{digits}f}"


Summary = dict[tuple[str, str, str, str], Cell]  # (segmentation, method, target, metric) -> cell


def load_summary(con) -> Summary:
    return {
        (r["segmentation"], r["method"], r["target"], r["metric"]): Cell(r["mean"], r["stderr"], int(r["folds"]))
        for r in query_rows(con, SUMMARY_SQL)
    }


def table_rows(summary: Summary) -> list[tuple[str, str]]:
    """(segmentation, method) pairs present, in the paper's order."""
    pairs = {(s, m) for s, m, _, _ in summary}
    rows = []
    for segmentation in ordered((s for s, _ in pairs), SEGMENTATIONS):
        rows += [(segmentation, m) for m in ordered((m for s, m in pairs if s == segmentation), METHODS)]
    return rows


def markdown_row(cells: list[str]) -> str:
    return "| " + " | ".join(cells) + " |"


class Footnotes:
    """Markdown footnotes numbered in order of first use, one per distinct text."""

    def __init__(self) -> None:
        self.texts: list[str] = []

    def mark(self, text: str) -> str:
        if text not in self.texts:
            self.texts.append(text)
        return f"[^t1-{self.texts.index(text) + 1}]"

    def markdown(self) -> str:
        return "\n".join(f"[^t1-{i + 1}]: {t}" for i, t in enumerate(self.texts))


def published_cell(value: DetectionValue | None, notes: Footnotes) -> str:
    if value is None:
        return "—"
    return f"{value.percent:.1f}{notes.mark(f'{value.source}. {value.note}.')}"


def table1_markdown(summary: Summary, facts: DataFacts) -> str:
    """The table, then its footnotes."""
    notes = Footnotes()
    columns = [(t, m) for t in TARGETS for m in METRICS]
    lines = [
        markdown_row(
            ["segmentation", "method", "figures"] + [f"{TARGET_NAMES[t]} {METRIC_NAMES[m]}" for t, m in columns]
        ),
        markdown_row(["---"] * 3 + ["---:"] * len(columns)),
    ]
    for segmentation, method in table_rows(summary):
        ours = [summary.get((segmentation, method, t, m)) for t, m in columns]
        lines.append(
            markdown_row(
                [
                    SEGMENTATION_NAMES.get(segmentation, segmentation),
                    METHOD_NAMES.get(method, method),
                    facts.ours_label(),
                ]
                + [c.text() if c else "not computed" for c in ours]
            )
        )
        published = [published_cell(detection_value(segmentation, method, t, m), notes) for t, m in columns]
        label = "published" + (notes.mark(UNAVAILABLE) if "—" in published else "")
        lines.append(markdown_row(["", "", label] + published))
    return "\n".join(lines) + "\n\n" + notes.markdown() + "\n"
