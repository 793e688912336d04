"""Predictions rows (schemas.detection_tables.PREDICTIONS_SCHEMA) made from Labelings, laid out as
stages.detection.label.prediction_rows lays them out: for tests of the way back
(stages.detection.predictions) and bench/export.py, without fitting a model."""

from __future__ import annotations

from stages.session import Labeling


def prediction_rows_of(session_id: str, d: Labeling, subject: str = "Subject1", fold: str = "1") -> list[dict]:
    base = {
        "session_id": session_id,
        "subject": subject,
        "fold": fold,
        "method": d.method,
        "segmentation": d.segmentation,
        "truth": None,
        "energy": -1.5,
        "backend": "chain",
    }
    rows = []
    for t, s in enumerate(d.segments):
        span = {"segment": t, "start_frame": s.start_frame, "end_frame": s.end_frame}
        rows.append({**base, **span, "target": "sub_activity", "object_id": -1, "predicted": s.sub_activity})
        rows += [
            {**base, **span, "target": "affordance", "object_id": o, "predicted": a}
            for o, a in zip(d.object_ids, s.affordances)
        ]
    first, last = d.segments[0].start_frame, d.segments[-1].end_frame
    rows.append(
        {
            **base,
            "segment": -1,
            "object_id": -1,
            "start_frame": first,
            "end_frame": last,
            "target": "activity",
            "predicted": d.activity,
        }
    )
    return rows


def predictions_table(rows: list[dict]):
    import pyarrow as pa

    from schemas.detection_tables import PREDICTIONS_SCHEMA

    return pa.Table.from_pylist(rows, schema=PREDICTIONS_SCHEMA)
