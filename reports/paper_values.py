"""The published figures a report shows beside ours: transcribed by hand from the papers, each
with its paper, table (or section) and row, in percent, mean and standard error as printed.

Which row of ours each published row stands beside (`PaperValue.method`, `.segmentation`):
- ATCRF Table 1 (detection), ground-truth segmentation: "chance" -> chance, "max class" ->
  max_class, "full model (all features)" -> full, "only additive features" -> additive; "KGS"
  (the earlier paper's model) -> kgs, a row of the paper only (atcrf has no KGS model).
- ATCRF Table 1 without ground-truth segmentation, all the full model over a segmentation of
  its own: "DP seg." -> (dp, full), "DP seg. + moves" -> (dp_moves, full), "heuristic seg.
  (KGS)" -> (heuristic, full), "DP seg. + moves + heuristic seg." -> (combined, full).
- ATCRF Table 2 (anticipation, 3 s), the baselines over KGS's heuristic past segmentation:
  "chance" -> chance, "nearest-neighbour exemplar" -> nn_exemplar, "KGS + co-occurrence" ->
  co_occurrence, "ATCRF-discrete (no trajectories)" -> atcrf_discrete, "ATCRF (fixed past
  segmentation)" -> atcrf, all with segmentation heuristic; "full (past and future graph
  structure sampled)" -> full, whose past comes from DP + moves (segmentation dp_moves). Our
  markov row is ours only. full_no_types has no printed figure: the paper says only that without
  object types the full model's micro P/R drops by at most 0.3 points (NO_TYPES_NOTE).
- ATCRF abstract: the full model's top-3 sub-activity anticipation ("activity anticipation
  accuracy", whether one of the top three anticipations happened) at 1 and 10 s; its 3 s figure,
  74.4, is Table 2's full row.
- ATCRF Table 3 (online detection of the past, ground-truth segmentation): "chance" -> chance,
  "KGS online" -> kgs_online, "ATCRF-discrete" -> atcrf_discrete, "ATCRF" -> atcrf (task
  online_detection; atcrf computes no such rows yet).
- ATCRF section 8.4: the robot's pour-or-wait decisions (ROBOT_EXPERIMENT).
- KGS abstract: its own end-to-end model without ground-truth segmentation -> kgs_end_to_end.
- S-RNN (CVPR 2016), next-segment anticipation on CAD-120: the multi-task S-RNN's macro F1 ->
  srnn_multitask, the published row our next_segment rows are compared with. Its figures are
  the ones issue 14 quotes as the best published on that protocol; the number of the S-RNN
  table they are printed in was not checked where this was written, so `table` names the table
  by its content. GPNN (ECCV 2018) and LIGHTEN use other splits and are not listed.
"""

from __future__ import annotations

from dataclasses import dataclass

# each paper's short name (the footnotes') and its full citation (the report's list of sources)
ATCRF = "Koppula and Saxena, TPAMI 2016"
KGS = "Koppula, Gupta and Saxena, IJRR 2013"
SRNN = "Jain, Zamir, Savarese and Saxena, CVPR 2016 (S-RNN)"
SOURCES = {
    ATCRF: 'H. S. Koppula and A. Saxena, "Anticipating human activities using object affordances for reactive robotic '
    'response", IEEE TPAMI 38(1), 2016',
    KGS: 'H. S. Koppula, R. Gupta and A. Saxena, "Learning human activities and object affordances from RGB-D videos", '
    "IJRR 32(8), 2013",
    SRNN: 'A. Jain, A. R. Zamir, S. Savarese and A. Saxena, "Structural-RNN: deep learning on spatio-temporal graphs", '
    "CVPR 2016",
}

NO_TYPES_NOTE = (
    "the paper prints no row without object types: its micro P/R is at most 0.3 points below the full model's"
)
NOT_COMPARABLE_NOTE = "GPNN (ECCV 2018) and LIGHTEN use other splits, so their figures are not comparable"


