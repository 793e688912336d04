"""The simulated world's statistics against CAD120.md's ground truth and the paper's tracker figures.

One 4-subject x 10-activity x 3-video corpus (no files, no depth) is simulated once per module.
"""

from __future__ import annotations

import collections
import importlib.util
import sys
from pathlib import Path

import numpy as np
import pytest

from schemas.vocab import ACTIVITIES, JOINT_INDEX, TYPE_AFFORDANCES
from stages.ingest.simulate import SimulationConfig, simulate_video
from stages.ingest.simulate.scripts import build_script
from stages.ingest.simulate.sensor import box_iou
from stages.ingest.simulate.subjects import subject_style

REAL_MEDIAN_FRAMES = {
    "reaching": 33,
    "moving": 51,
    "placing": 37,
    "null": 34,
    "opening": 81,
    "closing": 76,
    "pouring": 84,
    "drinking": 51,
    "eating": 35,
    "cleaning": 171,
}
REAL_TOP_TRANSITIONS = [
    ("reaching", "moving"),
    ("moving", "placing"),
    ("placing", "reaching"),
    ("null", "reaching"),
    ("reaching", "opening"),
    ("opening", "reaching"),
    ("moving", "eating"),
    ("reaching", "closing"),
    ("moving", "pouring"),
    ("pouring", "moving"),
    ("moving", "drinking"),
    ("drinking", "moving"),
]
HANDS = [JOINT_INDEX["LEFT_HAND"], JOINT_INDEX["RIGHT_HAND"]]
REPO = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def corpus():
    config = SimulationConfig(depth=False)
    return [simulate_video(config, s, a, i) for s in config.subjects for a in ACTIVITIES for i in range(3)]


def test_sub_activity_median_durations_within_25_percent(corpus):
    lengths = collections.defaultdict(list)
    for v in corpus:
        for seg in v.segments:
            lengths[seg.sub_activity].append(seg.length)
    for name, real in REAL_MEDIAN_FRAMES.items():
        median = float(np.median(lengths[name]))
        assert abs(median / real - 1) <= 0.25, f"{name}: median {median} frames against CAD-120's {real}"


def test_objects_per_activity_are_cad120s_typical_sets(corpus):
    for v in corpus:
        types, a = v.object_types, v.activity
        if a == "arranging_objects":
            assert types in (("box",), ("book",))
        elif a == "picking_objects":
            assert len(types) == 1
        elif a == "having_meal":
            assert types == ("cup",)
        elif a == "making_cereal":
            assert sorted(types) == ["bowl", "box", "milk"]
        elif a == "taking_medicine":
            assert sorted(types) == ["cup", "medcinebox"]
        elif a == "cleaning_objects":
            assert sorted(types) == ["cloth", "microwave"]
        elif a in ("microwaving_food", "taking_food"):
            assert "microwave" in types and len(types) == 2 and set(types) - {"microwave"} <= {"bowl", "box", "cup"}
        else:
            assert 2 <= len(types) <= 5 and set(types) <= {"box", "bowl", "plate"}
        assert v.object_ids == tuple(range(1, len(types) + 1))
    counts = collections.Counter(len(v.object_types) for v in corpus)
    assert set(counts) == {1, 2, 3, 4, 5}


def test_the_ten_most_frequent_real_transitions_are_frequent_here(corpus):
    transitions = collections.Counter()
    for v in corpus:
        subs = [s.sub_activity for s in v.segments]
        transitions.update(zip(subs, subs[1:]))
    # 16: the folded placings and the rests within cycles add moving -> reaching and moving -> null.
    frequent = {t for t, _ in transitions.most_common(16)}
    for t in REAL_TOP_TRANSITIONS:
        assert t in frequent, f"{t} is not among the simulator's 16 most frequent transitions"


def test_first_and_last_sub_activities_follow_cad120(corpus):
    first = collections.Counter(v.segments[0].sub_activity for v in corpus)
    last = collections.Counter(v.segments[-1].sub_activity for v in corpus)
    n = len(corpus)
    assert 0.65 <= first["null"] / n <= 0.87  # CAD-120: 96 of 126
    assert set(first) <= {"null", "moving", "reaching"} and first["moving"] > 0 and first["reaching"] > 0
    assert (last["null"] + last["placing"] + last["closing"]) / n >= 0.85  # CAD-120: 119 of 126
    assert last["null"] > 0 and last["placing"] > 0 and last["closing"] > 0


