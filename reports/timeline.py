"""Per-session sub-activity strips along the frames (the paper's Fig. 9), one PNG per session.

The top strip is the ground truth (the ground-truth segmentation's true labels); below it one
strip per (segmentation, method) of the predictions table, in Table 1's order. Colours are the
export palette's, so a sub-activity looks the same here, in Foxglove and in Rerun.
"""

from __future__ import annotations

import fnmatch
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from reports.catalog_data import ordered, query_rows
from reports.confusion import titled
from reports.table1 import METHOD_NAMES, METHODS, SEGMENTATION_NAMES, SEGMENTATIONS
from schemas.vocab import SUB_ACTIVITIES

FIGURE_WIDTH_IN = 10.0
DPI = 100
PNG_METADATA = {"Software": None}


@dataclass(frozen=True)
class Strip:
    """One row of the figure: 1-based inclusive frame ranges and the sub-activity of each."""

    name: str
    start_frames: np.ndarray
    end_frames: np.ndarray
    labels: tuple[str, ...]


def session_strips(con, session_id: str) -> list[Strip]:
    rows = query_rows(
        con,
        # the union holds the ground-truth and the detected segmentations
        "select segmentation, method, start_frame, end_frame, predicted, truth from ("
        "select * from predictions union all by name select * from segment_predictions) "
        "where session_id = ? and target = 'sub_activity' order by segmentation, method, start_frame",
        (session_id,),
    )
    strips = []
    truth = {
        (r["start_frame"], r["end_frame"]): r["truth"]
        for r in rows
        if r["segmentation"] == "ground_truth" and r["truth"] is not None
    }
    if truth:
        strips.append(strip("ground truth", sorted(truth.items())))
    for segmentation in ordered((r["segmentation"] for r in rows), SEGMENTATIONS):
        for method in ordered((r["method"] for r in rows if r["segmentation"] == segmentation), METHODS):
            mine = [
                ((r["start_frame"], r["end_frame"]), r["predicted"])
                for r in rows
                if (r["segmentation"], r["method"]) == (segmentation, method)
            ]
            name = f"{METHOD_NAMES.get(method, method)}, {SEGMENTATION_NAMES.get(segmentation, segmentation)}"
            strips.append(strip(name, mine))
    return strips


def strip(name: str, ranges_labels: list[tuple[tuple[int, int], str]]) -> Strip:
    bounds = np.array([r for r, _ in ranges_labels], dtype=np.int64).reshape(-1, 2)
    return Strip(name, bounds[:, 0], bounds[:, 1], tuple(label for _, label in ranges_labels))


def sub_activity_colours(labels: tuple[str, ...]) -> np.ndarray:
    """(n, 4) RGBA in 0..1 from the export palette; a label outside the vocabulary is grey."""
    from stages.export.palette import SUB_ACTIVITY_RGBA, rgba_lookup

    index = {name: k for k, name in enumerate(SUB_ACTIVITIES)}
    return rgba_lookup(SUB_ACTIVITY_RGBA, np.array([index.get(label, -1) for label in labels], dtype=np.int64)) / 255.0


def plot_timeline(title: str, strips: list[Strip], path: Path) -> None:
    from matplotlib.figure import Figure
    from matplotlib.patches import Patch

    fig = Figure(figsize=(FIGURE_WIDTH_IN, max(2.4, 1.2 + 0.45 * len(strips))), dpi=DPI)
    ax = fig.add_subplot()
    for row, s in enumerate(strips):
        spans = list(zip((s.start_frames - 0.5).tolist(), (s.end_frames - s.start_frames + 1).tolist()))
        ax.broken_barh(
            spans, (row - 0.4, 0.8), facecolors=sub_activity_colours(s.labels), edgecolor="white", linewidth=0.5
        )
    ax.set_yticks(range(len(strips)), [s.name for s in strips])
    ax.set_ylim(len(strips) - 0.5, -0.5)
    last = max(int(s.end_frames.max()) for s in strips)
    ax.set_xlim(0.5, last + 0.5)
    ax.set_xlabel("frame")
    ax.set_title(title)
    present = ordered((label for s in strips for label in s.labels), SUB_ACTIVITIES)
    handles = [Patch(facecolor=c, label=label) for label, c in zip(present, sub_activity_colours(tuple(present)))]
    ax.legend(
        handles=handles, loc="upper left", bbox_to_anchor=(1.01, 1.0), frameon=False, fontsize=8, title="sub-activity"
    )
    fig.tight_layout()
    fig.savefig(path, format="png", metadata={**PNG_METADATA, "Title": title})


def labelled_sessions(con) -> list[dict]:
    """Sessions with sub-activity predictions, with their activity, by session id."""
    return query_rows(
        con,
        "select s.session_id, s.activity from sessions s where s.session_id in "
        "(select session_id from predictions where target = 'sub_activity') order by s.activity, s.session_id",
    )


def choose_sessions(con, pattern: str | None = None) -> list[str]:
    """The sessions matching the glob `pattern`, or by default the first session of each activity."""
    sessions = labelled_sessions(con)
    if pattern is not None:
        return sorted(r["session_id"] for r in sessions if fnmatch.fnmatchcase(r["session_id"], pattern))
    first: dict[str, str] = {}
    for r in sessions:
        first.setdefault(r["activity"], r["session_id"])
    return list(first.values())


def write_timelines(con, out_dir: Path, session_ids: list[str], note: str = "") -> dict[str, Path]:
    """session id -> PNG path; `note` (e.g. "simulated data") goes under each title."""
    activity = {r["session_id"]: r["activity"] for r in labelled_sessions(con)}
    figures = {}
    for session_id in session_ids:
        strips = session_strips(con, session_id)
        if not strips:
            continue
        path = out_dir / f"timeline_{session_id}.png"
        title = f"session {session_id} ({activity.get(session_id, 'activity unknown').replace('_', ' ')})"
        plot_timeline(titled(title, note), strips, path)
        figures[session_id] = path
    return figures