@dataclass(frozen=True)
class PaperValue:
    """One published figure in percent and where it is printed."""

    source: str  # the paper's short name, a key of SOURCES
    table: str  # "Table 1", "abstract", "section 8.4", ...
    row: str  # the row as the paper names it
    task: str  # 'detection' | 'anticipation' | 'online_detection' | 'next_segment'
    segmentation: str  # how the paper's row segmented the past, in our names
    method: str  # the row of ours it stands beside, or a name of the paper's own (module docstring)
    target: str
    metric: str
    horizon_s: float | None
    percent: float
    stderr: float | None  # None where the paper prints none

    def text(self) -> str:
        return f"{self.percent:.1f}" if self.stderr is None else f"{self.percent:.1f} ± {self.stderr:.1f}"

    def where(self) -> str:
        """The footnote naming the figure's place: paper, table, row."""
        return f'{self.source}, {self.table}, row "{self.row}"'


Figures = tuple[tuple[float, float], ...]  # (mean, stderr) per column

# --- ATCRF Table 1: detection, 4-fold, mean (stderr) -------------------------------------------
TABLE1_COLUMNS = tuple(
    (target, metric)
    for target in ("affordance", "sub_activity", "activity")
    for metric in ("micro_pr", "macro_precision", "macro_recall")
)
# (our segmentation, our method, the paper's row, figures in TABLE1_COLUMNS' order)
TABLE1_ROWS: tuple[tuple[str, str, str, Figures], ...] = (
    (
        "ground_truth",
        "chance",
        "chance",
        (
            (8.3, 0.0),
            (8.3, 0.0),
            (8.3, 0.0),
            (10.0, 0.0),
            (10.0, 0.0),
            (10.0, 0.0),
            (10.0, 0.0),
            (10.0, 0.0),
            (10.0, 0.0),
        ),
    ),
    (
        "ground_truth",
        "max_class",
        "max class",
        (
            (65.7, 1.0),
            (65.7, 1.0),
            (8.3, 0.0),
            (29.2, 0.2),
            (29.2, 0.2),
            (10.0, 0.0),
            (10.0, 0.0),
            (10.0, 0.0),
            (10.0, 0.0),
        ),
    ),
    (
        "ground_truth",
        "kgs",
        "KGS",
        (
            (91.8, 0.4),
            (90.4, 2.5),
            (74.2, 3.1),
            (86.0, 0.9),
            (84.2, 1.3),
            (76.9, 2.6),
            (84.7, 2.4),
            (85.3, 2.0),
            (84.2, 2.5),
        ),
    ),
    (
        "ground_truth",
        "full",
        "full model (all features)",
        (
            (93.9, 0.4),
            (89.2, 1.3),
            (82.5, 2.0),
            (89.3, 0.9),
            (87.9, 1.8),
            (84.9, 1.5),
            (93.5, 3.0),
            (95.0, 2.3),
            (93.3, 3.1),
        ),
    ),
    (
        "ground_truth",
        "additive",
        "only additive features",
        (
            (92.0, 0.5),
            (84.2, 2.2),
            (72.4, 1.2),
            (86.5, 0.6),
            (84.2, 1.3),
            (78.7, 1.9),
            (90.3, 3.8),
            (92.8, 2.7),
            (90.0, 3.9),
        ),
    ),
    (
        "dp",
        "full",
        "DP seg.",
        (
            (83.6, 1.1),
            (70.5, 2.3),
            (53.6, 4.0),
            (71.5, 1.4),
            (71.0, 3.2),
            (60.1, 3.7),
            (80.6, 4.1),
            (86.1, 2.5),
            (80.0, 4.2),
        ),
    ),
    (
        "dp_moves",
        "full",
        "DP seg. + moves",
        (
            (84.2, 0.9),
            (72.6, 2.3),
            (58.4, 5.3),
            (71.2, 1.1),
            (70.6, 3.7),
            (61.5, 4.5),
            (83.1, 5.2),
            (88.0, 3.4),
            (82.5, 5.4),
        ),
    ),
    (
        "heuristic",
        "full",
        "heuristic seg. (KGS)",
        (
            (83.9, 1.5),
            (75.9, 4.6),
            (64.2, 4.0),
            (68.2, 0.3),
            (71.1, 1.9),
            (62.2, 4.1),
            (80.6, 1.1),
            (81.8, 2.2),
            (80.0, 1.2),
        ),
    ),
    (
        "combined",
        "full",
        "DP seg. + moves + heuristic seg.",
        (
            (85.4, 0.7),
            (77.0, 2.9),
            (67.4, 3.3),
            (70.3, 0.6),
            (74.8, 1.6),
            (66.2, 3.4),
            (83.1, 3.0),
            (87.0, 3.6),
            (82.7, 3.1),
        ),
    ),
)

