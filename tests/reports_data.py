"""Small fake-but-valid detection results (sessions, predictions, metrics Parquet) and their
catalog, for the report tests: no pipeline run needed."""

from __future__ import annotations

from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq

from catalog.build import build_catalog
from pipeline.engine.ledger import Ledger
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


def build_fake_catalog(
    root: Path,
    simulated: bool = True,
    metrics: bool = True,
    extra_segmentations: tuple[str, ...] = ("heuristic", "dp"),
    robot: bool = False,
) -> Path:
    """results/ under root and root/catalog.duckdb, with one finished run in root/runs."""
    results = root / "results"
    write_sessions(results, simulated, robot)
    if metrics:
        write_detection_results(results, extra_segmentations, robot)
    ledger = Ledger(root / "runs")
    ledger.start("atcrf run", "serial", 1, "test").finish(
        "finished", {"steps": 1, "ran": 1, "cached": 0, "failed": 0, "seconds": 1.0}
    )
    return build_catalog(root / "catalog.duckdb", results, ledger, root / "tmp")
