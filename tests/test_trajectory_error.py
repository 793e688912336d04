"""Trajectory error (Fig. 13): the modified Hausdorff distance on hand-made curves, the Kalman
filter on a straight constant-velocity path, its target, and the rows of a simulated session."""

from __future__ import annotations

import numpy as np
import pytest

from stages.anticipation.trajectories import LEFT_HAND, RIGHT_HAND, mover_positions
from stages.anticipation.trajectory_error import (
    PARTICLE_ESTIMATES,
    aligned,
    kalman_path,
    modified_hausdorff,
    mover_trajectory,
    particle_trajectories,
    trajectory_error_rows,
    trajectory_mover,
    trajectory_queries,
)
from stages.features.frame import frame_quantities
from tests.anticipation_data import TEST, fold_models, fold_motion, simulated_session


def test_modified_hausdorff_of_hand_made_curves() -> None:
    a = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]])
    b = np.array([[0.0, 1.0, 0.0], [1.0, 1.0, 0.0], [2.0, 1.0, 0.0]])
    # a -> b: 1 and 1; b -> a: 1, 1 and sqrt(2): the larger mean
    assert modified_hausdorff(a, b) == pytest.approx((2 + np.sqrt(2)) / 3)
    assert modified_hausdorff(b, a) == modified_hausdorff(a, b)
    assert modified_hausdorff(a, a) == 0.0
    with pytest.raises(ValueError, match="both need one"):
        modified_hausdorff(a, np.zeros((0, 3)))


def test_a_short_anticipation_is_held_at_its_last_point() -> None:
    path = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]])
    assert aligned(path, 4).tolist() == [[0, 0, 0], [1, 0, 0], [1, 0, 0], [1, 0, 0]]
    assert aligned(path, 1).tolist() == [[0, 0, 0]]


def test_the_kalman_filter_predicts_a_constant_velocity_path_exactly() -> None:
    line = np.array([0.1, 0.2, 0.3]) + np.arange(14)[:, None] * np.array([0.01, -0.02, 0.005])
    assert np.allclose(kalman_path(line[:6], 8), line[6:], atol=1e-12)
    # a target where the line goes changes nothing; one elsewhere pulls the end towards it
    assert np.allclose(kalman_path(line[:6], 8, line[-1]), line[6:], atol=1e-12)
    goal = np.array([1.0, 1.0, 1.0])
    pulled = kalman_path(line[:6], 8, goal)
    assert np.linalg.norm(pulled[-1] - goal) < 0.5 * np.linalg.norm(line[-1] - goal)


def test_rows_per_query_and_horizon_in_cm() -> None:
    session = simulated_session(*TEST[0])
    frames = frame_quantities(session)
    points = list(range(10, session.n_frames, 7))
    queries = trajectory_queries(session, frames, points)
    assert queries and all(q.first <= q.observed_until < q.last for q in queries)
    assert {q.progress for q in queries} <= set(range(10))
    # the truth itself anticipated: no error; standing still: the distance it moved
    truth = [(frames.centroids[:, q.mover] if q.mover >= 0 else None, q) for q in queries if q.mover >= 0]
    exact = [c[q.observed_until + 1 : q.last + 1] for c, q in truth]
    rows = trajectory_error_rows("oracle", [q for _, q in truth], exact, frames, (1.0, 3.0), 14.0)
    assert len(rows["mhd_cm"]) == 2 * len(truth) and max(rows["mhd_cm"]) == 0.0
    still = [c[q.observed_until][None] for c, q in truth]
    rows = trajectory_error_rows("still", [q for _, q in truth], still, frames, (1.0,), 14.0)
    assert max(rows["mhd_cm"]) > 1.0


def test_a_trajectory_moves_the_thing_it_starts_at() -> None:
    session = simulated_session(*TEST[0])
    frames = frame_quantities(session)
    t = 40
    for mover in (1, RIGHT_HAND, LEFT_HAND):
        start = mover_positions(frames, mover)[t]
        curve = start + np.linspace(0.0, 0.3, 8)[:, None] * np.array([1.0, 0.0, 0.0])
        assert trajectory_mover(frames, t, curve[1:]) == mover
        assert np.array_equal(mover_trajectory(frames, t, mover, curve, 3), curve[:3])
    # a trajectory of another thing, or none, leaves the mover where it was
    held = mover_trajectory(frames, t, 0, mover_positions(frames, 1)[t][None], 4)
    assert np.array_equal(held, np.repeat(frames.centroids[t, 0][None], 4, axis=0))
    assert np.array_equal(mover_trajectory(frames, t, 0, None, 2), held[:2])


def test_the_particles_trajectories_of_full() -> None:
    detection, model = fold_models()
    session = simulated_session(*TEST[0])
    frames = frame_quantities(session)
    queries = trajectory_queries(session, frames, list(range(30, session.n_frames, 40)))[:3]
    assert len(queries) == 3
    found = particle_trajectories(session, queries, detection, model, fold_motion(), 20, keep=1)
    assert [len(found[e]) for e in PARTICLE_ESTIMATES] == [len(queries)] * 2
    assert all(p.shape == (20, 3) for p in found["full_map"])
    # one particle kept: its trajectory is the mean
    assert all(np.array_equal(a, b) for a, b in zip(found["full_map"], found["full_mean"]))
    several = particle_trajectories(session, queries, detection, model, fold_motion(), 20)
    assert np.array_equal(several["full_map"][0], found["full_map"][0])  # seeded per point: the same best
    assert not all(np.array_equal(a, b) for a, b in zip(several["full_map"], several["full_mean"]))
