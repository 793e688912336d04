"""Trajectories: least squares recovers the control points of known curves, sampled curves run
from the current position to the target, future frames move the held object and its hand only;
the motion model fitted on simulated sessions round-trips, and only training subjects reach it."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from pipeline.engine.graph import expand
from pipeline.engine.step import SessionRef
from pipeline.steps import PIPELINE
from schemas.vocab import SUB_ACTIVITY_INDEX
from stages.anticipation.augmented import frames_at
from stages.anticipation.motion import MOTION_MODEL_FILES, MotionModel, fit_motion_model
from stages.anticipation.trajectories import (
    LEFT_HAND,
    RIGHT_HAND,
    bezier,
    fit_trajectories,
    future_frames,
    holding_hand,
    normalised,
)
from stages.features.frame import frame_quantities
from stages.features.segment import features_for_segments
from tests.anticipation_data import TRAIN, simulated_session

MOVING = SUB_ACTIVITY_INDEX["moving"]
KNOWN = np.array([[0.2, 0.5, 0.1], [0.7, 0.3, -0.1]])


def known_paths(rng: np.random.Generator, noise: float) -> list[tuple[int, np.ndarray]]:
    """Curves of KNOWN control points between random ends, with noise, normalised."""
    out = []
    for _ in range(40):
        start, end = rng.normal(size=3), rng.normal(size=3)
        length = int(rng.integers(10, 30))
        path = bezier(start, end, KNOWN, np.linspace(0, 1, length))
        path[1:-1] += noise * np.linalg.norm(end - start) * rng.standard_normal((length - 2, 3))
        out.append((MOVING, normalised(path)))
    return out


def test_least_squares_recovers_known_control_points() -> None:
    model = fit_trajectories(known_paths(np.random.default_rng(0), 0.01))
    assert model.counts[MOVING] == 40
    np.testing.assert_allclose(model.controls[MOVING], KNOWN, atol=0.01)
    assert np.all(model.spread[MOVING] < 0.05)
    # a sub-activity without trajectories takes the fold's pooled fit
    np.testing.assert_allclose(model.controls[SUB_ACTIVITY_INDEX["reaching"]], model.controls[MOVING])
    exact = fit_trajectories(known_paths(np.random.default_rng(0), 0.0))
    np.testing.assert_allclose(exact.controls[MOVING], KNOWN, atol=1e-9)
    assert np.all(exact.spread < 1e-9)


def test_sampled_curves_start_here_end_at_the_target_and_are_seeded() -> None:
    model = fit_trajectories(known_paths(np.random.default_rng(1), 0.05))
    start, target = np.array([1.5, 0.2, 0.9]), np.array([1.2, -0.3, 1.1])
    curve = model.sample(MOVING, start, target, 12, np.random.default_rng(3))
    assert curve.shape == (13, 3)
    np.testing.assert_allclose(curve[0], start, atol=1e-12)
    np.testing.assert_allclose(curve[-1], target, atol=1e-12)
    again = model.sample(MOVING, start, target, 12, np.random.default_rng(3))
    assert again.tobytes() == curve.tobytes()
    assert model.sample(MOVING, start, target, 12, np.random.default_rng(4)).tobytes() != curve.tobytes()
    with pytest.raises(ValueError, match="at least one future frame"):
        model.sample(MOVING, start, target, 0, np.random.default_rng(3))


def test_future_frames_move_the_held_object_and_its_hand_only() -> None:
    frames = frame_quantities(simulated_session(1, "arranging_objects"))
    t, n, obj = 60, 8, 0
    observed = frames_at(frames, np.arange(t + 1))  # the frames seen by position t
    path = observed.centroids[t, obj] + np.linspace(0.02, 0.3, n)[:, None] * np.array([0.0, 0.0, 1.0])
    out = future_frames(observed, path, obj, start=t - 5)
    assert out.n_frames == 6 + n
    assert out.frame_numbers[-1] == observed.frame_numbers[t] + n
    np.testing.assert_allclose(out.centroids[6:, obj], path)
    hand = holding_hand(observed, obj, t)
    offset = observed.joints[t, hand] - observed.centroids[t, obj]
    np.testing.assert_allclose(out.joints[6:, hand], path + offset)
    others = [j for j in range(observed.joints.shape[1]) if j != hand]
    np.testing.assert_array_equal(out.joints[6:, others], np.repeat(observed.joints[t : t + 1, others], n, 0))
    still = [k for k in range(observed.n_objects) if k != obj]
    np.testing.assert_array_equal(out.centroids[6:, still], np.repeat(observed.centroids[t : t + 1, still], n, 0))
    np.testing.assert_array_equal(out.joints[:6], observed.joints[t - 5 :])  # the observed frames untouched
    assert out.boxes[-1, obj, 1] < observed.boxes[t, obj, 1]  # lifted: higher in the image
    # a free hand follows its curve; the features come from the same code as observed frames
    free = future_frames(observed, path, RIGHT_HAND, start=t - 5)
    np.testing.assert_allclose(free.joints[6:, 4], path)  # FEATURE_JOINTS[4] is RIGHT_HAND
    np.testing.assert_array_equal(free.centroids[6:], np.repeat(observed.centroids[t : t + 1], n, 0))
    numbers = free.frame_numbers
    features = features_for_segments(free, [(int(numbers[0]), int(numbers[5])), (int(numbers[6]), int(numbers[-1]))], 2)
    assert features.n_segments == 2
    with pytest.raises(ValueError, match="no mover"):
        future_frames(observed, path, observed.n_objects)
    assert LEFT_HAND == -2


def test_motion_model_on_simulated_sessions_round_trips(tmp_path) -> None:
    sessions = [simulated_session(s, a) for s, a in TRAIN]
    model = fit_motion_model(sessions, contact_m=0.15)
    assert model.training_sessions == tuple(sorted(s.info.session_id for s in sessions))
    assert model.trajectories.counts.sum() > 20
    assert model.potentials.samples.max() > 5
    model.save(tmp_path / "a")
    fit_motion_model(sessions[::-1], contact_m=0.15).save(tmp_path / "b")  # order does not matter
    for name in MOTION_MODEL_FILES:
        assert (tmp_path / "a" / name).read_bytes() == (tmp_path / "b" / name).read_bytes()
    loaded = MotionModel.load(tmp_path / "a")
    assert loaded.potentials.params.tobytes() == model.potentials.params.tobytes()
    assert loaded.trajectories.controls.tobytes() == model.trajectories.controls.tobytes()
    with pytest.raises(FileNotFoundError, match="fit step writes it"):
        MotionModel.load(tmp_path)


def test_only_training_subjects_reach_the_fitted_model() -> None:
    """The fit step of a fold reads the converted sessions and features of the fold's training
    subjects only, so a test subject's session cannot change what it learns."""
    refs = [
        SessionRef(f"s{i}", "mcap", f"Subject{i}", "a", Path("/x"), (Path(f"/x/s{i}.mcap"),), locator=f"/x/s{i}.mcap")
        for i in (1, 3, 5)
    ]
    graph = expand(PIPELINE, refs, {})
    deps = set(graph.instances[("fit", "fold-Subject5")].deps)
    assert deps == {("features", "s1"), ("features", "s3"), ("convert", "s1"), ("convert", "s3")}
