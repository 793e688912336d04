"""evaluate: one fold's metrics rows from its predictions (Table 1's columns)."""

from __future__ import annotations

from typing import Any

from pipeline.engine.step import Input, Step, StepContext

METRICS_FILE = "metrics.parquet"


def run(ctx: StepContext) -> dict[str, Any]:
    import pyarrow as pa
    import pyarrow.parquet as pq

    from pipeline.steps.label import PREDICTIONS_FILE
    from schemas.detection_tables import METRICS_SCHEMA
    from stages.detection.evaluate import detection_metrics

    predictions = pq.read_table(ctx.inputs["predictions"] / PREDICTIONS_FILE)
    columns = detection_metrics(predictions, ctx.fold.number, ctx.fold.test_subject)
    pq.write_table(pa.table(columns, schema=METRICS_SCHEMA), ctx.output(METRICS_FILE), compression="zstd")
    return {"rows": len(columns["metric"])}


STEP = Step(
    name="evaluate",
    version=2,
    expand="fold",
    func=run,
    inputs=(Input("predictions", "label"),),
    outputs=(METRICS_FILE,),
    publish={METRICS_FILE: "metrics/{target}.parquet"},
    code=(
        "pipeline.steps.evaluate",
        "stages.detection.evaluate",
        "stages.evaluation",
        "stages.segments",
    ),
    doc="micro P/R, macro precision, recall and F1 per method and target",
)
