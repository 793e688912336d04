"""report.md with its figures: what data it is, Table 1, Table 2 at each horizon, Fig. 11 and 12,
the next-segment table, the reactive response (robot logs with instructions), the published
figures no table shows, Fig. 8 and 9, and how to reproduce
every number with `atcrf sql`. A workspace without anticipation results (an older one) gets one
line in each anticipation section saying so.

The folder is written beside its final place and renamed into it, so a reader never sees half a
report; the same catalog gives the same bytes (no dates, PNGs without a software stamp).
"""

from __future__ import annotations

import os
import shutil
import tempfile
from pathlib import Path

from reports.anticipation_figures import (
    observed_time_markdown,
    observed_time_scores,
    write_horizon_figures,
    write_observed_time_figure,
)
from reports.catalog_data import DataFacts, data_facts, has_rows
from reports.comparison import Footnotes, header_lines, markdown_row, published_cells, published_label
from reports.confusion import write_confusion_figures
from reports.heatmap_figure import HeatmapExample, write_heatmap_figure
from reports.next_segment_table import load_next_segment_cells, next_segment_markdown
from reports.paper_values import KGS_ABSTRACT, ROBOT_EXPERIMENT, SOURCES, TABLE3, TABLE3_COLUMNS, find_value, rows_of
from reports.response_table import response_markdown
from reports.segmentation_table import segmentation_markdown
from reports.table1 import METRIC_NAMES, TARGET_NAMES, load_summary, table1_markdown
from reports.table2 import horizons, load_anticipation_cells, row_name, table2_markdown
from reports.table3 import load_online_cells, table3_markdown
from reports.timeline import choose_sessions, write_timelines
from reports.trajectory_figure import trajectory_errors, write_trajectory_figure
from stages.errors import InputError, MissingInputError

REPORT_FILE = "report.md"
NO_ANTICIPATION = "No anticipation metrics in this workspace (computed by the anticipation steps of `atcrf run`).\n"
FIGURES_DIR = "figures"
TABLE2_INTRO = (
    "Frame-level labels of the anticipated future; top-3: the true label is among the labels of the three best "
    "distinct hypotheses at that frame. Ground-truth null frames count as misses (the models never anticipate "
    "null); the rows without them are the metrics with suffix `_non_null` (see How to reproduce).\n\n"
)

REPRODUCE_QUERIES = (
    (
        "Table 1 (mean and standard error over folds, latest run)",
        "select segmentation, method, target, metric, round(100 * mean, 1) as mean_pct, "
        "round(100 * stderr, 1) as stderr_pct, folds "
        "from metrics_summary where task = 'detection' order by segmentation, method, target, metric",
    ),
    (
        "micro P/R of the full model per held-out subject",
        "select target, segmentation, subject, round(100 * value, 1) as micro_pr_pct, n from metrics "
        "where task = 'detection' and method = 'full' and metric = 'micro_pr' order by target, segmentation, subject",
    ),
    (
        "Table 2 at every horizon (mean and standard error over folds, latest run)",
        "select horizon_s, target, segmentation, method, metric, round(100 * mean, 1) as mean_pct, "
        "round(100 * stderr, 1) as stderr_pct, folds from metrics_summary where task = 'anticipation' "
        "order by horizon_s, target, segmentation, method, metric",
    ),
    (
        "anticipation top-3 per held-out subject at 3 s of one method (here atcrf_discrete)",
        "select target, segmentation, subject, round(100 * value, 1) as top3_pct, n from metrics "
        "where task = 'anticipation' and method = 'atcrf_discrete' and metric = 'top3' and horizon_s = 3 "
        "order by target, segmentation, subject",
    ),
    (
        "the next-segment table",
        "select target, method, metric, round(100 * mean, 1) as mean_pct, round(100 * stderr, 1) as stderr_pct, "
        "folds from metrics_summary where task = 'next_segment' order by target, method, metric",
    ),
    (
        "the confusion counts behind Fig. 8",
        "select target, truth, predicted, count(*) as n from predictions where method = 'full' "
        "and segmentation = 'ground_truth' and truth is not null group by all order by all",
    ),
    (
        "one session's labels behind Fig. 9",
        "select segmentation, method, start_frame, end_frame, predicted, truth from predictions "
        "where session_id = 'SESSION' and target = 'sub_activity' order by segmentation, method, start_frame",
    ),
)

