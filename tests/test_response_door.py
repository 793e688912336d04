"""The door scenario's distractors (a walk that passes the microwave without opening it), the
CAD-120 simulation left byte-identical by them, and every scenario log a performance of its own."""

from __future__ import annotations

import hashlib
from dataclasses import fields

import numpy as np
import pytest

from schemas.vocab import JOINT_INDEX, SUBJECTS
from stages.anticipation.truth import frame_truth
from stages.ingest.robot_scenarios import (
    DOOR_LEAD_S,
    SCENARIOS,
    door_variant,
    nearest_approach,
    scenario_instructions,
    scenario_period,
    scenario_subject,
    scenario_tasks,
)
from stages.ingest.robot_simulation import CLOCK_START_NS, performance_index, recording_from_video
from stages.ingest.simulate import SimulationConfig, simulate_video
from stages.response.truth import DOOR_AFFORDANCES, truth_within

CONFIG = SimulationConfig(seed=0, depth=False)
# sha256 (first 16 hex digits) of simulate_video(CONFIG, 1, activity, 2, **kwargs)'s arrays and
# labels, computed with main's code before the pass_door variant existed (966911d).
BEFORE = {
    ("arranging_objects", False): "5f63d6c7f81eb3ca",
    ("microwaving_food", False): "fe90e7e903bf2573",
    ("microwaving_food", True): "d0e1497c8bfd3b5d",
    ("stacking_objects", False): "b7f0656d4e13bcad",
}


def digest(video) -> str:
    h = hashlib.sha256()
    for f in fields(video):
        value = getattr(video, f.name)
        if isinstance(value, np.ndarray):
            h.update(f.name.encode())
            h.update(np.ascontiguousarray(value).tobytes())
        elif f.name in ("segments", "object_types", "object_ids", "video_id", "activity"):
            h.update(repr(value).encode())
    return h.hexdigest()[:16]


@pytest.mark.parametrize(("activity", "carry"), sorted(BEFORE))
def test_the_cad120_simulation_is_byte_identical_to_before_the_distractors(activity, carry):
    kwargs = {"carry_to_door": True} if carry else {}
    assert digest(simulate_video(CONFIG, 1, activity, 2, **kwargs)) == BEFORE[(activity, carry)]


def hand_to(video, column: int) -> np.ndarray:
    hands = video.true_joints_mm[:, [JOINT_INDEX["LEFT_HAND"], JOINT_INDEX["RIGHT_HAND"]]]
    return np.linalg.norm(hands - video.true_object_centroids_mm[:, None, column], axis=-1)


@pytest.mark.parametrize("subject", SUBJECTS)
def test_the_distractor_carries_an_object_to_the_microwave_door_and_never_opens_it(subject):
    video = simulate_video(CONFIG, subject, "arranging_objects", 1000, pass_door=True)
    assert video.object_types[0] == "microwave" and len(video.object_types) == 2
    assert all(s.affordances[0] == "stationary" for s in video.segments)  # never reached, never opened
    assert float(np.abs(video.door_angle).max()) == 0.0
    placing = next(s for s in video.segments if s.sub_activity == "placing")
    set_down = video.true_object_centroids_mm[placing.end_frame - 1]
    start = video.true_object_centroids_mm[0]
    assert np.linalg.norm(set_down[1] - set_down[0]) < np.linalg.norm(start[1] - start[0]) - 100.0  # carried towards it
    assert np.linalg.norm(set_down[1] - set_down[0]) < 750.0  # set down beside it (the centroids' distance)
    assert hand_to(video, 0)[placing.end_frame - 1].min() < 750.0  # the placing hand within reach of it


def test_pass_door_is_a_variant_of_arranging_only():
    with pytest.raises(ValueError, match="pass_door is a variant of arranging_objects, not of 'stacking_objects'"):
        simulate_video(CONFIG, 1, "stacking_objects", 0, pass_door=True)


def test_the_door_scenario_has_distractors_passing_the_door_whose_instructions_are_scored():
    tasks = scenario_tasks("door", 6)
    assert [a for _, a in tasks].count("arranging_objects") == 2 and door_variant(*tasks[1]) == {
        "carry_to_door": False,
        "pass_door": True,
    }
    assert door_variant(*tasks[0]) == {"carry_to_door": True, "pass_door": False} and door_variant("pour", "x") == {}
    kind, activity = tasks[1]
    video = simulate_video(CONFIG, SUBJECTS[1], activity, performance_index(1, "door"), **door_variant(kind, activity))
    recording = recording_from_video(video, "passing", CONFIG.rate_hz, CLOCK_START_NS)
    instructions = scenario_instructions(recording, kind, np.random.default_rng([0, 1, 17]))
    assert len(instructions) == 4 and {i.object_id for i in instructions} == {1}  # about the microwave
    closest = nearest_approach(recording, 1)
    assert closest is not None
    at = int(recording.stamps_ns[closest])
    near = [i for i in instructions if at - DOOR_LEAD_S * 1e9 <= i.stamp_ns < at]
    assert len(near) >= 2  # half in the seconds before the person comes nearest to the door
    _, aff = frame_truth(recording.ground_truth, np.arange(1, len(recording.stamps_ns) + 1), 2)
    t = int(np.searchsorted(recording.stamps_ns, instructions[0].stamp_ns, side="right")) - 1
    assert not truth_within(aff, 0, t, len(aff), DOOR_AFFORDANCES).used  # opening would be a false positive


def test_every_scenario_log_is_a_performance_of_its_own():
    for scenario in ("pour", "door", "mixed"):
        performed = [
            (SUBJECTS[n % 4], a, performance_index(n, scenario))
            for n, (_, a) in enumerate(scenario_tasks(scenario, 24))
        ]
        assert len(set(performed)) == len(performed)
    assert [performance_index(n, None) for n in (0, 9, 10)] == [1000, 1000, 1001]  # the plain logs as before


@pytest.mark.parametrize("scenario", SCENARIOS)
def test_every_task_of_a_scenario_meets_every_subject(scenario):
    # in turn alone, the door's 6 tasks met only subjects 1 and 4 (microwaving) or 3 and 5
    period = scenario_period(scenario)
    met: dict[tuple[str, str], set[int]] = {}
    for n, task in enumerate(scenario_tasks(scenario, 4 * period)):
        met.setdefault(task, set()).add(scenario_subject(scenario, n, SUBJECTS))
    assert all(subjects == set(SUBJECTS) for subjects in met.values()), met
    assert [scenario_subject(scenario, n, SUBJECTS) for n in range(4)] == list(SUBJECTS)
