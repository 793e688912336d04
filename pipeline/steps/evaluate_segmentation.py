"""evaluate_segmentation: one fold's frame-level metrics of its segmentations without ground
truth (Table 1 rows 6-9) and their segmentation quality (boundary P/R/F1, segments ratio).

Reads the `segment` step's predictions and the ground truth of its labelled test sessions
(truth.parquet): no session file is read again, and a fold of unlabelled sessions (robot logs)
gets no rows.
"""

from __future__ import annotations

from typing import Any

from pipeline.engine.step import Input, Step, StepContext

METRICS_FILE = "metrics.parquet"


def run(ctx: StepContext) -> dict[str, Any]:
    import pyarrow as pa
    import pyarrow.parquet as pq

    from pipeline.steps.segment import PREDICTIONS_FILE, TRUTH_FILE
    from schemas.detection_tables import METRICS_SCHEMA
    from stages.segmentation.results import FoldAccumulator, fold_metric_rows, predicted_segmentations, truths_from_rows

    table = pq.read_table(ctx.inputs["predictions"] / PREDICTIONS_FILE).to_pylist()
    truths = truths_from_rows(pq.read_table(ctx.inputs["predictions"] / TRUTH_FILE).to_pydict())
    by_session: dict[str, dict[str, list]] = {}
    for r in table:
        by_session.setdefault(r["session_id"], {}).setdefault(r["segmentation"], []).append(r)
    accumulators: dict[str, FoldAccumulator] = {}
    for session_id, (object_ids, truth) in sorted(truths.items()):
        for segmentation, (segments, labels, activity) in predicted_segmentations(
            by_session, session_id, object_ids
        ).items():
            accumulators.setdefault(segmentation, FoldAccumulator.empty()).add(segments, labels, activity, truth)
    columns = fold_metric_rows(accumulators, ctx.fold.number, ctx.fold.test_subject)
    pq.write_table(pa.table(columns, schema=METRICS_SCHEMA), ctx.output(METRICS_FILE), compression="zstd")
    return {"rows": len(columns["metric"])}


STEP = Step(
    name="evaluate_segmentation",
    version=2,
    expand="fold",
    func=run,
    inputs=(Input("predictions", "segment"),),
    outputs=(METRICS_FILE,),
    publish={METRICS_FILE: "metrics/segmented-{target}.parquet"},
    code=(
        "pipeline.steps.evaluate_segmentation",
        "stages.evaluation",
        "stages.segmentation.results",
        "stages.segmentation.vote",
        "stages.segments",
        "stages.session",
    ),
    doc="frame-level P/R/F1 of the DP, DP + moves, heuristic and combined segmentations; boundary F1, segments ratio",
)
