"""Small fake-but-valid results (sessions, predictions, detection and anticipation metrics,
anticipations Parquet) and their catalog, for the report tests: no pipeline run needed."""

from __future__ import annotations

from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq

from catalog.build import build_catalog
from pipeline.engine.ledger import Ledger
from schemas.anticipation_tables import ANTICIPATION_METRICS, ANTICIPATIONS_SCHEMA, NON_NULL_SUFFIX
from schemas.detection_tables import METRICS_SCHEMA, PREDICTIONS_SCHEMA
from schemas.tables import SESSIONS_SCHEMA

# session id -> (subject, activity, ground-truth segments (start, end, sub-activity), object affordance per segment)
SESSIONS = {
    "1000000001": (
        "Subject1",
        "picking_objects",
        [(1, 30, "reaching"), (31, 80, "moving"), (81, 120, "placing")],
        ["reachable", "movable", "placeable"],
    ),
    "1000000002": (
        "Subject1",
        "arranging_objects",
        [(1, 40, "reaching"), (41, 90, "moving")],
        ["reachable", "movable"],
    ),
    "3000000001": (
        "Subject3",
        "arranging_objects",
        [(1, 50, "null"), (51, 100, "reaching")],
        ["stationary", "reachable"],
    ),
}
# a robot log (source rosbag): labelled in a fold of its own, outside the cross-validation
ROBOT_LOGS = {"robot_log_01": ("robot", "picking_objects", [(1, 60, "reaching")], ["reachable"])}
FOLDS = {"Subject1": "1", "Subject3": "3", "robot": "robot"}
METHODS = ("chance", "max_class", "additive", "full")
TARGETS = ("sub_activity", "affordance", "activity")
METRICS = ("micro_pr", "macro_precision", "macro_recall", "macro_f1")
# the full model's affordance micro P/R per fold: mean 85.0 %, standard error 5.0 % (by hand)
FULL_AFFORDANCE_MICRO = {"1": 0.8, "3": 0.9}
# segmentation quality per fold: boundary F1 mean 65.0 % ± 5.0, segments ratio mean 1.10 ± 0.10
SEGMENTATION_QUALITY = {
    "1": {"boundary_precision": 0.5, "boundary_recall": 0.7, "boundary_f1": 0.6, "segments_ratio": 1.0},
    "3": {"boundary_precision": 0.7, "boundary_recall": 0.7, "boundary_f1": 0.7, "segments_ratio": 1.2},
}


def wrong(label: str, vocabulary: tuple[str, ...]) -> str:
    return vocabulary[(vocabulary.index(label) + 1) % len(vocabulary)]


def write_sessions(results: Path, simulated: bool, robot: bool = False) -> None:
    (results / "sessions").mkdir(parents=True, exist_ok=True)
    for session_id, (subject, activity, segments, _) in {**SESSIONS, **(ROBOT_LOGS if robot else {})}.items():
        row = {
            "session_id": session_id,
            "subject": subject,
            "activity": activity,
            "n_frames": segments[-1][1],
            "n_objects": 1,
            "object_ids": [1],
            "object_types": ["cup"],
            "duration_s": segments[-1][1] / 14.0,
            "rate_hz": 14.0,
            "source": "rosbag" if subject == "robot" else "simulated-cad120" if simulated else "cad120",
            "source_digest": "0" * 64,
            "simulated": simulated,
            "has_depth": False,
            "has_ground_truth": True,
            "recovered": False,
        }
        pq.write_table(
            pa.Table.from_pylist([row], schema=SESSIONS_SCHEMA), results / "sessions" / f"{session_id}.parquet"
        )


def prediction_rows(session_id: str, method: str, segmentation: str) -> list[dict]:
    """The full model is right everywhere except the first affordance (and everywhere wrong on robot
    logs); chance is wrong everywhere."""
    from schemas.vocab import ACTIVITIES, AFFORDANCES, SUB_ACTIVITIES

    subject, activity, segments, affordances = {**SESSIONS, **ROBOT_LOGS}[session_id]
    fold = FOLDS[subject]
    right = method == "full" and subject != "robot"
    base = {
        "session_id": session_id,
        "subject": subject,
        "fold": fold,
        "method": method,
        "segmentation": segmentation,
        "energy": 0.0,
        "backend": "chain",
    }
    rows = []
    for k, ((start, end, sub), aff) in enumerate(zip(segments, affordances)):
        rows.append(
            {
                **base,
                "target": "sub_activity",
                "segment": k,
                "object_id": -1,
                "start_frame": start,
                "end_frame": end,
                "predicted": sub if right else wrong(sub, SUB_ACTIVITIES),
                "truth": sub,
            }
        )
        rows.append(
            {
                **base,
                "target": "affordance",
                "segment": k,
                "object_id": 1,
                "start_frame": start,
                "end_frame": end,
                "predicted": aff if right and k > 0 else wrong(aff, AFFORDANCES),
                "truth": aff,
            }
        )
    rows.append(
        {
            **base,
            "target": "activity",
            "segment": -1,
            "object_id": -1,
            "start_frame": 1,
            "end_frame": segments[-1][1],
            "predicted": activity if right else wrong(activity, ACTIVITIES),
            "truth": activity,
        }
    )
    return rows


