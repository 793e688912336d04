"""The paper's anticipation figures as PNG.

Fig. 11: top-3 and macro F1 against the horizon, one PNG per target (sub-activity, affordance),
one line per (method, segmentation): mean over folds of the metrics rows, error bars one
standard error; colour per method, solid for the ground-truth segmentation of the past, dashed
for the others. The paper's full model is drawn as black crosses where it prints a figure.

Fig. 12: sub-activity macro F1 against observed time, one line per horizon, for one method: the
(method, segmentation) with the highest sub-activity macro F1 averaged over horizons, so the
figure shows how the best anticipation present improves as more is seen (the paper's figure is
of its best model). Computed from the `anticipations` view: each anticipation's best hypothesis
(smallest rank), its runs weighted by their frame counts, ground-truth null frames counted as
misses (the model never anticipates null) and frames without truth left out, as the metrics do.
Observed time is the last observed position over the nominal rate (OBSERVED_RATE_HZ), binned in
tenths of the session's duration: sessions differ in length, and tenths let every session add
to every bin, where bins in seconds would leave the late bins to the long sessions only. Macro F1
per fold and bin over the pooled frames, then mean and standard error over folds. The paper's
figure is of its full model, so the full model over the heuristic past is drawn too when it is
not the best; a table gives every (method, segmentation) in the first and second half and the
last tenth of the sessions, to read the figure's shape for all of them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from reports.catalog_data import IN_CROSS_VALIDATION, has_relation, ordered, query_rows
from reports.comparison import header_lines, markdown_row
from reports.confusion import DPI, PNG_METADATA, titled
from reports.paper_values import TABLE2
from reports.table1 import METRIC_NAMES, TARGET_NAMES
from reports.table2 import METHODS, SEGMENTATIONS, Cells, row_name
from schemas.vocab import SUB_ACTIVITIES
from stages.errors import InputError
from stages.evaluation.metrics import mean_and_stderr, scores_from_confusion

OBSERVED_RATE_HZ = 14.0  # anticipations' frame positions are at the frames step's nominal rate
OBSERVED_BINS = 10
HORIZON_METRICS = ("top3", "macro_f1")
FIGURE_INCHES = (11.0, 4.5)

OBSERVED_SQL = (
    "with best as (select * from anticipations where "
    + IN_CROSS_VALIDATION
    + " qualify rank = min(rank) over (partition by method, segmentation, fold, session_id, observed_until_frame, "
    "horizon_s)) "
    "select b.method, b.segmentation, b.fold, b.horizon_s, "
    "least(cast(floor(? * b.observed_until_frame / ? / s.duration_s) as integer), ?) as bin, "
    "b.truth, b.sub_activity as predicted, sum(b.last_frame - b.first_frame + 1) as frames "
    "from best b join sessions s using (session_id) where b.truth is not null group by all order by all"
)


def line_style(method: str, segmentation: str) -> dict:
    """A colour per method (the same in every figure for the methods of METHODS), solid for the
    ground-truth segmentation, dashed otherwise."""
    from matplotlib import colormaps

    colour = colormaps["tab10"](ordered([method, *METHODS], METHODS).index(method) % 10)
    return {"color": colour, "linestyle": "-" if segmentation == "ground_truth" else "--", "marker": "o"}


def write_horizon_figures(cells: Cells, out_dir: Path, note: str = "") -> dict[str, Path]:
    """target -> PNG path (Fig. 11), for the targets with anticipation metrics; `note` (e.g.
    "simulated data") goes under each title."""
    from matplotlib.figure import Figure

    figures = {}
    for target in ("sub_activity", "affordance"):
        mine = {k: c for k, c in cells.items() if k[2] == target and k[3] in HORIZON_METRICS}
        if not mine:
            continue
        title = titled(f"Fig. 11: {TARGET_NAMES[target]} anticipation against horizon", note)
        fig = Figure(figsize=FIGURE_INCHES, dpi=DPI)
        axes = fig.subplots(1, len(HORIZON_METRICS))
        pairs = {(m, s) for m, s, *_ in mine}
        for ax, metric in zip(axes, HORIZON_METRICS):
            for method in ordered((m for m, _ in pairs), METHODS):
                for segmentation in ordered((s for m, s in pairs if m == method), SEGMENTATIONS):
                    points = sorted(
                        (k[4], c) for k, c in mine.items() if k[:2] == (method, segmentation) and k[3] == metric
                    )
                    if not points:
                        continue
                    ax.errorbar(
                        [h for h, _ in points],
                        [100 * c.mean for _, c in points],
                        yerr=[100 * (c.stderr or 0.0) for _, c in points],
                        label=row_name(method, segmentation),
                        capsize=3,
                        **line_style(method, segmentation),
                    )
            published = [
                (v.horizon_s, v.percent)
                for v in TABLE2
                if (v.method, v.target, v.metric) == ("full", target, metric) and v.horizon_s is not None
            ]
            if published:
                ax.plot(*zip(*sorted(published)), "kx", markersize=9, label="paper: full (CAD-120)")
            ax.set_xscale("log")
            horizons_s = sorted({k[4] for k in mine} | {h for h, _ in published})
            ax.set_xticks(horizons_s, [f"{h:g}" for h in horizons_s])
            ax.set_xlabel("horizon (s)")
            ax.set_ylabel(f"{METRIC_NAMES[metric]} (%)")
            ax.set_ylim(0, 100)
            ax.grid(alpha=0.3)
        axes[-1].legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), frameon=False, fontsize=8)
        fig.suptitle(title)
        fig.tight_layout()
        path = out_dir / f"anticipation_horizon_{target}.png"
        fig.savefig(path, format="png", metadata={**PNG_METADATA, "Title": title})
        figures[target] = path
    return figures


@dataclass(frozen=True)
class ObservedTimeScores:
    """Sub-activity macro F1 of one (method, segmentation) per horizon and tenth of the session."""

    method: str
    segmentation: str
    horizons_s: tuple[float, ...]
    mean: np.ndarray  # (horizons, OBSERVED_BINS), fraction; NaN where no anticipation falls
    stderr: np.ndarray  # (horizons, OBSERVED_BINS), NaN with fewer than two folds
    overall: float  # mean over horizons of the fold-mean macro F1 over all bins


def observed_time_scores(con) -> list[ObservedTimeScores]:
    """Every (method, segmentation) of the `anticipations` view, best overall first; [] when the
    catalog has no anticipations."""
    if not has_relation(con, "anticipations"):
        return []
    rows = query_rows(con, OBSERVED_SQL, (OBSERVED_BINS, OBSERVED_RATE_HZ, OBSERVED_BINS - 1))
    index = {name: k for k, name in enumerate(SUB_ACTIVITIES)}
    unknown = sorted({v for r in rows for v in (r["truth"], r["predicted"]) if v not in index})
    if unknown:
        raise InputError(
            "anticipations",
            "sub_activity",
            f"labels {', '.join(map(str, unknown))}",
            f"one of {', '.join(SUB_ACTIVITIES)}",
        )
    n = len(SUB_ACTIVITIES)
    confusion: dict[tuple, np.ndarray] = {}  # (method, segmentation, horizon, fold) -> (bins, n, n)
    for r in rows:
        key = (r["method"], r["segmentation"], r["horizon_s"], r["fold"])
        counts = confusion.setdefault(key, np.zeros((OBSERVED_BINS, n, n), dtype=np.int64))
        counts[max(int(r["bin"]), 0), index[r["truth"]], index[r["predicted"]]] += int(r["frames"])
    results = []
    for method, segmentation in {(m, s) for m, s, _, _ in confusion}:
        horizons_s = tuple(sorted({h for m, s, h, _ in confusion if (m, s) == (method, segmentation)}))
        mean = np.full((len(horizons_s), OBSERVED_BINS), math.nan)
        stderr = np.full_like(mean, math.nan)
        overall = []
        for i, horizon in enumerate(horizons_s):
            folds = [c for (m, s, h, _), c in confusion.items() if (m, s, h) == (method, segmentation, horizon)]
            overall.append(mean_and_stderr([scores_from_confusion(c.sum(axis=0)).macro_f1 for c in folds])[0])
            for b in range(OBSERVED_BINS):
                f1 = [scores_from_confusion(c[b]).macro_f1 for c in folds if c[b].sum() > 0]
                if f1:
                    mean[i, b], stderr[i, b] = mean_and_stderr(f1)
        results.append(ObservedTimeScores(method, segmentation, horizons_s, mean, stderr, float(np.mean(overall))))
    rank = {m: i for i, m in enumerate(METHODS)}
    return sorted(results, key=lambda r: (-r.overall, rank.get(r.method, len(rank)), r.method, r.segmentation))


def observed_time_markdown(scores: list[ObservedTimeScores]) -> str:
    """Per (method, segmentation) and horizon, the mean of the tenths' macro F1 over the first and
    the second half of the sessions and in the last tenth, in %; "—" where no tenth has any."""
    horizons_s = sorted({h for s in scores for h in s.horizons_s})
    titles = [f"{h:g} s: {part}" for h in horizons_s for part in ("1st half", "2nd half", "last tenth")]
    lines = header_lines(["method"], titles)
    half = OBSERVED_BINS // 2
    for s in scores:
        cells = []
        for h in horizons_s:
            row = s.mean[s.horizons_s.index(h)] if h in s.horizons_s else np.full(OBSERVED_BINS, math.nan)
            for part in (row[:half], row[half:], row[-1:]):
                known = part[~np.isnan(part)]
                cells.append(f"{100 * known.mean():.1f}" if known.size else "—")
        lines.append(markdown_row([row_name(s.method, s.segmentation), *cells]))
    return "\n".join(lines) + "\n"


def observed_time_file(scores: ObservedTimeScores, best: bool) -> str:
    """The best one's PNG keeps the figure's own name; another's is named by its method and segmentation."""
    return (
        "anticipation_observed_time.png"
        if best
        else f"anticipation_observed_time_{scores.method}_{scores.segmentation}.png"
    )


