"""Scenarios of the paper's robot experiment (section 8.4) for the simulated robot logs.

- pour: interaction tasks on the table, about half of them reaching for the cup and drinking
  (having_meal, taking_medicine), the others with no cup (making_cereal, stacking, arranging,
  unstacking); each log carries INSTRUCTIONS_PER_TASK "pour" instructions at uniformly random
  instants (at least MARGIN_S from either end): 10 logs give the paper's 40 decisions.
- door: microwaving_food with the food carried to the microwave and the door opened with it in
  the hand (simulate_video's carry_to_door, as the paper's person carries something to put into
  the fridge), and two kinds of distractor: arranging_objects beside the microwave, an object
  carried from the table's far side to its door and set down there, the door never opened
  (simulate_video's pass_door: the walk that passes the door), and stacking, which never goes
  near it (no microwave in its scene). A door task's "door" instructions fall half in the
  `DOOR_LEAD_S` before the person comes to the door (first reaches it; for a distractor, sets
  the carried object down nearest to it), half anywhere.
- mixed: pour and door tasks alternately.
The scripted world has CAD-120's activities only: the person stands behind the table (no walk
towards a fridge), and a task without a cup (a door) holds no such object. The ground truth
(/atcrf/simulated_ground_truth) says whether and when the cup is used or the door reached
(stages.response.truth): never, for a distractor.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from stages.ingest.robot_bag_writer import Instruction, RobotRecording
from stages.session import Labeling

SCENARIOS = ("pour", "door", "mixed")
POUR_TASKS = (
    "having_meal",
    "making_cereal",
    "taking_medicine",
    "stacking_objects",
    "having_meal",
    "arranging_objects",
    "taking_medicine",
    "unstacking_objects",
    "having_meal",
    "making_cereal",
)
DOOR_TASKS = (
    "microwaving_food",
    "arranging_objects",  # beside the microwave (pass_door)
    "microwaving_food",
    "stacking_objects",
    "microwaving_food",
    "arranging_objects",
)
INSTRUCTIONS_PER_TASK = 4
MARGIN_S = 1.0  # no instruction in the first and last second of a log
DOOR_LEAD_S = 3.0
DOOR_OBJECT_TYPES = ("microwave",)  # CAD-120's only object with a door (no fridge in its vocabulary)
AT_THE_DOOR = ("reachable", "openable")  # the door's object reached or opened: the person is there


def door_reach(labeling: Labeling | None, object_ids: Sequence[int], object_id: int) -> int | None:
    """The 0-based frame (of the labeling's 1-based numbering) at which the person first reaches
    or opens the door of `object_id`; None when they never do."""
    if labeling is None or object_id not in object_ids:
        return None
    column = list(object_ids).index(object_id)
    return next((s.start_frame - 1 for s in labeling.segments if s.affordances[column] in AT_THE_DOOR), None)


def nearest_approach(recording: RobotRecording, object_id: int) -> int | None:
    """The 0-based frame at which another object is first brought nearest to `object_id`'s
    centroid (a distractor's object set down beside the door); None when the recording has no
    such object (or never sees two)."""
    if object_id not in recording.object_ids or recording.object_centroids is None:
        return None
    column = list(recording.object_ids).index(object_id)
    centroids = recording.object_centroids
    d = np.linalg.norm(centroids - centroids[:, column : column + 1], axis=-1)  # (N, K)
    d = np.where(np.isnan(d), np.inf, d)  # an unseen position is never the nearest
    d[:, column] = np.inf
    nearest = d.min(axis=1)
    return int(np.argmin(nearest)) if np.isfinite(nearest).any() else None


def door_variant(kind: str | None, activity: str) -> dict[str, bool]:
    """simulate_video's keyword arguments of a scenario's task: the door task carries the food to
    the door, the arranging distractor passes it; every other task is CAD-120's."""
    if kind != "door":
        return {}
    return {"carry_to_door": activity == "microwaving_food", "pass_door": activity == "arranging_objects"}


def scenario_tasks(scenario: str, count: int) -> list[tuple[str, str]]:
    """(instruction kind, activity) of the `count` logs of a scenario."""
    if scenario not in SCENARIOS:
        raise ValueError(f"unknown scenario {scenario!r} (expected one of {', '.join(SCENARIOS)})")
    out = []
    for n in range(count):
        kind = scenario if scenario != "mixed" else ("pour", "door")[n % 2]
        tasks = POUR_TASKS if kind == "pour" else DOOR_TASKS
        out.append((kind, tasks[(n // 2 if scenario == "mixed" else n) % len(tasks)]))
    return out


def scenario_period(scenario: str) -> int:
    """After how many logs the scenario's (kind, activity) sequence repeats."""
    if scenario == "mixed":
        return math.lcm(2 * len(POUR_TASKS), 2 * len(DOOR_TASKS))
    return len(POUR_TASKS if scenario == "pour" else DOOR_TASKS)


def scenario_subject(scenario: str, n: int, subjects: Sequence[int]) -> int:
    """The subject of log n: the subjects in turn, shifted after each period of the tasks by the
    least step that makes the period and the number of subjects coprime, so that every task meets
    every subject (in turn alone, a period of 6 would give each task only half the subjects)."""
    period, k = scenario_period(scenario), len(subjects)
    step = next(s for s in range(k) if math.gcd(period + s, k) == 1)
    return subjects[(n + step * (n // period)) % k]


def _object_id(recording: RobotRecording, types: Sequence[str]) -> int:
    return next((i for i, t in zip(recording.object_ids, recording.object_types) if t in types), 0)


def _uniform(stamps: np.ndarray, k: int, rng: np.random.Generator, low_ns: int, high_ns: int) -> list[int]:
    low, high = max(low_ns, int(stamps[0] + MARGIN_S * 1e9)), min(high_ns, int(stamps[-1] - MARGIN_S * 1e9))
    if high <= low:
        return []
    return [int(x) for x in rng.integers(low, high, size=k)]


def scenario_instructions(recording: RobotRecording, kind: str, rng: np.random.Generator) -> tuple[Instruction, ...]:
    """The instructions of one log of a scenario (module docstring), in stamp order."""
    stamps = np.asarray(recording.stamps_ns, dtype=np.int64)
    anywhere = (int(stamps[0]), int(stamps[-1]))
    if kind == "pour":
        object_id = _object_id(recording, ("cup",))
        chosen = _uniform(stamps, INSTRUCTIONS_PER_TASK, rng, *anywhere)
    elif kind == "door":
        object_id = _object_id(recording, DOOR_OBJECT_TYPES)
        reach = door_reach(recording.ground_truth, recording.object_ids, object_id)
        if reach is None:
            reach = nearest_approach(recording, object_id)
        near = INSTRUCTIONS_PER_TASK // 2 if reach is not None else 0
        chosen = []
        if reach is not None:
            at = int(stamps[min(reach, len(stamps) - 1)])
            chosen = _uniform(stamps, near, rng, at - int(DOOR_LEAD_S * 1e9), at - int(0.3e9))
        chosen += _uniform(stamps, INSTRUCTIONS_PER_TASK - len(chosen), rng, *anywhere)
    else:
        raise ValueError(f"unknown instruction kind {kind!r} (expected pour or door)")
    return tuple(Instruction(s, kind, object_id) for s in sorted(chosen))