def test_segments_tile_the_labelled_range_and_videos_have_cad120_sizes(corpus):
    for v in corpus:
        segs = v.segments
        assert segs[-1].end_frame == v.n_frames
        assert all(a.end_frame + 1 == b.start_frame for a, b in zip(segs, segs[1:]))
        assert 1 <= segs[0].start_frame <= 51
        assert v.n_frames >= 160 and 3 <= len(segs) <= 25  # CAD-120: 3 to 25 segments
        assert len(v.video_id) == 10 and v.video_id.isdigit()
    assert any(v.segments[0].start_frame > 1 for v in corpus)
    assert len({v.video_id for v in corpus}) == len(corpus)
    lengths = [v.n_frames for v in corpus]
    assert 350 <= np.median(lengths) <= 650  # CAD-120: median 490


def test_affordances_are_allowed_for_their_object_types(corpus):
    for v in corpus:
        for seg in v.segments:
            assert len(seg.affordances) == len(v.object_types)
            for aff, t in zip(seg.affordances, v.object_types):
                assert aff in TYPE_AFFORDANCES[t], f"{v.video_id}: {t} cannot be {aff}"
            if seg.sub_activity in ("null", "eating"):
                assert set(seg.affordances) == {"stationary"}
            if seg.sub_activity == "pouring":
                assert {"pourable", "pourto"} <= set(seg.affordances)
            if seg.sub_activity == "cleaning":
                assert {"cleaner", "cleanable"} <= set(seg.affordances)


def test_hand_joints_within_10cm_in_about_83_percent_of_frames(corpus):
    err = np.concatenate(
        [np.linalg.norm(v.noisy_joints_mm[:, HANDS] - v.true_joints_mm[:, HANDS], axis=-1).ravel() for v in corpus]
    )
    share = float(np.mean(err < 100.0))
    assert 0.78 <= share <= 0.88, share


def test_a_resting_hand_appears_slower_than_a_moving_hand_really_moves(corpus):
    # the jitter's spread is calibrated; its speed must leave motion visible (sensor.py docstring)
    at_rest, moving = [], []
    for v in corpus:
        true_speed = np.linalg.norm(np.diff(v.true_joints_mm[:, HANDS], axis=0), axis=-1)
        seen_speed = np.linalg.norm(np.diff(v.noisy_joints_mm[:, HANDS], axis=0), axis=-1)
        at_rest.append(seen_speed[true_speed < 2.0])
        moving.append(true_speed[true_speed > 10.0])
    assert np.median(np.concatenate(at_rest)) < 0.75 * np.median(np.concatenate(moving))


def test_tracked_boxes_overlap_the_object_in_about_78_percent_of_frames(corpus):
    iou = np.concatenate([box_iou(v.tracked_boxes, v.true_boxes).ravel() for v in corpus])
    share = float(np.mean(iou >= 0.1))
    assert 0.70 <= share <= 0.86, share


def test_tracker_losses_are_degenerate_or_off_image_and_reacquired(corpus):
    boxes = np.concatenate([v.tracked_boxes.reshape(-1, 4) for v in corpus])
    degenerate = (boxes[:, 2] <= boxes[:, 0]) | (boxes[:, 3] <= boxes[:, 1])
    off_image = (boxes[:, 0] >= 640) | (boxes[:, 2] < 0)
    assert degenerate.any() and off_image.any()
    assert np.mean(degenerate | off_image) < 0.15
    after = []  # the IoU right after each failure episode: the tracker is back on the object
    for v in corpus:
        iou = box_iou(v.tracked_boxes, v.true_boxes)
        frames, objs = np.nonzero(v.tracker_failed[:-1] & ~v.tracker_failed[1:])
        after.append(iou[frames + 1, objs])
    after = np.concatenate(after)
    assert len(after) > 100 and np.mean(after > 0.2) > 0.95  # thin boxes (a plate seen edge-on) jitter most


def test_a_held_object_rides_with_its_hand(corpus):
    for v in corpus:
        n = v.n_frames
        for k in range(len(v.object_ids)):
            held = v.held_by[:, k] >= 0
            if not held.any():
                continue
            hand = v.true_joints_mm[np.arange(n), HANDS[0] + np.clip(v.held_by[:, k], 0, 1)]
            dist = np.linalg.norm(v.true_object_centroids_mm[:, k] - hand, axis=-1)
            assert dist[held].max() <= 30.0
            # Unheld objects do not move (apart from the microwave, which never moves).
            still = ~held[1:] & ~held[:-1]
            step = np.linalg.norm(np.diff(v.true_object_centroids_mm[:, k], axis=0), axis=-1)
            assert step[still].max(initial=0.0) < 1e-6