def write_observed_time_figure(scores: ObservedTimeScores, out_dir: Path, note: str = "", best: bool = True) -> Path:
    """Fig. 12 of one (method, segmentation) as PNG."""
    from matplotlib.figure import Figure

    name = row_name(scores.method, scores.segmentation)
    title = titled(f"Fig. 12: sub-activity macro F1 against observed time ({name})", note)
    fig = Figure(figsize=(8.0, 4.5), dpi=DPI)
    ax = fig.add_subplot()
    centres = 100.0 * (np.arange(OBSERVED_BINS) + 0.5) / OBSERVED_BINS
    for i, horizon in enumerate(scores.horizons_s):
        ax.errorbar(
            centres,
            100 * scores.mean[i],
            yerr=100 * np.nan_to_num(scores.stderr[i]),
            marker="o",
            capsize=3,
            label=f"{horizon:g} s ahead",
        )
    ax.set_xlim(0, 100)
    ax.set_ylim(0, 100)
    ax.set_xlabel(f"observed time (% of the session, bins of {100 // OBSERVED_BINS}%)")
    ax.set_ylabel("sub-activity macro F1 (%)")
    ax.grid(alpha=0.3)
    ax.legend(frameon=False)
    ax.set_title(title)
    fig.tight_layout()
    path = out_dir / observed_time_file(scores, best)
    fig.savefig(path, format="png", metadata={**PNG_METADATA, "Title": title})
    return path
