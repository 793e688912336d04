"""Markdown tables of ours beside the papers': the pieces every such table shares.

A table is a list of row groups, each a few lines of ours (one per segmentation, or one) and the
published line of the paper's row it stands beside, if the paper has one; a paper row with no
row of ours is shown as its published line alone. Ours: mean ± standard error over folds, in
percent; published: the paper's figure, "—" where the paper prints none, with a footnote naming
the paper, table and row.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Any

from reports.paper_values import PaperValue
from stages.evaluation.metrics import mean_and_stderr

NOT_COMPUTED = "not computed"
NOT_PRINTED = "—"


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


def fold_cells(rows: Iterable[dict[str, Any]], keys: Sequence[str]) -> dict[tuple, Cell]:
    """Mean and standard error over folds of `value`, per distinct tuple of the `keys` columns
    (one metrics row per fold)."""
    values: dict[tuple, list[float]] = {}
    for r in rows:
        values.setdefault(tuple(r[k] for k in keys), []).append(float(r["value"]))
    cells = {}
    for key, fold_values in values.items():
        mean, stderr = mean_and_stderr(fold_values)
        cells[key] = Cell(mean, None if math.isnan(stderr) else stderr, len(fold_values))
    return cells


def markdown_row(cells: Sequence[str]) -> str:
    return "| " + " | ".join(cells) + " |"


def header_lines(first: Sequence[str], titles: Sequence[str]) -> list[str]:
    """The header row and the rule: text columns left, figures right."""
    return [markdown_row([*first, *titles]), markdown_row(["---"] * len(first) + ["---:"] * len(titles))]


class Footnotes:
    """Markdown footnotes numbered in order of first use, one per distinct text; `prefix` keeps
    the marks of the tables of one report apart."""

    def __init__(self, prefix: str) -> None:
        self.prefix = prefix
        self.texts: list[str] = []

    def mark(self, text: str) -> str:
        if text not in self.texts:
            self.texts.append(text)
        return f"[^{self.prefix}-{self.texts.index(text) + 1}]"

    def markdown(self) -> str:
        return "\n".join(f"[^{self.prefix}-{i + 1}]: {t}" for i, t in enumerate(self.texts))


def ours_cells(cells: Sequence[Cell | None]) -> list[str]:
    return [c.text() if c else NOT_COMPUTED for c in cells]


def published_cells(values: Sequence[PaperValue | None]) -> list[str]:
    return [v.text() if v else NOT_PRINTED for v in values]


def published_label(values: Sequence[PaperValue | None], notes: Footnotes, extra: Sequence[str] = ()) -> str:
    """ "published" with a footnote per place the line's figures were read (and any `extra` notes)."""
    places = dict.fromkeys(v.where() for v in values if v is not None)
    return "published" + "".join(notes.mark(text + ".") for text in (*places, *extra))
