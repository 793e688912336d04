"""Every knob of the simulated world in one frozen dataclass, so a corpus is described by its config."""

from __future__ import annotations

from dataclasses import asdict, dataclass, fields

from schemas.vocab import ACTIVITIES


@dataclass(frozen=True)
class SimulationConfig:
    """What to simulate and how hard to make it. Defaults are calibrated to CAD120.md.

    Noise knobs (raise them to make the problem harder):
    - joint_noise_m: per-axis spread of the slow skeleton jitter on the torso (other joints scale it).
    - hand_noise_m: per-axis spread of the hand-joint jitter; x1.6 while the hand holds an object.
    - hand_jump_rate_hz / hand_jump_frames / hand_jump_m: the tracker's hand jumps (rate per
      second of a free hand, twice that while it holds an object; duration and displacement ranges).
    - box_jitter_px: per-corner jitter of the tracked object boxes.
    - tracker_loss_rate_hz / tracker_drift_rate_hz: failure episodes per second of a stationary
      object (losses: degenerate or off-image boxes; drifts: the box slides off the object);
      tracker_moving_factor multiplies both while the object moves in a hand.
    - tracker_failure_frames: duration range of one failure episode.
    Style knobs: style_spread scales the differences between subjects (0 = all alike);
    kinect_pose_jitter scales the per-video change of the camera pose.
    Behaviour knobs (how people depart from an activity's script; each is a probability, multiplied
    by the subject's `variability`, so subjects differ; all 0 gives the plain scripts):
    - cycle_order_probability: independent task cycles done in another order (taking_medicine
      drinks first, making_cereal pours the milk first).
    - repeat_probability: a drink or bite done in one more go (the hand moves back in between);
      drawn again after each repeat, at most max_repeats extra goes.
    - pour_repeat_probability: the same for a pour, rarer: a pour after a move is already hard to
      foresee, and many of them would make the next step harder to guess than in CAD-120.
    - skip_placing_probability: a fetched object is let go at the end of its move, without a
      placing of its own (moving is followed by the next cycle; never onto a stack, where things
      are set down with care, and never in the last cycle).
    - pause_within_probability: a rest (null) between two steps of a task cycle (never right after
      a reach, while the hand waits at the object), per step boundary.
    """

    subjects: tuple[int, ...] = (1, 3, 4, 5)
    activities: tuple[str, ...] = ACTIVITIES
    videos_per_activity: int = 3
    seed: int = 0
    depth: bool = True
    rate_hz: float = 14.0
    joint_noise_m: float = 0.012
    hand_noise_m: float = 0.026
    hand_jump_rate_hz: float = 0.11
    hand_jump_frames: tuple[int, int] = (6, 28)
    hand_jump_m: tuple[float, float] = (0.11, 0.32)
    box_jitter_px: float = 3.0
    tracker_loss_rate_hz: float = 0.09
    tracker_drift_rate_hz: float = 0.09
    tracker_moving_factor: float = 4.5
    tracker_failure_frames: tuple[int, int] = (4, 30)
    style_spread: float = 1.0
    kinect_pose_jitter: float = 1.0
    leading_unlabelled_probability: float = 0.2
    cycle_order_probability: float = 0.6
    repeat_probability: float = 0.8
    pour_repeat_probability: float = 0.2
    max_repeats: int = 2
    skip_placing_probability: float = 0.75
    pause_within_probability: float = 0.03
    depth_max_range_mm: float = 4500.0
    depth_quantisation: float = 2.85e-6  # step (mm) = coefficient * depth(mm)^2, as the Kinect's disparity
    depth_edge_dropout: float = 0.5  # probability that a pixel on a depth edge returns nothing
    png_compress_level: int = 1

    def __post_init__(self) -> None:
        for name in ("subjects", "activities", "hand_jump_frames", "hand_jump_m", "tracker_failure_frames"):
            object.__setattr__(self, name, tuple(getattr(self, name)))
        unknown = [a for a in self.activities if a not in ACTIVITIES]
        if unknown:
            raise ValueError(f"unknown activities {unknown} (expected some of {', '.join(ACTIVITIES)})")
        if any(int(s) < 1 or int(s) > 60 for s in self.subjects):
            raise ValueError(f"subjects must be integers 1..60, got {self.subjects}")
        if self.videos_per_activity < 1:
            raise ValueError(f"videos_per_activity must be >= 1, got {self.videos_per_activity}")
        for name in (
            "cycle_order_probability",
            "repeat_probability",
            "pour_repeat_probability",
            "skip_placing_probability",
            "pause_within_probability",
        ):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise ValueError(f"{name} must be a probability in [0, 1], got {getattr(self, name)}")
        if self.rate_hz <= 0:
            raise ValueError(f"rate_hz must be positive, got {self.rate_hz}")

    def describe(self) -> str:
        """One `name = value` line per field, for the SIMULATED.txt marker."""
        return "\n".join(f"{f.name} = {asdict(self)[f.name]!r}" for f in fields(self))