# only for catalogs that have the view (older ones do not)
ANTICIPATIONS_QUERY = (
    "one session's anticipated runs behind Fig. 12 (top-3 hypotheses, truth beside)",
    "select method, segmentation, horizon_s, observed_until_frame, rank, weight, first_frame, last_frame, "
    "sub_activity, truth from anticipations where session_id = 'SESSION' order by all",
)


def header(facts: DataFacts) -> str:
    if facts.simulated:
        kind = "**simulated** data (every session comes from atcrf's simulator)"
    elif facts.partly_simulated:
        kind = f"**partly simulated** data ({facts.simulated_sessions} of {facts.sessions} sessions simulated)"
    else:
        kind = "recorded data (no simulated session)"
    folds = ", ".join(facts.folds)
    lines = [
        "# atcrf report",
        "",
        f"- Data: {kind}.",
        f"- Sessions: {facts.sessions}; folds: {len(facts.folds)} (leave one subject out; held-out subjects {folds}).",
        f"- Results of run {facts.run_id}."
        if facts.run_id is not None
        else "- Results not stamped by a run (no run in the ledger).",
    ]
    if facts.simulated or facts.partly_simulated:
        lines.append(
            '- Figures marked "simulated" measure atcrf on simulated data: they are not comparable with the papers\' '
            "figures on CAD-120."
        )
    return "\n".join(lines) + "\n"


TABLE3_METHOD_NAMES = {
    "chance": "chance",
    "kgs_online": "KGS online",
    "atcrf_discrete": "ATCRF-discrete",
    "atcrf": "ATCRF",
}


def published_section() -> str:
    """The published figures that no table of ours stands beside (Table 3: online detection, not
    computed by atcrf yet; the robot experiment; KGS's own end-to-end figures), and the papers."""
    notes = Footnotes("pub")
    lines = [
        "## Published figures without a row of ours",
        "",
        "Table 3 of the ATCRF paper: online detection of the past (each past segment labelled without its "
        "future), ground-truth segmentation, the three most recent past segments scored, mean ± standard error, %.",
        "",
        *header_lines(["method", "figures"], [f"{TARGET_NAMES[t]} {METRIC_NAMES[m]}" for t, m in TABLE3_COLUMNS]),
    ]
    for segmentation, method in rows_of(TABLE3):
        values = [find_value(TABLE3, segmentation, method, t, m) for t, m in TABLE3_COLUMNS]
        lines.append(
            markdown_row(
                [TABLE3_METHOD_NAMES.get(method, method), published_label(values, notes), *published_cells(values)]
            )
        )
    robot = ROBOT_EXPERIMENT
    kgs = ", ".join(f"{TARGET_NAMES[v.target]} {v.percent:.1f}%" for v in KGS_ABSTRACT)
    lines += [
        "",
        f"- Robot experiment: {robot.decisions} pour-or-wait decisions ({robot.tasks} tasks, "
        f"{robot.instructions_per_task} instructions each), {robot.success_percent:.1f}% correct: {robot.failures} "
        f"failures, {robot.false_negatives} of them false negatives. {robot.source}.",
        f"- KGS's own model without ground-truth segmentation, micro P/R: {kgs}. {KGS_ABSTRACT[0].where()}.",
        "",
        "Sources:",
        "",
        *(f"- {short}: {citation}." for short, citation in SOURCES.items()),
        "",
        notes.markdown(),
    ]
    return "\n".join(lines) + "\n"


PAPER_FIG12 = ("full", "heuristic")  # the paper's Fig. 12 is of its full model