# --- ATCRF Table 2: anticipation 3 s ahead, mean ± stderr ----------------------------------------
TABLE2_COLUMNS = tuple(
    (target, metric) for target in ("sub_activity", "affordance") for metric in ("micro_pr", "macro_f1", "top3")
)
# (our segmentation, our method, the paper's row, figures in TABLE2_COLUMNS' order)
TABLE2_ROWS: tuple[tuple[str, str, str, Figures], ...] = (
    ("heuristic", "chance", "chance", ((10.0, 0.1), (10.0, 0.1), (30.0, 0.1), (8.3, 0.1), (8.3, 0.1), (24.9, 0.1))),
    (
        "heuristic",
        "nn_exemplar",
        "nearest-neighbour exemplar",
        ((22.0, 0.9), (10.6, 0.6), (48.1, 0.5), (48.3, 1.5), (17.2, 1.0), (60.9, 1.1)),
    ),
    (
        "heuristic",
        "co_occurrence",
        "KGS + co-occurrence",
        ((28.6, 1.8), (11.1, 0.4), (34.6, 2.8), (55.9, 1.7), (11.6, 0.4), (62.0, 1.8)),
    ),
    (
        "heuristic",
        "atcrf_discrete",
        "ATCRF-discrete (no trajectories)",
        ((34.3, 0.8), (12.2, 0.2), (44.8, 1.1), (59.5, 1.5), (12.4, 0.3), (67.6, 1.3)),
    ),
    (
        "heuristic",
        "atcrf",
        "ATCRF (fixed past segmentation)",
        ((47.7, 1.6), (37.9, 2.6), (69.2, 2.1), (66.1, 1.9), (36.7, 2.3), (71.3, 1.7)),
    ),
    (
        "dp_moves",
        "full",
        "full (past and future graph structure sampled)",
        ((49.6, 1.4), (40.6, 1.6), (74.4, 1.6), (67.2, 1.1), (41.4, 1.5), (73.2, 1.0)),
    ),
)
TABLE2_HORIZON_S = 3.0
# the abstract's top-3 of the full model at the other horizons (no standard error printed)
ABSTRACT_TOP3 = ((1.0, 84.1), (10.0, 62.2))

# --- ATCRF Table 3: online detection of the past, ground-truth segmentation, mean (stderr) -------
TABLE3_COLUMNS = tuple(
    (target, metric)
    for target in ("sub_activity", "affordance")
    for metric in ("micro_pr", "macro_precision", "macro_recall")
)
TABLE3_ROWS: tuple[tuple[str, str, str, Figures], ...] = (
    ("ground_truth", "chance", "chance", ((10.0, 0.1), (10.0, 0.1), (10.0, 0.1), (8.3, 0.1), (8.3, 0.1), (8.3, 0.1))),
    (
        "ground_truth",
        "kgs_online",
        "KGS online",
        ((80.3, 1.5), (78.0, 1.3), (68.1, 2.6), (89.6, 0.8), (80.7, 2.8), (67.8, 1.4)),
    ),
    (
        "ground_truth",
        "atcrf_discrete",
        "ATCRF-discrete",
        ((84.0, 1.3), (72.2, 2.3), (60.7, 2.3), (87.7, 1.0), (67.9, 2.4), (48.9, 2.6)),
    ),
    ("ground_truth", "atcrf", "ATCRF", ((84.7, 1.4), (80.6, 1.0), (75.6, 2.4), (92.3, 0.7), (84.8, 2.3), (77.1, 1.1))),
)


