"""What an anticipation is: the weighted futures one method gives at one observed frame.

Frame positions are 0-based over the session at the nominal rate (the frames step's). An
anticipation made at `observed_until` = t has seen positions 0..t; its hypotheses cover the
future positions t+1 .. t+H, H = `horizon_frames(horizon_s, rate_hz)`, whether or not the session
lasts that long (scoring drops the positions past its end). Hypotheses never hold null: the
model anticipates what the person does, not that they pause.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from schemas.vocab import SUB_ACTIVITY_INDEX

NULL_SUB_ACTIVITY = SUB_ACTIVITY_INDEX["null"]


def horizon_frames(horizon_s: float, rate_hz: float) -> int:
    """Future frames a horizon covers (at least one)."""
    return max(1, int(round(horizon_s * rate_hz)))


@dataclass(frozen=True)
class Hypothesis:
    """One anticipated future: per future frame a sub-activity and each object's affordance
    (vocabulary indices of schemas.vocab), and for the methods with trajectories the 3D position
    (m, canonical) of the thing it moves per future frame (NaN rows where nothing moves), or None."""

    weight: float
    sub_activity: np.ndarray  # (H,) int64, never NULL_SUB_ACTIVITY
    affordance: np.ndarray  # (H, K) int64
    trajectory: np.ndarray | None = None  # (H, 3) float64

    def __post_init__(self) -> None:
        if self.sub_activity.ndim != 1 or self.affordance.shape[:1] != self.sub_activity.shape:
            raise ValueError(
                f"hypothesis shapes disagree: sub_activity {self.sub_activity.shape}, "
                f"affordance {self.affordance.shape}"
            )
        if self.trajectory is not None and self.trajectory.shape != (self.sub_activity.shape[0], 3):
            raise ValueError(
                f"hypothesis trajectory of shape {self.trajectory.shape}, expected ({self.sub_activity.shape[0]}, 3)"
            )
        if (self.sub_activity == NULL_SUB_ACTIVITY).any():
            raise ValueError("a hypothesis must not anticipate null")


def merge_identical(hypotheses: list[Hypothesis] | tuple[Hypothesis, ...]) -> tuple[Hypothesis, ...]:
    """Identical futures (in labels) as one hypothesis with their summed weight, normalised, best
    first (ties in order of first appearance), so that "the three best" are three different
    futures; a merged future keeps the trajectory of its first appearance."""
    weights: dict[bytes, float] = {}
    first: dict[bytes, Hypothesis] = {}
    for h in hypotheses:
        key = h.sub_activity.tobytes() + b"|" + h.affordance.tobytes()
        weights[key] = weights.get(key, 0.0) + h.weight
        first.setdefault(key, h)
    total = sum(weights.values())
    if not total > 0:
        raise ValueError("hypothesis weights must sum to a positive number")
    best_first = sorted(weights, key=lambda key: -weights[key])  # stable: ties keep first appearance
    return tuple(
        Hypothesis(weights[k] / total, first[k].sub_activity, first[k].affordance, first[k].trajectory)
        for k in best_first
    )


@dataclass(frozen=True)
class Anticipation:
    """The distinct hypotheses of one method at one observed frame and horizon, best first,
    weights summing to 1 (build them with `merge_identical`)."""

    session_id: str
    method: str
    segmentation: str  # 'ground_truth' | 'heuristic': how the observed past was segmented
    observed_until: int  # 0-based position of the last observed frame
    horizon_s: float
    hypotheses: tuple[Hypothesis, ...]

    def __post_init__(self) -> None:
        if not self.hypotheses:
            raise ValueError(f"{self.method} gave no hypothesis for {self.session_id} at frame {self.observed_until}")
        weights = np.array([h.weight for h in self.hypotheses])
        if (np.diff(weights) > 0).any():
            raise ValueError("hypotheses must be ordered by weight, best first")

    @property
    def n_future(self) -> int:
        return int(self.hypotheses[0].sub_activity.shape[0])

    def future_positions(self) -> np.ndarray:
        """The session positions the hypotheses cover."""
        return np.arange(self.observed_until + 1, self.observed_until + 1 + self.n_future)

    def top(self, k: int = 3) -> tuple[Hypothesis, ...]:
        """The k best hypotheses: the robot's top-k. A frame's top-k hit is its true label among
        their labels at that frame."""
        return self.hypotheses[:k]
