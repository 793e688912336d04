"""report.md with its figures: what data it is, Table 1, the published figures, Fig. 8 and 9,
and how to reproduce every number with `atcrf sql`.

The folder is written beside its final place and renamed into it, so a reader never sees half a
report; the same catalog gives the same bytes (no dates, PNGs without a software stamp).
"""

from __future__ import annotations

import os
import shutil
import tempfile
from pathlib import Path

from reports.catalog_data import DataFacts, data_facts
from reports.confusion import write_confusion_figures
from reports.paper_values import ANTICIPATION, DETECTION, UNAVAILABLE
from reports.segmentation_table import segmentation_markdown
from reports.table1 import METHOD_NAMES, METRIC_NAMES, SEGMENTATION_NAMES, TARGET_NAMES, load_summary, table1_markdown
from reports.timeline import choose_sessions, write_timelines
from stages.errors import InputError, MissingInputError

REPORT_FILE = "report.md"
FIGURES_DIR = "figures"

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
        "where method = 'full' and metric = 'micro_pr' order by target, segmentation, subject",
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


def published_section() -> str:
    """Every figure of reports.paper_values, grouped by where it was read."""
    lines = ["## Published figures", ""]
    by_source: dict[tuple[str, str, str, str], list[str]] = {}
    for v in DETECTION:
        key = (v.source, v.note, v.segmentation, v.method)
        by_source.setdefault(key, []).append(f"{TARGET_NAMES[v.target]} {METRIC_NAMES[v.metric]} {v.percent:.1f}%")
    for (source, note, segmentation, method), figures in by_source.items():
        row = f"{SEGMENTATION_NAMES.get(segmentation, segmentation)} / {METHOD_NAMES.get(method, method)}"
        lines.append(
            f"- Detection: {', '.join(figures)}. {source}. {note}. "
            f"Shown in Table 1 under the row {row} when it is computed."
        )
    for source in dict.fromkeys(v.source for v in ANTICIPATION):
        figures = [f"{v.percent:.1f}% at {v.horizon_s:g} s" for v in ANTICIPATION if v.source == source]
        lines.append(f"- Anticipation: {', '.join(figures)}. {source}.")
    lines += ["", f"Everything else: {UNAVAILABLE}"]
    return "\n".join(lines) + "\n"


def figures_section(title: str, figures: dict[str, Path], captions: dict[str, str], missing: str) -> str:
    lines = [f"## {title}", ""]
    if not figures:
        lines.append(missing)
    for key, path in figures.items():
        lines += [f"![{captions[key]}]({FIGURES_DIR}/{path.name})", ""]
    return "\n".join(lines).rstrip("\n") + "\n"


def reproduce_section(workspace: Path, example_session: str) -> str:
    lines = [
        "## How to reproduce",
        "",
        "```sh",
        f"atcrf run --workspace {workspace}",
        f"atcrf report --workspace {workspace}",
        "```",
        "",
    ]
    for what, sql in REPRODUCE_QUERIES:
        sql = sql.replace("SESSION", example_session)
        lines += [f"{what}:", "", "```sh", f'atcrf sql --workspace {workspace} "{sql}"', "```", ""]
    return "\n".join(lines)


def segmentation_part(con, facts: DataFacts) -> list[str]:
    table = segmentation_markdown(con, facts)
    if table is None:
        return []
    return ["## Segmentation quality (Table 1 rows without ground-truth segmentation)\n\n" + table]


def build_report(con, out_dir: Path, workspace: Path, sessions_glob: str | None = None) -> Path:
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
        reproduce_section(workspace, next(iter(timelines), "SESSION")),
    ]
    path = out_dir / REPORT_FILE
    path.write_text("\n".join(parts))
    return path


def write_report(catalog: Path, dest: Path, workspace: Path, sessions_glob: str | None = None) -> Path:
    """Build the report into a temporary folder beside `dest`, then rename it into place."""
    import duckdb

    dest.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{dest.name}.", dir=dest.parent))
    try:
        try:
            con = duckdb.connect(str(catalog), read_only=True)
            try:
                build_report(con, tmp, workspace, sessions_glob)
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
