"""From predictions rows (schemas.detection_tables.PREDICTIONS_SCHEMA) back to Labelings.

The predictions table is the detection results' form for the catalog (one row per labelled
node); the exports (annotated MCAP, Rerun) take `Labeling`s. One Labeling per (method,
segmentation) present for the session: its segments from the sub-activity rows, each segment's
affordances from the affordance rows in the session's object order, its activity from the
activity row. Segment scores stay NaN: the table holds one energy per labeling, not a score per
segment.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

from stages.detection.label import METHODS
from stages.errors import InputError
from stages.session import Labeling, SegmentLabel

COLUMNS = ("method", "segmentation", "target", "segment", "object_id", "start_frame", "end_frame", "predicted")


def method_rank(method: str) -> tuple[int, str]:
    """Table 1's methods in their order, then any other method by name."""
    return (METHODS.index(method) if method in METHODS else len(METHODS), method)


def labelings_from_predictions(
    table,
    session_id: str,
    object_ids: Sequence[int],
    methods: Sequence[str] | None = None,
    source: Path | str = "predictions",
) -> list[Labeling]:
    """The labelings of `session_id` in `table` (a pyarrow Table), ordered by method, then
    segmentation; only `methods` (in their given order) when given, else every method present.

    InputError (naming `source`) when the rows do not make whole labelings: a segment missing or
    repeated, an object's affordance missing or of an object the session does not have.
    """
    import pyarrow.compute as pc

    object_ids = tuple(int(i) for i in object_ids)
    rows = table.filter(pc.equal(table["session_id"], session_id)).select(list(COLUMNS)).to_pylist()
    groups: dict[tuple[str, str], list[dict]] = {}
    for row in rows:
        if methods is None or row["method"] in methods:
            groups.setdefault((row["method"], row["segmentation"]), []).append(row)
    order = (
        (lambda ms: (list(methods).index(ms[0]), ms[1]))
        if methods is not None
        else (lambda ms: (method_rank(ms[0]), ms[1]))
    )
    return [
        labeling_from_rows(method, segmentation, groups[(method, segmentation)], object_ids, session_id, source)
        for method, segmentation in sorted(groups, key=order)
    ]


def labeling_from_rows(
    method: str, segmentation: str, rows: list[dict], object_ids: tuple[int, ...], session_id: str, source: Path | str
) -> Labeling:
    where = f"session {session_id} {method}/{segmentation}"

    def bad(problem: str, expected: str | None = None) -> InputError:
        return InputError(source, where, problem, expected)

    subs = sorted((r for r in rows if r["target"] == "sub_activity"), key=lambda r: r["segment"])
    if [r["segment"] for r in subs] != list(range(len(subs))):
        raise bad(f"sub-activity rows for segments {[r['segment'] for r in subs]}", "one row per segment 0, 1, ...")
    affordances: dict[tuple[int, int], str] = {}
    for r in rows:
        if r["target"] != "affordance":
            continue
        key = (r["segment"], r["object_id"])
        if r["object_id"] not in object_ids or not 0 <= r["segment"] < len(subs):
            raise bad(
                f"an affordance row for segment {r['segment']} object {r['object_id']}",
                f"segments 0..{len(subs) - 1} and objects {list(object_ids)}",
            )
        if key in affordances:
            raise bad(f"two affordance rows for segment {r['segment']} object {r['object_id']}")
        affordances[key] = r["predicted"]
    if len(affordances) != len(subs) * len(object_ids):
        missing = next((t, o) for t in range(len(subs)) for o in object_ids if (t, o) not in affordances)
        raise bad(f"no affordance row for segment {missing[0]} object {missing[1]}", "one per segment and object")
    activity = [r["predicted"] for r in rows if r["target"] == "activity"]
    if len(activity) > 1:
        raise bad(f"{len(activity)} activity rows", "at most one")
    segments = tuple(
        SegmentLabel(
            int(r["start_frame"]),
            int(r["end_frame"]),
            r["predicted"],
            tuple(affordances[(t, o)] for o in object_ids),
            math.nan,
        )
        for t, r in enumerate(subs)
    )
    return Labeling(method, segmentation, activity[0] if activity else "", object_ids, segments)