def _table(
    table: str,
    task: str,
    columns: tuple[tuple[str, str], ...],
    rows: tuple[tuple[str, str, str, Figures], ...],
    horizon_s: float | None = None,
) -> tuple[PaperValue, ...]:
    for _, _, row, figures in rows:
        if len(figures) != len(columns):
            raise ValueError(f"{table} row {row!r}: {len(figures)} figures for {len(columns)} columns")
    return tuple(
        PaperValue(ATCRF, table, row, task, segmentation, method, target, metric, horizon_s, mean, stderr)
        for segmentation, method, row, figures in rows
        for (target, metric), (mean, stderr) in zip(columns, figures)
    )


TABLE1 = _table("Table 1", "detection", TABLE1_COLUMNS, TABLE1_ROWS)
TABLE2 = _table("Table 2", "anticipation", TABLE2_COLUMNS, TABLE2_ROWS, TABLE2_HORIZON_S) + tuple(
    PaperValue(
        ATCRF,
        'abstract ("activity anticipation accuracy" of new subjects: one of the top three anticipations happened)',
        "the full model",
        "anticipation",
        "dp_moves",
        "full",
        "sub_activity",
        "top3",
        horizon,
        percent,
        None,
    )
    for horizon, percent in ABSTRACT_TOP3
)
TABLE3 = _table("Table 3", "online_detection", TABLE3_COLUMNS, TABLE3_ROWS)
KGS_ABSTRACT = tuple(
    PaperValue(
        KGS,
        "abstract (accuracy: micro P/R with one label per item)",
        "KGS with labelings over alternative heuristic segmentations as latent variables",
        "detection",
        "heuristic",
        "kgs_end_to_end",
        target,
        "micro_pr",
        None,
        percent,
        None,
    )
    for target, percent in (("affordance", 79.4), ("sub_activity", 63.4), ("activity", 75.0))
)
SRNN_NEXT_SEGMENT = tuple(
    PaperValue(
        SRNN,
        "its CAD-120 results table, anticipation F1 columns",
        "S-RNN multi-task",
        "next_segment",
        "ground_truth",
        "srnn_multitask",
        target,
        "macro_f1",
        None,
        percent,
        None,
    )
    for target, percent in (("sub_activity", 65.6), ("affordance", 80.9))
)
PAPER_VALUES = TABLE1 + TABLE2 + TABLE3 + KGS_ABSTRACT + SRNN_NEXT_SEGMENT


def find_value(
    values: tuple[PaperValue, ...],
    segmentation: str,
    method: str,
    target: str,
    metric: str,
    horizon_s: float | None = None,
) -> PaperValue | None:
    """The figure of `values` at that place, or None where the paper prints none."""
    key = (segmentation, method, target, metric, horizon_s)
    return next((v for v in values if (v.segmentation, v.method, v.target, v.metric, v.horizon_s) == key), None)


def rows_of(values: tuple[PaperValue, ...], horizon_s: float | None = None) -> list[tuple[str, str]]:
    """The (segmentation, method) rows of `values` at the horizon, in the paper's order."""
    return list(dict.fromkeys((v.segmentation, v.method) for v in values if v.horizon_s == horizon_s))


@dataclass(frozen=True)
class RobotExperiment:
    """Section 8.4: the PR2 pours water into the cup unless one of its top-3 anticipations is an
    interaction with the cup; scored over a new subject's tasks."""

    source: str
    tasks: int
    instructions_per_task: int
    decisions: int
    success_percent: float
    failures: int
    false_negatives: int  # a cup interaction anticipated that did not happen


ROBOT_EXPERIMENT = RobotExperiment(
    source=f"{ATCRF}, section 8.4",
    tasks=10,
    instructions_per_task=4,
    decisions=40,
    success_percent=85.0,
    failures=6,
    false_negatives=3,
)
