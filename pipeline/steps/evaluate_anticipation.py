"""evaluate_anticipation: one fold's metrics rows from its anticipations (Table 2 and Fig. 11's
figures per horizon) and from its next-segment predictions (the S-RNN protocol).

Reads the anticipate step's three tables (schemas.files ANTICIPATIONS_FILE, OBJECT_ANTICIPATIONS_
FILE, NEXT_SEGMENT_FILE); a fold of unlabelled sessions has no truth in them and gets no rows.
"""

from __future__ import annotations

from typing import Any

from pipeline.engine.step import Input, Step, StepContext

METRICS_FILE = "metrics.parquet"


def run(ctx: StepContext) -> dict[str, Any]:
    import pyarrow as pa
    import pyarrow.parquet as pq

    from schemas.detection_tables import METRICS_SCHEMA
    from schemas.files import ANTICIPATIONS_FILE, NEXT_SEGMENT_FILE, OBJECT_ANTICIPATIONS_FILE
    from stages.anticipation.scoring import anticipation_metrics, next_segment_metrics

    folder = ctx.inputs["anticipations"]
    fold, subject = ctx.fold.number, ctx.fold.test_subject
    anticipation = anticipation_metrics(
        pq.read_table(folder / ANTICIPATIONS_FILE), pq.read_table(folder / OBJECT_ANTICIPATIONS_FILE), fold, subject
    )
    next_segment = next_segment_metrics(pq.read_table(folder / NEXT_SEGMENT_FILE), fold, subject)
    columns = {name: anticipation[name] + next_segment[name] for name in METRICS_SCHEMA.names}
    pq.write_table(pa.table(columns, schema=METRICS_SCHEMA), ctx.output(METRICS_FILE), compression="zstd")
    return {"rows": len(columns["metric"])}


STEP = Step(
    name="evaluate_anticipation",
    version=1,
    expand="fold",
    func=run,
    inputs=(Input("anticipations", "anticipate"),),
    outputs=(METRICS_FILE,),
    publish={METRICS_FILE: "metrics/anticipation-{target}.parquet"},
    code=(
        "pipeline.steps.evaluate_anticipation",
        "stages.anticipation.scoring",
        "stages.anticipation.hypotheses",
        "stages.detection.evaluate",
        "stages.evaluation",
        "stages.segments",
        "stages.session",
    ),
    doc="per horizon: micro P/R, macro precision, recall, F1 and top-3 of the anticipations; next-segment P/R/F1",
)
