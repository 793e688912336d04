"""Confusion matrices of one method as PNG, one per target (the paper's Fig. 8).

Pooled over the test sessions of the cross-validation folds (each session is tested once, in its
subject's fold; robot logs, labelled in folds of their own, are left out as in metrics_summary);
rows are the truth, columns the prediction, each row normalised to sum to 1. Only the classes
that occur in the truth or the prediction are drawn, in vocabulary order.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from reports.catalog_data import IN_CROSS_VALIDATION, query_rows
from reports.table1 import METHOD_NAMES, SEGMENTATION_NAMES
from schemas.vocab import ACTIVITIES, AFFORDANCES, SUB_ACTIVITIES
from stages.errors import InputError

VOCABULARIES = {"affordance": AFFORDANCES, "sub_activity": SUB_ACTIVITIES, "activity": ACTIVITIES}
FIGURE_INCHES = (7.0, 6.0)
DPI = 100
PNG_METADATA = {"Software": None}  # no matplotlib version in the file: same figure, same bytes


def titled(title: str, note: str) -> str:
    """The title with the data note ("simulated data") on a line of its own."""
    return f"{title}\n{note}" if note else title


def confusion_counts(con, target: str, method: str = "full", segmentation: str = "ground_truth") -> np.ndarray:
    """(classes, classes) counts [truth, prediction] over the target's whole vocabulary."""
    from stages.evaluation.metrics import confusion_matrix

    vocabulary = VOCABULARIES[target]
    index = {name: k for k, name in enumerate(vocabulary)}
    rows = query_rows(
        con,
        "select truth, predicted from predictions where target = ? and method = ? and segmentation = ? "
        f"and truth is not null and {IN_CROSS_VALIDATION}",
        (target, method, segmentation),
    )
    unknown = sorted({v for r in rows for v in (r["truth"], r["predicted"]) if v not in index})
    if unknown:
        raise InputError(
            "predictions",
            f"target {target}",
            f"labels {', '.join(map(str, unknown))}",
            f"one of {', '.join(vocabulary)}",
        )
    truth = np.array([index[r["truth"]] for r in rows], dtype=np.int64)
    predicted = np.array([index[r["predicted"]] for r in rows], dtype=np.int64)
    return confusion_matrix(truth, predicted, len(vocabulary))


def row_normalised(counts: np.ndarray) -> np.ndarray:
    totals = counts.sum(axis=1, keepdims=True)
    return np.divide(counts, totals, out=np.zeros(counts.shape), where=totals > 0)


def plot_confusion(counts: np.ndarray, classes: tuple[str, ...], title: str, path: Path) -> None:
    """Write the row-normalised matrix of the classes that occur, with each cell's share printed;
    the title is also the PNG's Title text."""
    from matplotlib.figure import Figure

    shown = np.flatnonzero((counts.sum(axis=0) + counts.sum(axis=1)) > 0)
    shares = row_normalised(counts[np.ix_(shown, shown)])
    names = [classes[k] for k in shown]
    fig = Figure(figsize=FIGURE_INCHES, dpi=DPI)
    ax = fig.add_subplot()
    image = ax.imshow(shares, cmap="Blues", vmin=0.0, vmax=1.0)
    fig.colorbar(image, ax=ax, fraction=0.046, pad=0.04)
    ax.set_xticks(range(len(names)), names, rotation=45, ha="right")
    ax.set_yticks(range(len(names)), names)
    ax.set_xlabel("predicted")
    ax.set_ylabel("truth")
    ax.set_title(title)
    for (i, j), share in np.ndenumerate(shares):
        if share > 0:
            ax.text(
                j, i, f"{share:.2f}", ha="center", va="center", fontsize=9, color="white" if share > 0.5 else "black"
            )
    fig.tight_layout()
    fig.savefig(path, format="png", metadata={**PNG_METADATA, "Title": title})


def write_confusion_figures(
    con, out_dir: Path, method: str = "full", segmentation: str = "ground_truth", note: str = ""
) -> dict[str, Path]:
    """target -> PNG path, for the targets with labelled predictions of `method`; `note` (e.g.
    "simulated data") goes under each title."""
    figures = {}
    for target, vocabulary in VOCABULARIES.items():
        counts = confusion_counts(con, target, method, segmentation)
        if counts.sum() == 0:
            continue
        path = out_dir / f"confusion_{target}.png"
        items = int(counts.sum())
        title = (
            f"{target.replace('_', '-')}: {METHOD_NAMES.get(method, method)}, "
            f"{SEGMENTATION_NAMES.get(segmentation, segmentation)} ({items} items)"
        )
        plot_confusion(counts, vocabulary, titled(title, note), path)
        figures[target] = path
    return figures