def test_true_boxes_are_the_projected_objects(corpus):
    from stages.geometry import openni_mm_to_pixel

    for v in corpus[::7]:
        u, w = openni_mm_to_pixel(v.true_object_centroids_mm)
        b = v.true_boxes
        assert np.all((b[..., 0] <= u) & (u <= b[..., 2]) & (b[..., 1] <= w) & (w <= b[..., 3]))
        assert np.all((b[..., 0] >= 0) & (b[..., 2] < 640) & (b[..., 1] >= 0) & (b[..., 3] < 480))


def test_subjects_differ_in_handedness_and_height(corpus):
    def holding_share(subject: int, hand: int) -> float:
        held = np.concatenate([v.held_by.ravel() for v in corpus if v.subject == subject])
        return float(np.mean(held[held >= 0] == hand))

    assert holding_share(3, 0) > 0.7  # subject 3 is left-handed
    for s in (1, 4, 5):
        assert holding_share(s, 1) > 0.7
    heights = {v.subject: v.height_mm for v in corpus}
    assert max(heights.values()) - min(heights.values()) >= 200.0


def test_bone_lengths_are_fixed_within_a_video(corpus):
    from schemas.vocab import BONES

    for v in corpus[::11]:
        for a, b in BONES:
            length = np.linalg.norm(v.true_joints_mm[:, a] - v.true_joints_mm[:, b], axis=-1)
            if JOINT_INDEX["TORSO"] in (a, b) and (
                JOINT_INDEX["LEFT_HIP"] in (a, b) or JOINT_INDEX["RIGHT_HIP"] in (a, b)
            ):
                continue  # the spine bends at the hips: torso to hip is no rigid bone
            assert np.ptp(length) < 1.0, (v.video_id, a, b)


def test_orientations_are_rotations(corpus):
    r = corpus[0].orientations.reshape(-1, 3, 3)
    assert np.allclose(r @ np.swapaxes(r, 1, 2), np.eye(3), atol=1e-4)
    assert np.allclose(np.linalg.det(r), 1.0, atol=1e-4)


def test_true_motion_is_smooth(corpus):
    """No joint of the true skeleton moves faster than a quick human hand (about 2 m/s)."""
    for v in corpus:
        step = np.linalg.norm(np.diff(v.true_joints_mm, axis=0), axis=-1)
        assert step.max() < 150.0, (v.video_id, float(step.max()))


def test_the_next_sub_activity_is_as_hard_to_guess_as_in_cad120(corpus):
    """Issue 13's realism metric (bench/simulator_realism.py) within 0.02 of CAD-120's at every order."""
    spec = importlib.util.spec_from_file_location("simulator_realism", REPO / "bench" / "simulator_realism.py")
    realism = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = realism  # its dataclasses look their module up there
    spec.loader.exec_module(realism)
    videos = [
        realism.LabelledVideo(
            v.subject,
            v.activity,
            v.video_id,
            tuple(s.sub_activity for s in v.segments),
            tuple(s.length for s in v.segments),
        )
        for v in corpus
    ]
    result = realism.measure(videos)
    for order, real in realism.real_values()["top3"].items():
        assert abs(result["top3"][order]["figure"] - real) <= 0.02, (order, result["top3"][order], real)


def test_behaviour_probabilities_are_checked():
    with pytest.raises(ValueError, match="pour_repeat_probability must be a probability"):
        SimulationConfig(pour_repeat_probability=1.5)


def _labels(activity: str, config: SimulationConfig, n: int = 20) -> list[tuple[str, ...]]:
    style = subject_style(1)  # variability 1: the config's probabilities as they are
    return [
        tuple(s.sub_activity for s in build_script(activity, style, np.random.default_rng(i), config).steps)
        for i in range(n)
    ]


def test_sips_repeat_as_often_as_allowed_but_a_pill_is_taken_once():
    config = SimulationConfig(depth=False, repeat_probability=1.0, max_repeats=2, cycle_order_probability=0.0)
    for labels in _labels("taking_medicine", config):
        assert labels.count("eating") == 1 and labels.count("drinking") == 3, labels


def test_two_bites_in_a_row_share_one_move():
    plain = {"repeat_probability": 0.0, "skip_placing_probability": 0.0, "pause_within_probability": 0.0}
    meals = _labels("having_meal", SimulationConfig(depth=False, **plain), 40)
    assert any(("eating", "moving", "eating") == m[i : i + 3] for m in meals for i in range(len(m)))
    assert not any(("moving", "moving") == m[i : i + 2] for m in meals for i in range(len(m))), meals
