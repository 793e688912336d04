"""Where a robot log's instructions (`/instructions`, schemas/msg/Instruction.msg) fall in its
session.

The conversion carries the topic into the session MCAP (Session.instructions), its stamps on the
skeleton's clock (a header clock jump corrected as the frames' are). An instruction falls at the
last session position stamped at or before it: the robot has seen that frame and nothing later.
"""

from __future__ import annotations

import numpy as np

from stages.session import Session


def instruction_position(session: Session, stamp_ns: int) -> int:
    """The last position of `session` stamped at or before `stamp_ns`; -1 before its first frame."""
    return int(np.searchsorted(session.stamps_ns, stamp_ns, side="right")) - 1