def observed_time_section(con, facts: DataFacts, figures: Path) -> str:
    """Fig. 12 of the best (method, segmentation) of the `anticipations` view and of the paper's
    full model over the heuristic past, and the halves table of every one."""
    scores = observed_time_scores(con)
    title = "Macro F1 against observed time (Fig. 12)"
    if not scores:
        return figures_section(
            title, {}, {}, "No anticipations in the catalog (view `anticipations`): nothing to draw."
        )
    drawn = [scores[0], *(s for s in scores[1:] if (s.method, s.segmentation) == PAPER_FIG12)]
    paths = {
        row_name(s.method, s.segmentation): write_observed_time_figure(s, figures, facts.figure_note(), best=i == 0)
        for i, s in enumerate(drawn)
    }
    captions = {name: f"sub-activity macro F1 against observed time, {name}" for name in paths}
    return (
        figures_section(title, paths, captions, "")
        + f"\nDrawn for the method with the highest sub-activity macro F1 over the horizons ({next(iter(paths))})"
        + (" and for the paper's full model over the heuristic past" if len(drawn) > 1 else "")
        + "; observed time in tenths of each session's duration; each anticipation's best hypothesis scored. "
        "Every method, sub-activity macro F1 (%), mean of the tenths' fold means:\n\n" + observed_time_markdown(scores)
    )


def trajectory_section(con, facts: DataFacts, figures: Path) -> str:
    """Fig. 13 from the `trajectory_errors` view."""
    errors = trajectory_errors(con)
    title = "Trajectory error against progress (Fig. 13)"
    if errors is None:
        return figures_section(title, {}, {}, "No trajectory errors in the catalog (view `trajectory_errors`).")
    path = write_trajectory_figure(errors, figures, note=facts.figure_note())
    return (
        figures_section(title, {"mhd": path}, {"mhd": "trajectory MHD (cm) against progress"}, "")
        + f"\nThe moved object's modified Hausdorff distance between anticipated and true trajectory, mean over "
        f"the folds of each fold's mean over {errors.queries} (method, query, horizon) rows; the top particle "
        "(full_map), the weighted mean (full_mean) and the constant-velocity Kalman baselines.\n"
    )


def heatmap_section(example: HeatmapExample | None, facts: DataFacts, figures: Path) -> str:
    """Fig. 10 of one session (chosen by the caller, who has the fold's motion model)."""
    title = "Affordance heatmap and sampled trajectories (Fig. 10)"
    if example is None:
        return figures_section(title, {}, {}, "No fitted motion model or no session carrying an object to draw.")
    path = write_heatmap_figure(example, figures, note=facts.figure_note())
    return figures_section(title, {"heatmap": path}, {"heatmap": f"heatmap, session {example.session_id}"}, "")


def anticipation_parts(con, facts: DataFacts, figures: Path, heatmap: HeatmapExample | None = None) -> list[str]:
    """Table 2 at each horizon, Fig. 11, Fig. 12 and the next-segment table; one line each when
    the workspace has no such results."""
    cells = load_anticipation_cells(con)
    table2 = (
        TABLE2_INTRO + "\n".join(f"### {h:g} s ahead\n\n" + table2_markdown(cells, h, facts) for h in horizons(cells))
        if cells
        else NO_ANTICIPATION
    )
    horizon_figures = write_horizon_figures(cells, figures, note=facts.figure_note())
    next_segment = load_next_segment_cells(con)
    online = load_online_cells(con)
    return [
        "## Table 2: anticipation (mean ± standard error over folds, %)\n\n" + table2,
        figures_section(
            "Top-3 and macro F1 against horizon (Fig. 11)",
            horizon_figures,
            {t: f"top-3 and macro F1 against horizon, {t}" for t in horizon_figures},
            NO_ANTICIPATION,
        ),
        observed_time_section(con, facts, figures),
        trajectory_section(con, facts, figures),
        heatmap_section(heatmap, facts, figures),
        "## Table 3: online detection of the past (mean ± standard error over folds, %)\n\n"
        "With the ground-truth segmentation, each past segment labelled when it ends from its own frames and the "
        "past; scored on the three most recent past segments at each anticipation point.\n\n"
        + (table3_markdown(online, facts) if online else "No online-detection metrics in this workspace.\n"),
        "## Next-segment anticipation beside S-RNN\n\n"
        "With the ground-truth segmentation, at the end of each segment, the labels of the next one, scored per "
        "segment (mean ± standard error over folds, %).\n\n"
        + (
            next_segment_markdown(next_segment, facts)
            if next_segment
            else "No next-segment metrics in this workspace.\n"
        ),
    ]


