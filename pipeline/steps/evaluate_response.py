"""evaluate_response: the decisions of every robot log scored per instruction kind and policy
(stages.response.scoring) into metrics rows (task 'response', target = the kind, method = the
policy, fold and subject 'all'): the paper's success rate over its 40 decisions, pooled the same way.
"""

from __future__ import annotations

from typing import Any

from pipeline.engine.step import Input, Step, StepContext
from pipeline.steps.frames import NOMINAL_RATE_HZ

METRICS_FILE = "metrics.parquet"
ALL = "all"


def run(ctx: StepContext) -> dict[str, Any]:
    import pyarrow as pa
    import pyarrow.parquet as pq

    from schemas.detection_tables import METRICS_SCHEMA
    from schemas.files import DECISIONS_FILE
    from stages.response.decisions import Decision
    from stages.response.scoring import TASK, response_metrics

    decisions = []
    for _, folder in sorted(ctx.inputs["decisions"].items()):
        for r in pq.read_table(folder / DECISIONS_FILE).to_pylist():
            decisions.append(
                Decision(
                    session_id=r["session_id"],
                    stamp_ns=r["instruction_stamp_ns"],
                    kind=r["kind"],
                    policy=r["policy"],
                    decision=r["decision"],
                    object_id=r["object_id"],
                    observed_until=r["observed_until_frame"],
                    window_s=r["window_s"],
                    anticipations=tuple(r["anticipations"]),
                    truth=r["truth"],
                    first_use=r["first_use_frame"],
                    correct=r["correct"],
                )
            )
    rows = response_metrics(decisions, ctx.params["rate_hz"])
    fixed = {"task": TASK, "segmentation": ctx.params["segmentation"], "fold": ALL, "subject": ALL, "horizon_s": None}
    columns = {name: [(row | fixed)[name] for row in rows] for name in METRICS_SCHEMA.names}
    pq.write_table(pa.table(columns, schema=METRICS_SCHEMA), ctx.output(METRICS_FILE), compression="zstd")
    return {"decisions": len(decisions), "rows": len(rows)}


STEP = Step(
    name="evaluate_response",
    version=1,
    expand="global",
    func=run,
    params={"rate_hz": NOMINAL_RATE_HZ, "segmentation": "heuristic"},
    inputs=(Input("decisions", "respond", sessions="all"),),
    outputs=(METRICS_FILE,),
    publish={METRICS_FILE: "metrics/response.parquet"},
    code=("pipeline.steps.evaluate_response", "stages.response.decisions", "stages.response.scoring"),
    doc="success rate, false negatives and positives of the robot decisions per kind and policy; door lead times",
)
