"""The published figures a report may show beside ours, each with where it was read.

Only figures read in the papers' own text are listed. The full tables (Table 1 of the ATCRF
paper, the result tables of KGS) were not available where this was written: their cells are
shown as "—" in the report, with UNAVAILABLE as the footnote. Add a figure here only with its
paper, table and row.
"""

from __future__ import annotations

from dataclasses import dataclass

KGS = (
    'Koppula, Gupta and Saxena, "Learning human activities and object affordances from RGB-D videos", IJRR 32(8), 2013'
)
ATCRF = (
    'Koppula and Saxena, "Anticipating human activities using object affordances for reactive robotic response", '
    "TPAMI 38(1), 2016"
)

UNAVAILABLE = (
    "not available here: the figures of Table 1 of the ATCRF paper (TPAMI 2016) and of the result tables of "
    "KGS (IJRR 2013) could not be read where this report was built, so only figures stated in the papers' "
    "abstracts are shown."
)


@dataclass(frozen=True)
class DetectionValue:
    """One published detection figure, placed at the Table 1 row it is nearest to."""

    segmentation: str
    method: str
    target: str
    metric: str
    percent: float
    source: str  # paper, table or section, row
    note: str  # how it relates to our row


@dataclass(frozen=True)
class AnticipationValue:
    """One published anticipation figure: whether the true future was among the top 3 predictions."""

    horizon_s: float
    percent: float
    source: str


_KGS_END_TO_END = (
    "KGS's own model (not the ATCRF) with labelings over alternative heuristic temporal segmentations as latent "
    "variables, no ground-truth segmentation; the abstract calls it accuracy, "
    "which is micro P/R with one label per item"
)

DETECTION: tuple[DetectionValue, ...] = tuple(
    DetectionValue("heuristic", "full", target, "micro_pr", percent, f"{KGS}, abstract", _KGS_END_TO_END)
    for target, percent in (("affordance", 79.4), ("sub_activity", 63.4), ("activity", 75.0))
)

ANTICIPATION: tuple[AnticipationValue, ...] = tuple(
    AnticipationValue(horizon, percent, f'{ATCRF}, abstract ("activity anticipation accuracy" for new subjects)')
    for horizon, percent in ((1.0, 84.1), (3.0, 74.4), (10.0, 62.2))
)


def detection_value(segmentation: str, method: str, target: str, metric: str) -> DetectionValue | None:
    return next(
        (
            v
            for v in DETECTION
            if (v.segmentation, v.method, v.target, v.metric) == (segmentation, method, target, metric)
        ),
        None,
    )
