"""The anticipated trajectories as outputs (catalog table `anticipated_trajectories`,
`/anticipation`, the replay): per top-k hypothesis with a trajectory, what it moves, the
positions per future frame and its target.

What a trajectory moves is read off where it starts (stages.anticipation.trajectory_error.
trajectory_mover); its target is its last point when the motion has ended within the horizon
(a particle's thing rests at its target after its segment: the last two points equal), else
none.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pyarrow as pa

from schemas.anticipation_tables import ANTICIPATED_TRAJECTORIES_SCHEMA
from stages.anticipation.hypotheses import Anticipation
from stages.anticipation.scoring import TOP_K
from stages.anticipation.trajectory_error import trajectory_mover
from stages.features.frame import FrameQuantities


def motion_target(trajectory: np.ndarray) -> np.ndarray | None:
    """(3,) where the motion ends, when it ends within the trajectory (module docstring), else None."""
    if len(trajectory) > 1 and np.array_equal(trajectory[-1], trajectory[-2]):
        return np.asarray(trajectory[-1], dtype=np.float64)
    return None


def trajectory_table(
    anticipations: Sequence[Anticipation],
    frames: FrameQuantities,
    fold: str,
    subject: str,
    object_ids: Sequence[int],
    k: int = TOP_K,
) -> pa.Table:
    """The anticipated_trajectories rows of one session's anticipations (`frames` the session's,
    for what each trajectory moves): one per top-k hypothesis with a trajectory."""
    cols: dict[str, list] = {f.name: [] for f in ANTICIPATED_TRAJECTORIES_SCHEMA}
    for a in anticipations:
        for rank, h in enumerate(a.top(k)):
            if h.trajectory is None:
                continue
            mover = trajectory_mover(frames, a.observed_until, h.trajectory)
            target = motion_target(h.trajectory)
            row = {
                "method": a.method,
                "segmentation": a.segmentation,
                "fold": fold,
                "subject": subject,
                "session_id": a.session_id,
                "observed_until_frame": a.observed_until,
                "horizon_s": a.horizon_s,
                "rank": rank,
                "weight": h.weight,
                "first_frame": a.observed_until + 1,
                "last_frame": a.observed_until + a.n_future,
                "mover": mover,
                "object_id": int(object_ids[mover]) if mover >= 0 else None,
                "positions": h.trajectory.astype(np.float64).ravel().tolist(),
            }
            row |= dict(zip(("target_x", "target_y", "target_z"), [None] * 3 if target is None else target.tolist()))
            for name, value in row.items():
                cols[name].append(value)
    return pa.table(cols, schema=ANTICIPATED_TRAJECTORIES_SCHEMA)