def metric_value(method: str, target: str, metric: str, fold: str) -> float:
    if fold == "robot":
        return 0.0
    if (method, target, metric) == ("full", "affordance", "micro_pr"):
        return FULL_AFFORDANCE_MICRO[fold]
    return (
        0.1 * (METHODS.index(method) + 1)
        + 0.01 * TARGETS.index(target)
        + 0.001 * METRICS.index(metric)
        + (0.02 if fold == "3" else 0.0)
    )


def segmented(segmentation: str, fold: str) -> bool:
    """Which folds have a segmentation's rows: `dp` only fold 1 (a single-fold row), robot logs none."""
    return fold != "robot" and (segmentation != "dp" or fold == "1")


def write_detection_results(
    results: Path, extra_segmentations: tuple[str, ...] = ("heuristic", "dp"), robot: bool = False
) -> None:
    """Predictions and metrics of both folds (and of the robot log's fold with `robot`)."""
    (results / "predictions").mkdir(parents=True, exist_ok=True)
    (results / "metrics").mkdir(parents=True, exist_ok=True)
    (results / "segment_predictions").mkdir(parents=True, exist_ok=True)
    for subject, fold in FOLDS.items():
        if subject == "robot" and not robot:
            continue
        predictions = [
            r
            for s, v in {**SESSIONS, **ROBOT_LOGS}.items()
            if v[0] == subject
            for m in ("chance", "full")
            for r in prediction_rows(s, m, "ground_truth")
        ]
        pq.write_table(
            pa.Table.from_pylist(predictions, schema=PREDICTIONS_SCHEMA),
            results / "predictions" / f"fold-{subject}.parquet",
        )
        segmented_rows = [r for s, v in SESSIONS.items() if v[0] == subject for r in prediction_rows(s, "full", "dp")]
        pq.write_table(
            pa.Table.from_pylist(segmented_rows, schema=PREDICTIONS_SCHEMA),
            results / "segment_predictions" / f"fold-{subject}.parquet",
        )
        rows = [(m, "ground_truth") for m in METHODS] + [("full", s) for s in extra_segmentations if segmented(s, fold)]
        metrics = [
            {
                "method": m,
                "task": "detection",
                "target": t,
                "segmentation": seg,
                "fold": fold,
                "subject": subject,
                "horizon_s": None,
                "metric": metric,
                "value": metric_value(m, t, metric, fold),
                "n": 10,
            }
            for m, seg in rows
            for t in TARGETS
            for metric in METRICS
        ] + [
            {
                "method": "full",
                "task": "detection",
                "target": "segmentation",
                "segmentation": seg,
                "fold": fold,
                "subject": subject,
                "horizon_s": None,
                "metric": metric,
                "value": value,
                "n": 10,
            }
            for seg in extra_segmentations
            if segmented(seg, fold)
            for metric, value in SEGMENTATION_QUALITY[fold].items()
        ]
        pq.write_table(
            pa.Table.from_pylist(metrics, schema=METRICS_SCHEMA), results / "metrics" / f"fold-{subject}.parquet"
        )


ANTICIPATION_METHODS = ("chance", "nn_exemplar", "co_occurrence", "markov", "atcrf_discrete")
ANTICIPATION_SEGMENTATIONS = ("ground_truth", "heuristic")
HORIZONS_S = (1.0, 3.0, 10.0)
ANTICIPATION_TARGETS = ("sub_activity", "affordance")
ANTICIPATION_METRIC_NAMES = ANTICIPATION_METRICS + tuple(m + NON_NULL_SUFFIX for m in ANTICIPATION_METRICS)
# atcrf_discrete, heuristic, sub-activity top-3 at 3 s per fold: 45.0 % ± 5.0 (by hand)
DISCRETE_TOP3 = {"1": 0.40, "3": 0.50}
# next-segment sub-activity macro F1 of atcrf_discrete per fold: 65.0 % ± 5.0
NEXT_SEGMENT_F1 = {"1": 0.60, "3": 0.70}


def anticipation_value(method: str, segmentation: str, target: str, metric: str, horizon_s: float, fold: str) -> float:
    """Folds differ by 0.02, so every cell's mean is the fold-1 value + 0.01 and its standard error 0.01."""
    if fold == "robot":
        return 0.0
    if (method, segmentation, target, metric, horizon_s) == (
        "atcrf_discrete",
        "heuristic",
        "sub_activity",
        "top3",
        3.0,
    ):
        return DISCRETE_TOP3[fold]
    return (
        0.1 * (ANTICIPATION_METHODS.index(method) + 1)
        + 0.05 * ANTICIPATION_SEGMENTATIONS.index(segmentation)
        + 0.01 * ANTICIPATION_TARGETS.index(target)
        + 0.001 * ANTICIPATION_METRIC_NAMES.index(metric)
        - 0.002 * horizon_s
        + (0.02 if fold == "3" else 0.0)
    )


