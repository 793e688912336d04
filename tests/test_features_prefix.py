"""Prefix-sum additive features equal direct computations for random segments."""

from __future__ import annotations

import numpy as np
import pytest
from features_synthetic import synthetic_session

from schemas.feature_tables import FEATURE_JOINT_ROLES, KINDS
from stages.features.frame import frame_quantities
from stages.features.prefix import AdditiveFeatures
from stages.features.segment import additive_only, features_for_segments
from stages.features.stride import StridedPathLength


def random_segments(rng: np.random.Generator, n_frames: int, count: int) -> tuple[np.ndarray, np.ndarray]:
    starts = rng.integers(0, n_frames, count)
    ends = np.minimum(starts + rng.integers(0, 30, count), n_frames - 1)
    return starts, ends


@pytest.mark.parametrize("stride", [1, 2, 5, 7])
def test_path_length_equals_direct_sum(stride):
    rng = np.random.default_rng(stride)
    points = np.cumsum(rng.normal(size=(120, 3, 3)), axis=0)
    path = StridedPathLength(points, stride)
    starts, ends = random_segments(rng, 120, 200)
    got = path(starts, ends)
    for i, (a, b) in enumerate(zip(starts, ends)):
        frames = np.unique(np.append(np.arange(a, b + 1, stride), b))
        direct = np.linalg.norm(np.diff(points[frames], axis=0), axis=-1).sum(axis=0)
        np.testing.assert_allclose(got[i], direct, rtol=1e-10, atol=1e-10)


@pytest.mark.parametrize("stride", [1, 5])
def test_additive_features_equal_the_segment_features(stride):
    session = synthetic_session(
        n_frames=90, seed=11, object_positions=((2, 0, 1), (2, 1, 1), (3, 0, 1)), segments=((1, 90),)
    )
    frames = frame_quantities(session)
    additive = AdditiveFeatures(frames, stride)
    rng = np.random.default_rng(0)
    starts, ends = random_segments(rng, 90, 40)
    batch = additive.segment(starts, ends)
    for i, (a, b) in enumerate(zip(starts, ends)):
        direct = additive_only(features_for_segments(frames, [(a + 1, b + 1)], stride))
        for kind in ("object", "skeleton", "object_object", "skeleton_object"):
            assert direct.columns[kind] == additive.columns[kind]
            np.testing.assert_allclose(getattr(batch, kind)[i], direct.array(kind)[0], rtol=1e-9, atol=1e-12)
    assert set(additive.columns) == set(KINDS)


@pytest.mark.parametrize("stride", [1, 2, 5])
def test_additive_temporal_edges_equal_the_segment_features(stride):
    """Temporal edges of random consecutive candidate pairs: prefix sums against the feature
    tables' computation, and the distances moved against a direct sum over the sampled steps."""
    session = synthetic_session(n_frames=90, seed=12, object_positions=((2, 0, 1), (3, 0, 1)), segments=((1, 90),))
    frames = frame_quantities(session)
    additive = AdditiveFeatures(frames, stride)
    rng = np.random.default_rng(stride)
    for _ in range(25):
        a, b, c = np.sort(rng.choice(90, 3, replace=False))
        pair = additive_only(features_for_segments(frames, [(a + 1, b + 1), (b + 2, c + 1)], stride))
        first, second = additive.segment([a, b + 1], [b, c]).middles
        to, ts = additive.temporal(first, second)
        for kind, got in (("temporal_object", to), ("temporal_skeleton", ts)):
            assert pair.columns[kind] == additive.columns[kind]
            np.testing.assert_allclose(got[0], pair.array(kind)[0], rtol=1e-9, atol=1e-12)
        sampled = np.unique(np.append(np.arange(first, second + 1, stride), second))
        object_steps = np.linalg.norm(np.diff(frames.centroids[sampled], axis=0), axis=-1).sum(axis=0)
        joint_steps = np.linalg.norm(np.diff(frames.joints_rel_head[sampled], axis=0), axis=-1).sum(axis=0)
        np.testing.assert_allclose(to[0, :, additive.columns["temporal_object"].index("distance_moved")], object_steps)
        assert additive.columns["temporal_skeleton"] == tuple(f"{j}_distance_moved" for j in FEATURE_JOINT_ROLES)
        np.testing.assert_allclose(ts[0], joint_steps)
        dz = frames.centroids[second, :, 2] - frames.centroids[first, :, 2]
        np.testing.assert_allclose(to[0, :, additive.columns["temporal_object"].index("vertical_displacement")], dz)
