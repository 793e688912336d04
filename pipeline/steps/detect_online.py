"""detect_online: one fold's online detection of the past (Table 3) and trajectory errors of the
particles of 'full' and the baselines (Fig. 13), over its labelled test sessions with the ground-truth segmentation
(../shared/ANTICIPATION.md's protocol; stages.anticipation.online_detection and
stages.anticipation.trajectory_error).

Reads the fold's detection, anticipation and motion models (`fit`) and the test sessions' MCAPs
(`convert`, at the model's nominal rate). Writes the scored online labels (online_detection),
the trajectory errors (trajectory_errors) and their metrics rows: task 'online_detection'
(micro P/R and macro metrics per target) and task 'trajectory' (metric 'mhd_cm', the mean over
queries, per method and horizon). An unlabelled session has no ground truth to be scored on and
is skipped.
"""

from __future__ import annotations

from typing import Any

from pipeline.engine.step import Input, Step, StepContext
from pipeline.steps import code
from pipeline.steps.frames import NOMINAL_RATE_HZ
from schemas.files import ONLINE_DETECTION_FILE, SESSION_MCAP, TRAJECTORY_ERRORS_FILE

METHODS = ["full", "atcrf_discrete", "atcrf"]
METRICS_FILE = "metrics.parquet"


def trajectory_metrics(table, fold: str, subject: str) -> dict[str, list]:
    """Metric columns (schemas.detection_tables.METRICS_SCHEMA): mean mhd_cm per method and horizon."""
    import numpy as np

    data = table.to_pydict()
    cols: dict[str, list] = {
        n: []
        for n in ("method", "task", "target", "segmentation", "fold", "subject", "horizon_s", "metric", "value", "n")
    }
    keys = sorted(set(zip(data["method"], data["horizon_s"])))
    for method, horizon in keys:
        values = [
            v for m, h, v in zip(data["method"], data["horizon_s"], data["mhd_cm"]) if (m, h) == (method, horizon)
        ]
        row = (method, "trajectory", "trajectory", "ground_truth", fold, subject, horizon, "mhd_cm")
        for name, value in zip(cols, (*row, float(np.mean(values)), len(values))):
            cols[name].append(value)
    return cols


def run(ctx: StepContext) -> dict[str, Any]:
    import pyarrow as pa
    import pyarrow.parquet as pq

    from schemas.anticipation_tables import ONLINE_DETECTION_SCHEMA, TRAJECTORY_ERRORS_SCHEMA
    from schemas.detection_tables import METRICS_SCHEMA
    from stages.anticipation.models import AnticipationModel
    from stages.anticipation.motion import MotionModel
    from stages.anticipation.online import anticipation_points
    from stages.anticipation.online_detection import scored_rows, segment_labels
    from stages.anticipation.trajectory_error import session_trajectory_errors
    from stages.detection.evaluate import detection_metrics
    from stages.detection.model import DetectionModel
    from stages.detection.store import has_ground_truth
    from stages.resample import resample_session
    from stages.session_mcap import read_session_mcap

    p = ctx.params
    detection = DetectionModel.load(ctx.inputs["model"])
    model = AnticipationModel.load(ctx.inputs["model"])
    motion = MotionModel.load(ctx.inputs["model"])
    fold, subject = ctx.fold.number, ctx.fold.test_subject
    online: dict[str, list] = {n: [] for n in ONLINE_DETECTION_SCHEMA.names}
    errors: dict[str, list] = {n: [] for n in TRAJECTORY_ERRORS_SCHEMA.names}
    for _, path in sorted(ctx.inputs["test"].items()):
        session = resample_session(read_session_mcap(path / SESSION_MCAP), p["rate_hz"])
        if not has_ground_truth(session):
            continue
        info = session.info
        points = anticipation_points(session, p["every_s"], p["rate_hz"])
        labels = segment_labels(session, detection, model, p["methods"], p["seed"], motion)
        found = scored_rows(session, labels, points)
        found = {**found, "segmentation": ["ground_truth"] * len(found["method"])}
        trajectories = session_trajectory_errors(
            session,
            points,
            detection,
            model,
            motion,
            p["horizons_s"],
            p["seed"],
            p["n_particles"],
            p["keep_particles"],
        )
        for into, part in ((online, found), (errors, trajectories)):
            n = len(part["method"])
            for name in into:
                into[name] += part[name] if name in part else [{"fold": fold, "subject": info.subject}[name]] * n
    online_table = pa.table(online, schema=ONLINE_DETECTION_SCHEMA)
    errors_table = pa.table(errors, schema=TRAJECTORY_ERRORS_SCHEMA)
    detected = detection_metrics(online_table, fold, subject, task="online_detection")
    moved = trajectory_metrics(errors_table, fold, subject)
    metrics = pa.table({n: detected[n] + moved[n] for n in METRICS_SCHEMA.names}, schema=METRICS_SCHEMA)
    pq.write_table(online_table, ctx.output(ONLINE_DETECTION_FILE), compression="zstd")
    pq.write_table(errors_table, ctx.output(TRAJECTORY_ERRORS_FILE), compression="zstd")
    pq.write_table(metrics, ctx.output(METRICS_FILE), compression="zstd")
    return {"online_rows": online_table.num_rows, "trajectory_rows": errors_table.num_rows}


STEP = Step(
    name="detect_online",
    version=3,  # 2: 'atcrf' (the particles of the next segment), full_map and full_mean trajectory errors;
    # 3: the particles' future frames laid out anew (one block for the particles where nothing moves)
    expand="fold",
    func=run,
    params={
        "methods": METHODS,
        "horizons_s": [1.0, 3.0, 10.0],
        "every_s": 0.5,
        "n_particles": 40,
        "keep_particles": 20,
        "seed": 0,
        "rate_hz": NOMINAL_RATE_HZ,
    },
    inputs=(Input("model", "fit"), Input("test", "convert", sessions="test")),
    outputs=(ONLINE_DETECTION_FILE, TRAJECTORY_ERRORS_FILE, METRICS_FILE),
    publish={
        ONLINE_DETECTION_FILE: "online_detection/{target}.parquet",
        TRAJECTORY_ERRORS_FILE: "trajectory_errors/{target}.parquet",
        METRICS_FILE: "metrics/online-{target}.parquet",
    },
    code=(
        "pipeline.steps.detect_online",
        *code.MODEL,
        *code.FEATURES,
        *code.SESSION_IO,
        *code.ANTICIPATION,
        "stages.detection.evaluate",
        "stages.detection.store",
        "stages.evaluation",
    ),
    doc="online detection of the past (Table 3) and the trajectory errors of full and the Kalman baselines (Fig. 13)",
)