def metrics_row(method, task, target, segmentation, fold, subject, horizon_s, metric, value) -> dict:
    return {
        "method": method,
        "task": task,
        "target": target,
        "segmentation": segmentation,
        "fold": fold,
        "subject": subject,
        "horizon_s": horizon_s,
        "metric": metric,
        "value": value,
        "n": 10,
    }


def anticipation_metrics(subject: str, fold: str) -> list[dict]:
    """Every method, segmentation, target, metric and horizon; markov in fold 1 only (single-fold cells)."""
    rows = [
        metrics_row(m, "anticipation", t, s, fold, subject, h, metric, anticipation_value(m, s, t, metric, h, fold))
        for m in ANTICIPATION_METHODS
        if m != "markov" or fold in ("1", "robot")
        for s in ANTICIPATION_SEGMENTATIONS
        for t in ANTICIPATION_TARGETS
        for metric in ANTICIPATION_METRIC_NAMES
        for h in HORIZONS_S
    ]
    for method, offset in (("co_occurrence", 0.0), ("atcrf_discrete", 0.1)):
        for k, t in enumerate(ANTICIPATION_TARGETS):
            for metric in ("micro_pr", "macro_precision", "macro_recall", "macro_f1"):
                if (method, t, metric) == ("atcrf_discrete", "sub_activity", "macro_f1"):
                    value = NEXT_SEGMENT_F1.get(fold, 0.0)
                else:
                    value = 0.0 if fold == "robot" else 0.3 + offset + 0.1 * k + (0.02 if fold == "3" else 0.0)
                rows.append(metrics_row(method, "next_segment", t, "ground_truth", fold, subject, None, metric, value))
    return rows


def anticipation_runs(session_id: str, method: str, horizon_s: float) -> list[tuple]:
    """(observed_until_frame, rank, first_frame, last_frame, sub_activity, truth) of atcrf_discrete
    (heuristic) or chance (always wrong), for Fig. 12's hand-computed macro F1 (tests.test_reports_anticipation)."""
    runs = {
        ("1000000001", 3.0): [
            (30, 0, 31, 60, "moving", "moving"),
            (30, 1, 31, 60, "placing", "moving"),
            (90, 0, 91, 119, "placing", "placing"),
            (90, 0, 120, 132, "placing", None),
        ],
        ("1000000001", 1.0): [(30, 0, 31, 44, "moving", "moving")],
        ("3000000001", 3.0): [(20, 0, 21, 49, "reaching", "null"), (20, 0, 50, 62, "reaching", "reaching")],
    }.get((session_id, horizon_s), [])
    if method == "chance":
        return [(t, r, a, b, "cleaning", truth) for t, r, a, b, _, truth in runs]
    return runs


def write_anticipation_results(results: Path, robot: bool) -> None:
    """Anticipation and next-segment metrics rows beside the detection ones, and anticipations."""
    (results / "anticipations").mkdir(parents=True, exist_ok=True)
    for subject, fold in FOLDS.items():
        if subject == "robot" and not robot:
            continue
        path = results / "metrics" / f"fold-{subject}.parquet"
        metrics = pq.read_table(path).to_pylist() + anticipation_metrics(subject, fold)
        pq.write_table(pa.Table.from_pylist(metrics, schema=METRICS_SCHEMA), path)
        rows = [
            {
                "method": method,
                "segmentation": "heuristic",
                "fold": fold,
                "subject": subject,
                "session_id": session_id,
                "observed_until_frame": t,
                "horizon_s": horizon,
                "rank": rank,
                "weight": 0.6 if rank == 0 else 0.4,
                "first_frame": first,
                "last_frame": last,
                "sub_activity": label,
                "truth": truth,
            }
            for session_id, v in SESSIONS.items()
            if v[0] == subject
            for method in ("chance", "atcrf_discrete")
            for horizon in HORIZONS_S
            for t, rank, first, last, label, truth in anticipation_runs(session_id, method, horizon)
        ]
        pq.write_table(
            pa.Table.from_pylist(rows, schema=ANTICIPATIONS_SCHEMA),
            results / "anticipations" / f"fold-{subject}.parquet",
        )


def build_fake_catalog(
    root: Path,
    simulated: bool = True,
    metrics: bool = True,
    extra_segmentations: tuple[str, ...] = ("heuristic", "dp"),
    robot: bool = False,
    anticipation: bool = False,
) -> Path:
    """results/ under root and root/catalog.duckdb, with one finished run in root/runs; with
    `anticipation` also the anticipation results and the `anticipations` view."""
    results = root / "results"
    write_sessions(results, simulated, robot)
    if metrics:
        write_detection_results(results, extra_segmentations, robot)
    if anticipation:
        write_anticipation_results(results, robot)
    ledger = Ledger(root / "runs")
    ledger.start("atcrf run", "serial", 1, "test").finish(
        "finished", {"steps": 1, "ran": 1, "cached": 0, "failed": 0, "seconds": 1.0}
    )
    return build_catalog(root / "catalog.duckdb", results, ledger, root / "tmp")
