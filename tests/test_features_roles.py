"""Hands by role: a session and its mirror image give the same features, the active hand is
decided online, and a segment whose active hand is the left is described mirrored."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from anticipation_data import simulated_session
from features_synthetic import HAND_VELOCITY, synthetic_session

from schemas.feature_tables import KINDS
from schemas.vocab import JOINT_INDEX, JOINTS
from stages.anticipation.observe import truncate_session
from stages.features.frame import frame_quantities
from stages.features.segment import features_for_segments, raw_features
from stages.geometry import IMAGE_WIDTH
from stages.session import Session

SPEED = float(np.linalg.norm(HAND_VELOCITY))


def mirror_session(session: Session) -> Session:
    """The left-handed performance of `session`: every joint swapped with its other-side
    counterpart and every position reflected across the vertical plane y = 0 (the sagittal plane
    of a person facing the camera on its axis), boxes and image shifts mirrored in the image."""
    swap = [JOINTS.index(n.replace("LEFT_", "@").replace("RIGHT_", "LEFT_").replace("@", "RIGHT_")) for n in JOINTS]
    flip = np.array([1.0, -1.0, 1.0])
    boxes = session.object_boxes
    return replace(
        session,
        joint_positions=session.joint_positions[:, swap] * flip,
        joint_confidence=session.joint_confidence[:, swap],
        object_centroids=session.object_centroids * flip,
        object_boxes=np.stack(
            [IMAGE_WIDTH - boxes[..., 2], boxes[..., 1], IMAGE_WIDTH - boxes[..., 0], boxes[..., 3]], axis=-1
        ),
        object_transforms=session.object_transforms * np.array([1.0, -1.0, -1.0, 1.0, -1.0, 1.0]),
    )


def assert_same_features(a, b) -> None:
    for kind in KINDS:
        assert a.columns[kind] == b.columns[kind]
        np.testing.assert_allclose(a.array(kind), b.array(kind), rtol=0, atol=1e-9, err_msg=kind)


@pytest.mark.parametrize("subject", [1, 3])
def test_a_session_and_its_mirror_image_give_equal_features(subject):
    session = simulated_session(subject, "making_cereal")
    mirror = mirror_session(session)
    original, mirrored = frame_quantities(session), frame_quantities(mirror)
    # the mirror's active hand is the other side at every frame (no ties once a hand has moved)
    assert (mirrored.left_active[1:] == ~original.left_active[1:]).all()
    # the right-handed subject is mostly right-active, the left-handed one mostly left-active
    assert original.left_active.mean() == pytest.approx(float(subject == 3), abs=0.25)
    assert_same_features(raw_features(session, stride=2), raw_features(mirror, stride=2))


def test_the_mirror_is_not_a_relabelling_of_the_hands():
    """The active hand's lateral offset keeps its sign in the mirror (a relabelling of the hands
    alone would flip it), and it is the moving hand's."""
    session = synthetic_session()
    mirror = raw_features(mirror_session(session), stride=1)
    s = mirror.columns["skeleton"]
    skel = mirror.array("skeleton")
    # the right hand rests at y = -0.3 from the head and moves at HAND_VELOCITY (y < 0)
    np.testing.assert_allclose(skel[:, s.index("active_hand_distance_moved")], np.array([9, 14, 14]) * SPEED)
    np.testing.assert_allclose(skel[:, s.index("other_hand_distance_moved")], 0.0, atol=1e-12)
    assert (skel[:, s.index("active_hand_rel_head_y")] < -0.3).all()
    assert (skel[:, s.index("active_hand_displacement_y")] < 0).all()
    np.testing.assert_allclose(skel[:, s.index("other_hand_rel_head_y")], 0.3, atol=1e-12)


def test_a_segment_after_the_left_hand_takes_over_is_mirrored():
    """The right hand moves from frame 0, the left three times faster from position 25 on: the
    left's path overtakes the right's after position 37, so the last segment (positions 25..39)
    is described mirrored and the first two are not."""
    session = synthetic_session()
    left = JOINT_INDEX["LEFT_HAND"]
    t = np.arange(session.n_frames, dtype=np.float64)
    session.joint_positions[:, left] += np.maximum(t - 25, 0)[:, None] * 3 * HAND_VELOCITY
    frames = frame_quantities(session)
    assert frames.left_active.tolist() == [False] * 38 + [True] * 2
    features = features_for_segments(frames, [(1, 10), (11, 25), (26, 40)], stride=1)
    s = features.columns["skeleton"]
    moved = features.array("skeleton")[:, [s.index("active_hand_distance_moved"), s.index("other_hand_distance_moved")]]
    np.testing.assert_allclose(moved, [[9 * SPEED, 0], [14 * SPEED, 0], [14 * 3 * SPEED, 14 * SPEED]], atol=1e-12)
    # the mirrored segment's active hand is the left one, reflected: its y offset from the head
    # at the middle (position 32) is -(0.3 + 7 * 3 * vy)
    y = features.array("skeleton")[2, s.index("active_hand_rel_head_y")]
    assert y == pytest.approx(-(0.3 + 7 * 3 * HAND_VELOCITY[1]))
    # the temporal edge into the last segment takes its orientation: the active (left) hand's
    # distance between the middles, positions 17 and 32
    ts = features.array("temporal_skeleton")
    t_names = features.columns["temporal_skeleton"]
    assert ts[1, t_names.index("active_hand_distance")] == pytest.approx(7 * 3 * SPEED)


def test_the_decision_on_a_prefix_is_the_whole_sessions_for_the_frames_seen():
    session = simulated_session(3, "arranging_objects")
    whole = frame_quantities(session)
    assert whole.left_active.any() and not whole.left_active.all()  # the decision changes on the way
    truth = session.ground_truth
    assert truth is not None
    ends = [s.end_frame for s in truth.segments]
    full = raw_features(session, stride=2)
    for t in (5, 40, ends[1] - 1, ends[2] - 1, session.n_frames // 2, session.n_frames - 2):
        prefix = truncate_session(session, t + 1)
        seen = frame_quantities(prefix)
        assert (seen.left_active == whole.left_active[: t + 1]).all()
        done = sum(e <= t + 1 for e in ends)  # segments whole in the prefix (1-based frames 1..t + 1)
        if done == 0:
            continue
        part = raw_features(prefix, [(s.start_frame, s.end_frame) for s in truth.segments[:done]], stride=2)
        for kind in ("object", "skeleton", "object_object", "skeleton_object"):
            np.testing.assert_array_equal(part.array(kind), full.array(kind)[:done], err_msg=kind)
        for kind in ("temporal_object", "temporal_skeleton"):
            np.testing.assert_array_equal(part.array(kind), full.array(kind)[: done - 1], err_msg=kind)
