"""What the simulated (or annotated) ground truth says about an instruction: whether, and when,
the person used the cup or reached the door within the window after it.

Positions are 0-based over the frames given; an instruction observed up to position t asks about
positions t+1 .. t+H. The affordances that count are the policies' (stages.response.policies).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from schemas.vocab import AFFORDANCE_INDEX
from stages.ingest.robot_scenarios import AT_THE_DOOR

# A cup is involved when it is reached, moved, drunk from or poured into (the paper's "interaction
# with the cup"); a door when its object is reached or opened.
CUP_AFFORDANCES = ("reachable", "movable", "drinkable", "pourto")
DOOR_AFFORDANCES = AT_THE_DOOR


def affordance_indices(names: Sequence[str]) -> np.ndarray:
    unknown = [a for a in names if a not in AFFORDANCE_INDEX]
    if unknown:
        raise ValueError(f"unknown affordances {unknown} (expected some of {', '.join(AFFORDANCE_INDEX)})")
    return np.array([AFFORDANCE_INDEX[a] for a in names], dtype=np.int64)


@dataclass(frozen=True)
class Truth:
    used: bool  # the object took one of the affordances within the window
    first_position: int  # the first such position, -1 when not used


def truth_within(truth_aff: np.ndarray, column: int | None, t: int, n_future: int, affordances: Sequence[str]) -> Truth:
    """Whether object `column` (None: no such object) takes one of `affordances` at positions
    t+1 .. t+n_future of the per-frame truth `truth_aff` (N, K)."""
    if column is None:
        return Truth(False, -1)
    window = truth_aff[t + 1 : t + 1 + n_future, column]
    hit = np.flatnonzero(np.isin(window, affordance_indices(affordances)))
    return Truth(bool(len(hit)), int(t + 1 + hit[0]) if len(hit) else -1)
