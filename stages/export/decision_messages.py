"""The /decisions messages of an annotated robot log (schemas/msg/Decision.msg) from the respond
step's decisions table (schemas.response_tables): one per row of the session, at its
instruction's stamp."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from schemas import messages as m
from stages.session import Session

if TYPE_CHECKING:
    import pyarrow as pa


def decision_messages(session: Session, decisions: pa.Table) -> list[tuple[int, int, Any]]:
    """(position, stamp, message) of the rows of `session` in `decisions`, in (stamp, row) order:
    each goes right after position, the last frame stamped at or before its instruction (frame
    0 for an instruction before the first frame)."""
    import pyarrow.compute as pc

    rows = decisions.filter(pc.equal(decisions["session_id"], session.info.session_id)).to_pylist()
    Decision = m.msg_class(m.DECISION)
    out = []
    for row in rows:
        stamp = int(row["instruction_stamp_ns"])
        position = max(int(np.searchsorted(session.stamps_ns, stamp, side="right")) - 1, 0)
        message = Decision(
            header=m.header(stamp),
            kind=row["kind"],
            policy=row["policy"],
            decision=row["decision"],
            object_id=int(row["object_id"]),
            observed_until_position=int(row["observed_until_frame"]),
            window_s=float(row["window_s"]),
            anticipations=list(row["anticipations"]),
            truth=bool(row["truth"]),
            first_use_position=int(row["first_use_frame"]),
            correct=bool(row["correct"]),
        )
        out.append((position, stamp, message))
    return sorted(out, key=lambda item: item[1])  # stable: a stamp's policies keep the table's order