def figures_section(title: str, figures: dict[str, Path], captions: dict[str, str], missing: str) -> str:
    lines = [f"## {title}", ""]
    if not figures:
        lines.append(missing)
    for key, path in figures.items():
        lines += [f"![{captions[key]}]({FIGURES_DIR}/{path.name})", ""]
    return "\n".join(lines).rstrip("\n") + "\n"


def reproduce_section(workspace: Path, example_session: str, anticipations: bool) -> str:
    lines = [
        "## How to reproduce",
        "",
        "```sh",
        f"atcrf run --workspace {workspace}",
        f"atcrf report --workspace {workspace}",
        "```",
        "",
    ]
    for what, sql in REPRODUCE_QUERIES + ((ANTICIPATIONS_QUERY,) if anticipations else ()):
        sql = sql.replace("SESSION", example_session)
        lines += [f"{what}:", "", "```sh", f'atcrf sql --workspace {workspace} "{sql}"', "```", ""]
    return "\n".join(lines)


def segmentation_part(con, facts: DataFacts) -> list[str]:
    table = segmentation_markdown(con, facts)
    if table is None:
        return []
    return ["## Segmentation quality (Table 1 rows without ground-truth segmentation)\n\n" + table]


def response_part(con, facts: DataFacts) -> list[str]:
    table = response_markdown(con, facts)
    if table is None:
        return []
    return ["## Reactive response (paper section 8.4)\n\n" + table]


def build_report(
    con, out_dir: Path, workspace: Path, sessions_glob: str | None = None, heatmap: HeatmapExample | None = None
) -> Path:
    """Write report.md and figures/ into the (existing, empty) folder out_dir."""
    summary = load_summary(con)
    if not summary:
        raise MissingInputError(
            f"{workspace} has no detection metrics yet: run `atcrf run --workspace {workspace}` first"
        )
    facts = data_facts(con)
    figures = out_dir / FIGURES_DIR
    figures.mkdir()
    confusion = write_confusion_figures(con, figures, note=facts.figure_note())
    sessions = choose_sessions(con, sessions_glob)
    timelines = write_timelines(con, figures, sessions, note=facts.figure_note())
    parts = [
        header(facts),
        "## Table 1: detection (mean ± standard error over folds, %)\n\n" + table1_markdown(summary, facts),
        *segmentation_part(con, facts),
        *anticipation_parts(con, facts, figures, heatmap),
        *response_part(con, facts),
        published_section(),
        figures_section(
            "Confusion matrices of the full model (Fig. 8)",
            confusion,
            {t: f"confusion matrix, {t}" for t in confusion},
            "No labelled predictions of the full model.",
        ),
        figures_section(
            "Sub-activities along the frames (Fig. 9)",
            timelines,
            {s: f"timeline of session {s}" for s in timelines},
            f"No session with sub-activity predictions matches {sessions_glob!r}."
            if sessions_glob
            else "No session with sub-activity predictions.",
        ),
        reproduce_section(workspace, next(iter(timelines), "SESSION"), has_rows(con, "anticipations")),
    ]
    path = out_dir / REPORT_FILE
    path.write_text("\n".join(parts))
    return path


def write_report(
    catalog: Path,
    dest: Path,
    workspace: Path,
    sessions_glob: str | None = None,
    heatmap: HeatmapExample | None = None,
) -> Path:
    """Build the report into a temporary folder beside `dest`, then rename it into place."""
    import duckdb

    dest.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{dest.name}.", dir=dest.parent))
    try:
        try:
            con = duckdb.connect(str(catalog), read_only=True)
            try:
                build_report(con, tmp, workspace, sessions_glob, heatmap)
            finally:
                con.close()
        except duckdb.Error as exc:
            raise InputError(
                catalog, None, str(exc).splitlines()[0], f"a catalog built by `atcrf run --workspace {workspace}`"
            ) from None
        os.chmod(tmp, 0o755)  # mkdtemp's 0700 would hide the report from other users
        replace_folder(tmp, dest)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return dest / REPORT_FILE


def replace_folder(new: Path, dest: Path) -> None:
    """Put folder `new` at `dest`; an earlier `dest` is moved aside first and removed after."""
    old = None
    if dest.exists():
        old = dest.with_name(f".{dest.name}.old.{os.getpid()}")
        os.replace(dest, old)
    os.replace(new, dest)
    if old is not None:
        shutil.rmtree(old)
