"""label: every detection method's labels for one fold's test sessions under their ground-truth
segmentation (predictions table). Unlabelled test sessions have none and are skipped: the segment
step labels them over detected segments."""

from __future__ import annotations

from typing import Any

from pipeline.engine.step import Input, Step, StepContext
from pipeline.steps import code

PREDICTIONS_FILE = "predictions.parquet"


def run(ctx: StepContext) -> dict[str, Any]:
    import pyarrow as pa
    import pyarrow.parquet as pq

    from schemas.detection_tables import PREDICTIONS_SCHEMA
    from stages.detection.label import label_session, prediction_rows
    from stages.detection.model import DetectionModel
    from stages.detection.store import is_labelled, load_session_features

    model = DetectionModel.load(ctx.inputs["model"])
    fold = ctx.fold.number
    columns: dict[str, list] = {f.name: [] for f in PREDICTIONS_SCHEMA}
    labelled = [path for _, path in sorted(ctx.inputs["test"].items()) if is_labelled(path)]
    for path in labelled:
        session = load_session_features(path)
        rows = prediction_rows(session, fold, label_session(model, session, "ground_truth", seed=ctx.params["seed"]))
        for name in columns:
            columns[name].extend(rows[name])
    pq.write_table(pa.table(columns, schema=PREDICTIONS_SCHEMA), ctx.output(PREDICTIONS_FILE), compression="zstd")
    return {"test_sessions": len(ctx.inputs["test"]), "labelled_test_sessions": len(labelled)}


STEP = Step(
    name="label",
    version=3,  # 3: the activity descriptor reads the segment features
    expand="fold",
    func=run,
    params={"seed": 0},
    inputs=(Input("model", "fit"), Input("test", "features", sessions="test")),
    outputs=(PREDICTIONS_FILE,),
    publish={PREDICTIONS_FILE: "predictions/{target}.parquet"},
    code=("pipeline.steps.label", *code.MODEL, *code.FEATURES, "stages.detection.label", "stages.detection.store"),
    doc="chance, max class, full and additive labels of the fold's test sessions",
)
