"""The four subjects' styles: body size, speed, handedness and habits.

Leave-one-subject-out evaluation tests generalisation to a new style, so the subjects differ in
ways the features see: height (bone lengths, reach), speed (durations), the hand they use
(subject 3 is left-handed, as in CAD-120) and habits (resting between steps, pouring longer,
where the idle hand goes, how often they depart from an activity's script).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from schemas.vocab import LEFT_HANDED_SUBJECTS

LEFT, RIGHT = 0, 1  # hand indices, as in SimulatedVideo.held_by


@dataclass(frozen=True)
class SubjectStyle:
    subject: int
    height_mm: float
    speed: float  # > 1 is faster: durations are divided by it
    dominant_hand: int  # LEFT or RIGHT
    reach_scale: float  # how far from the body objects get placed (1 = average)
    other_hand_probability: float  # chance of using the other hand for an object on its side
    null_between_probability: float  # chance of a rest (null) between two task cycles
    pour_scale: float  # multiplies pouring durations
    rest_on_table: bool  # idle hand rests on the table edge rather than hanging
    check_time_probability: float  # chance that a null segment includes a glance at the wrist
    sway_mm: float  # amplitude of the idle body sway
    variability: float  # multiplies the config's behaviour probabilities (reorder, repeat, skip, pause)


# Fixed styles of the dataset's subjects; any other subject id gets a style drawn from its id.
_BASE_STYLES = {
    1: {
        "height_mm": 1750.0,
        "speed": 1.0,
        "reach_scale": 1.0,
        "other_hand_probability": 0.15,
        "null_between_probability": 0.05,
        "pour_scale": 1.0,
        "rest_on_table": False,
        "check_time_probability": 0.1,
        "sway_mm": 8.0,
        "variability": 1.0,
    },
    3: {
        "height_mm": 1650.0,
        "speed": 0.85,
        "reach_scale": 0.92,
        "other_hand_probability": 0.1,
        "null_between_probability": 0.2,
        "pour_scale": 1.0,
        "rest_on_table": True,
        "check_time_probability": 0.25,
        "sway_mm": 12.0,
        "variability": 1.35,
    },
    4: {
        "height_mm": 1880.0,
        "speed": 1.22,
        "reach_scale": 1.12,
        "other_hand_probability": 0.25,
        "null_between_probability": 0.04,
        "pour_scale": 1.35,
        "rest_on_table": False,
        "check_time_probability": 0.05,
        "sway_mm": 6.0,
        "variability": 0.7,
    },
    5: {
        "height_mm": 1600.0,
        "speed": 0.95,
        "reach_scale": 0.95,
        "other_hand_probability": 0.12,
        "null_between_probability": 0.08,
        "pour_scale": 0.85,
        "rest_on_table": True,
        "check_time_probability": 0.1,
        "sway_mm": 10.0,
        "variability": 1.1,
    },
}
_MEAN_STYLE = {
    "height_mm": 1720.0,
    "speed": 1.0,
    "reach_scale": 1.0,
    "other_hand_probability": 0.15,
    "null_between_probability": 0.08,
    "pour_scale": 1.0,
    "check_time_probability": 0.12,
    "sway_mm": 9.0,
    "variability": 1.0,
}


def subject_style(subject: int, spread: float = 1.0) -> SubjectStyle:
    """The style of a subject; `spread` scales its differences from the mean style (0 = all alike)."""
    if subject in _BASE_STYLES:
        base: dict[str, Any] = dict(_BASE_STYLES[subject])  # SubjectStyle's fields but the two set below
    else:
        rng = np.random.default_rng([7919, subject])
        base = {
            "height_mm": float(rng.uniform(1600, 1900)),
            "speed": float(rng.uniform(0.78, 1.25)),
            "reach_scale": float(rng.uniform(0.9, 1.1)),
            "other_hand_probability": float(rng.uniform(0.1, 0.25)),
            "null_between_probability": float(rng.uniform(0.03, 0.2)),
            "pour_scale": float(rng.uniform(0.85, 1.35)),
            "rest_on_table": bool(rng.random() < 0.5),
            "check_time_probability": float(rng.uniform(0.05, 0.25)),
            "sway_mm": float(rng.uniform(6, 12)),
            "variability": float(rng.uniform(0.7, 1.35)),
        }
    for key, mean in _MEAN_STYLE.items():
        base[key] = mean + spread * (base[key] - mean)
    dominant = LEFT if subject in LEFT_HANDED_SUBJECTS else RIGHT
    return SubjectStyle(subject=subject, dominant_hand=dominant, **base)


def video_style(style: SubjectStyle, rng: np.random.Generator) -> SubjectStyle:
    """The subject on a given day: speed varies a little from video to video."""
    return replace(style, speed=style.speed * float(np.exp(rng.normal(0.0, 0.06))))


@dataclass(frozen=True)
class BodyDims:
    """Bone lengths (mm) from the subject's height, in the usual anthropometric proportions."""

    height: float

    @property
    def hip_height(self) -> float:
        return 0.52 * self.height

    @property
    def foot_height(self) -> float:
        return 0.035 * self.height

    @property
    def torso_above_hip(self) -> float:
        return 0.10 * self.height

    @property
    def neck_above_hip(self) -> float:
        return 0.29 * self.height

    @property
    def head_above_neck(self) -> float:
        return 0.10 * self.height

    @property
    def shoulder_half_width(self) -> float:
        return 0.10 * self.height

    @property
    def shoulder_below_neck(self) -> float:
        return 0.02 * self.height

    @property
    def hip_half_width(self) -> float:
        return 0.055 * self.height

    @property
    def upper_arm(self) -> float:
        return 0.186 * self.height

    @property
    def forearm(self) -> float:
        return 0.17 * self.height

    @property
    def thigh(self) -> float:
        return 0.245 * self.height

    @property
    def shin(self) -> float:
        return 0.245 * self.height

    @property
    def reach(self) -> float:
        return self.upper_arm + self.forearm
