"""Fig. 13 as PNG: the anticipated trajectory's error against the progress of the sub-activity.

From the `trajectory_errors` view (stages.anticipation.trajectory_error): per method, horizon,
fold and progress tenth the mean modified Hausdorff distance (cm) over the queries, then mean and
standard error over folds, one line per method, one panel per horizon. The paper prints no
values for this figure, so there is nothing of its to draw beside ours.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from reports.catalog_data import has_relation, ordered, query_rows
from reports.confusion import DPI, PNG_METADATA, titled
from stages.evaluation.metrics import mean_and_stderr

PROGRESS_BINS = 10
METHODS = ("full_map", "full_mean", "kalman_target", "kalman")  # the paper's legend order

SQL = (
    "select method, horizon_s, fold, least(cast(floor(progress * ?) as integer), ?) as bin, "
    "avg(mhd_cm) as mhd_cm, count(*) as n from trajectory_errors group by all order by all"
)


@dataclass(frozen=True)
class TrajectoryErrors:
    """Mean MHD (cm) over folds per method and horizon, per progress tenth; NaN where none."""

    horizons_s: tuple[float, ...]
    methods: tuple[str, ...]
    mean: np.ndarray  # (methods, horizons, PROGRESS_BINS)
    stderr: np.ndarray  # the same, NaN with fewer than two folds
    queries: int


def trajectory_errors(con) -> TrajectoryErrors | None:
    """The figure's numbers, or None when the catalog has no trajectory errors."""
    if not has_relation(con, "trajectory_errors"):
        return None
    rows = query_rows(con, SQL, (PROGRESS_BINS, PROGRESS_BINS - 1))
    if not rows:
        return None
    methods = tuple(ordered({r["method"] for r in rows}, METHODS))
    horizons = tuple(sorted({float(r["horizon_s"]) for r in rows}))
    mean = np.full((len(methods), len(horizons), PROGRESS_BINS), math.nan)
    stderr = np.full_like(mean, math.nan)
    for i, method in enumerate(methods):
        for j, horizon in enumerate(horizons):
            for b in range(PROGRESS_BINS):
                per_fold = [
                    r["mhd_cm"] for r in rows if (r["method"], float(r["horizon_s"]), r["bin"]) == (method, horizon, b)
                ]
                if per_fold:
                    mean[i, j, b], stderr[i, j, b] = mean_and_stderr(per_fold)
    return TrajectoryErrors(horizons, methods, mean, stderr, sum(int(r["n"]) for r in rows))


def write_trajectory_figure(errors: TrajectoryErrors, out_dir: Path, note: str = "") -> Path:
    """Fig. 13 as PNG: MHD against progress, one panel per horizon, one line per method."""
    from matplotlib.figure import Figure

    title = titled("Fig. 13: trajectory error (modified Hausdorff distance) against progress", note)
    fig = Figure(figsize=(4.0 * len(errors.horizons_s) + 2.0, 4.5), dpi=DPI)
    axes = np.atleast_1d(fig.subplots(1, len(errors.horizons_s), sharey=True))
    centres = (np.arange(PROGRESS_BINS) + 0.5) / PROGRESS_BINS
    for j, (ax, horizon) in enumerate(zip(axes, errors.horizons_s)):
        for i, method in enumerate(errors.methods):
            ax.errorbar(
                centres,
                errors.mean[i, j],
                yerr=np.nan_to_num(errors.stderr[i, j]),
                marker="o",
                capsize=3,
                label=method,
            )
        ax.set_title(f"{horizon:g} s ahead")
        ax.set_xlim(0, 1)
        ax.set_xlabel("progress of the sub-activity")
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("MHD (cm)")
    axes[-1].legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), frameon=False, fontsize=8)
    fig.suptitle(title)
    fig.tight_layout()
    path = out_dir / "trajectory_error.png"
    fig.savefig(path, format="png", metadata={**PNG_METADATA, "Title": title})
    return path
