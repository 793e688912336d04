"""Raw segment features against values known in closed form on tiny synthetic sessions."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from features_synthetic import HAND_VELOCITY, HEAD, synthetic_session

from schemas.feature_tables import FEATURE_COLUMNS, KINDS, NON_ADDITIVE, column_names, feature_columns_of, raw_sizes
from stages.errors import MissingInputError
from stages.features.frame import frame_quantities
from stages.features.segment import (
    FeatureSet,
    SegmentationError,
    SegmentFeatureBuilder,
    additive_only,
    features_for_segments,
    raw_features,
)
from stages.features.stride import SampledSegments

SPEED = float(np.linalg.norm(HAND_VELOCITY))


def column(features: FeatureSet, kind: str, name: str) -> np.ndarray:
    return features.array(kind)[..., features.columns[kind].index(name)]


def test_sampling_keeps_bounds_and_middle():
    seg = SampledSegments.of(np.array([0, 0, 5]), np.array([10, 8, 5]), stride=4)
    frames, offsets = seg.flat()
    assert frames.tolist() == [0, 4, 8, 10, 0, 4, 8, 5]
    assert offsets.tolist() == [0, 4, 7]
    assert seg.n_sampled.tolist() == [4, 3, 1]
    assert seg.middles.tolist() == [4, 4, 5]


@pytest.mark.parametrize("stride", [1, 3])
def test_moving_hand_and_carried_object(stride):
    features = raw_features(synthetic_session(), stride=stride)
    starts, ends = np.array([0, 10, 25]), np.array([9, 24, 39])
    steps = (ends - starts)[:, None]
    np.testing.assert_allclose(features.n_sampled, (ends - starts) // stride + 1 + ((ends - starts) % stride != 0))
    middles = np.where(
        (features.n_sampled - 1) // 2 < (ends - starts) // stride + 1,
        starts + (features.n_sampled - 1) // 2 * stride,
        ends,
    )
    assert (features.middle_frames == middles + 1).all()
    # object 1 rides 0.1 m in front of the right hand
    obj = features.array("object")[:, 0]
    names = features.columns["object"]
    np.testing.assert_allclose(
        obj[:, [names.index(f"displacement_{a}") for a in "xyz"]], steps * HAND_VELOCITY, atol=1e-12
    )
    np.testing.assert_allclose(column(features, "object", "distance_moved")[:, 0], (ends - starts) * SPEED, atol=1e-12)
    np.testing.assert_allclose(
        column(features, "object", "displacement_norm")[:, 0], (ends - starts) * SPEED, atol=1e-12
    )
    hand_start = HEAD + np.array([-0.2, -0.3, -0.6])
    centroid = hand_start + [0.1, 0, 0] + middles[:, None] * HAND_VELOCITY
    np.testing.assert_allclose(obj[:, [names.index(f"centroid_{a}") for a in "xyz"]], centroid, atol=1e-12)
    assert (column(features, "object", "distance_moved")[:, 1] == 0).all()
    # skeleton: only the right hand moves (the active one), relative to the head
    skel = features.array("skeleton")
    s = features.columns["skeleton"]
    np.testing.assert_allclose(
        skel[:, [s.index(f"active_hand_displacement_{a}") for a in "xyz"]], steps * HAND_VELOCITY, atol=1e-12
    )
    np.testing.assert_allclose(skel[:, s.index("active_hand_distance_moved")], (ends - starts) * SPEED, atol=1e-12)
    np.testing.assert_allclose(
        skel[:, [s.index(f"active_hand_rel_head_{a}") for a in "xyz"]],
        [-0.2, -0.3, -0.6] + middles[:, None] * HAND_VELOCITY,
        atol=1e-12,
    )
    np.testing.assert_allclose(
        skel[:, [s.index(f"neck_rel_head_{a}") for a in "xyz"]], np.tile([0, 0, -0.2], (3, 1)), atol=1e-12
    )
    assert (skel[:, s.index("other_hand_distance_moved")] == 0).all()
    np.testing.assert_allclose(skel[:, s.index("torso_lean")], 0.0, atol=1e-9)
    np.testing.assert_allclose(
        skel[:, [s.index(f"other_hand_rel_torso_{a}") for a in "xyz"]], np.tile([-0.1, 0.3, -0.2], (3, 1)), atol=1e-12
    )
    # hand height: linear in t, so its percentiles over the sampled frames are those of the sampled t
    for i, (a, b) in enumerate(zip(starts, ends)):
        sampled = np.unique(np.append(np.arange(a, b + 1, stride), b))
        expected = -0.6 + np.percentile(sampled, [10, 90]) * HAND_VELOCITY[2]
        np.testing.assert_allclose(
            skel[i, [s.index("active_hand_height_rel_head_p10"), s.index("active_hand_height_rel_head_p90")]], expected
        )


def test_pair_and_skeleton_object_edges_at_known_positions():
    positions = ((2.0, 0.5, 0.8), (2.5, -0.5, 0.9), (1.0, 1.0, 1.0))
    session = synthetic_session(object_positions=positions)
    session.object_centroids[:, 0] = positions[0]  # every object still
    features = raw_features(session, stride=2)
    p = np.asarray(positions)
    oo = features.array("object_object")
    for i in range(3):
        for j in range(3):
            if i == j:
                continue
            g = np.append(p[i] - p[j], np.linalg.norm(p[i] - p[j]))
            np.testing.assert_allclose(oo[:, i, j], np.tile(np.tile(g, 5), (3, 1)), atol=1e-12)
    so = features.array("skeleton_object")
    neck = HEAD + [0, 0, -0.2]
    expected = np.linalg.norm(neck - p, axis=1)  # (3 objects,)
    names = features.columns["skeleton_object"]
    for at in ("first", "middle", "last", "min", "max"):
        np.testing.assert_allclose(so[:, :, names.index(f"{at}_neck_distance")], np.tile(expected, (3, 1)), atol=1e-12)


def test_pair_extremes_over_a_moving_object():
    session = synthetic_session(object_positions=((0, 0, 0), (2.0, 0.0, 1.0)))
    features = raw_features(session, [(1, 40)], stride=1)
    x0 = session.object_centroids[:, 0]
    g = x0 - session.object_centroids[:, 1]
    row = features.array("object_object")[0, 0, 1]
    names = features.columns["object_object"]
    np.testing.assert_allclose([row[names.index(f"min_d{a}")] for a in "xyz"], g.min(axis=0))
    np.testing.assert_allclose([row[names.index(f"max_d{a}")] for a in "xyz"], g.max(axis=0))
    np.testing.assert_allclose(row[names.index("max_distance")], np.linalg.norm(g, axis=1).max())
    assert np.isnan(features.array("object_object")[0, 0, 0]).all()


@pytest.mark.parametrize("stride", [1, 3])
def test_temporal_edges_between_middles(stride):
    features = raw_features(synthetic_session(), stride=stride)
    middles = features.middle_frames
    gap = np.diff(middles).astype(float)
    to = features.array("temporal_object")[:, 0]
    names = features.columns["temporal_object"]
    np.testing.assert_allclose(to[:, names.index("vertical_displacement")], gap * HAND_VELOCITY[2])
    np.testing.assert_allclose(to[:, names.index("vertical_displacement_per_frame")], HAND_VELOCITY[2])
    np.testing.assert_allclose(to[:, names.index("distance")], gap * SPEED)
    np.testing.assert_allclose(to[:, names.index("distance_per_frame")], SPEED)
    np.testing.assert_allclose(to[:, names.index("distance_moved")], gap * SPEED)  # a straight path
    assert (features.array("temporal_object")[:, 1, names.index("distance_moved")] == 0).all()
    ts = features.array("temporal_skeleton")
    t = features.columns["temporal_skeleton"]
    np.testing.assert_allclose(ts[:, t.index("active_hand_distance")], gap * SPEED)
    np.testing.assert_allclose(ts[:, t.index("active_hand_distance_per_frame")], SPEED)
    np.testing.assert_allclose(ts[:, t.index("active_hand_distance_moved")], gap * SPEED)
    assert (ts[:, t.index("torso_distance")] == 0).all() and (ts[:, t.index("torso_distance_moved")] == 0).all()


@pytest.mark.parametrize("stride", [1, 5])
def test_temporal_distance_moved_sees_an_excursion_the_displacement_does_not(stride):
    """Between the two middle frames m1 and m2 the second object rises 0.3 m until frame
    position 20 (a sampled frame at both strides) and comes back down by m2: its summed steps are
    0.6 m, its displacement 0."""
    frames = frame_quantities(synthetic_session(segments=((1, 21), (22, 40))))
    m1, m2 = features_for_segments(frames, [(1, 21), (22, 40)], stride).middle_frames - 1
    assert m1 == 10 and m2 > 20
    t = np.arange(frames.n_frames)
    lift = 0.3 * np.clip(np.minimum((t - m1) / (20 - m1), (m2 - t) / (m2 - 20)), 0.0, None)
    centroids = frames.centroids.copy()
    centroids[:, 1, 2] += lift
    edge = features_for_segments(dataclasses.replace(frames, centroids=centroids), [(1, 21), (22, 40)], stride)
    names = edge.columns["temporal_object"]
    row = edge.array("temporal_object")[0, 1]
    assert row[names.index("distance_moved")] == pytest.approx(0.6, abs=1e-12)
    assert row[names.index("vertical_displacement")] == pytest.approx(0.0, abs=1e-12)
    assert row[names.index("distance")] == pytest.approx(0.0, abs=1e-12)


def test_temporal_edges_refuse_a_later_middle_before_the_earlier_one():
    builder = SegmentFeatureBuilder(frame_quantities(synthetic_session()))
    with pytest.raises(ValueError, match="temporal edge 1: its later middle frame 3 precedes the earlier one 9"):
        builder.temporal_skeleton_edges(np.array([2, 9]), np.array([5, 3]))


def test_sizes_schema_metadata_and_round_trip():
    session = synthetic_session(seed=3)
    session.info = dataclasses.replace(session.info, object_ids=(7, 2))  # not ascending
    features = raw_features(session, stride=2)
    assert raw_sizes() == {
        "object": 18,
        "skeleton": 65,
        "object_object": 20,
        "skeleton_object": 30,
        "temporal_object": 5,
        "temporal_skeleton": 18,
    }
    assert raw_sizes(additive_only=True) == {
        "object": 17,
        "skeleton": 55,
        "object_object": 12,
        "skeleton_object": 18,
        "temporal_object": 2,
        "temporal_skeleton": 6,
    }
    tables = features.tables()
    for kind in KINDS:
        schema = tables[kind].schema
        assert schema.metadata[b"atcrf.raw_size"] == str(len(FEATURE_COLUMNS[kind])).encode()
        assert schema.metadata[b"atcrf.binned_size"] == str(10 * len(FEATURE_COLUMNS[kind])).encode()
        assert schema.metadata[b"atcrf.stride"] == b"2"
        for spec in FEATURE_COLUMNS[kind]:
            assert schema.field(spec.name).metadata[b"atcrf.feature_class"] == spec.feature_class.encode()
    assert tables["object_object"].num_rows == 3 * 2 * 1

    shuffled = {kind: t.take(np.random.default_rng(0).permutation(t.num_rows)) for kind, t in tables.items()}
    back = FeatureSet.from_tables(shuffled, features.object_ids, features.object_types)
    for kind in KINDS:
        np.testing.assert_array_equal(back.array(kind), features.array(kind))
    assert back.object_ids == features.object_ids and back.stride == 2
    np.testing.assert_array_equal(back.middle_frames, features.middle_frames)
    np.testing.assert_array_equal(back.centroid_imputed_fraction, features.centroid_imputed_fraction)


@pytest.mark.parametrize("segments", [((1, 40),), ((1, 20), (21, 40))])
def test_round_trip_with_one_object_or_one_segment(segments):
    features = raw_features(synthetic_session(object_positions=((2.0, 0.0, 1.0),), segments=segments))
    back = FeatureSet.from_tables(features.tables(), features.object_ids, features.object_types)
    for kind in KINDS:
        np.testing.assert_array_equal(back.array(kind), features.array(kind))


def test_additive_only_drops_exactly_the_non_additive_columns():
    reduced = additive_only(raw_features(synthetic_session(seed=1)))
    for kind in KINDS:
        assert reduced.columns[kind] == column_names(kind, additive_only=True)
        assert reduced.array(kind).shape[-1] == len(reduced.columns[kind])
        classes = {c.name: c.feature_class for c in FEATURE_COLUMNS[kind]}
        assert NON_ADDITIVE not in {classes[n] for n in reduced.columns[kind]}
    schema = additive_only(raw_features(synthetic_session())).tables()["skeleton"].schema
    assert feature_columns_of(schema) == column_names("skeleton", additive_only=True)


def test_deterministic_tables():
    a = raw_features(synthetic_session(seed=7)).tables()
    b = raw_features(synthetic_session(seed=7)).tables()
    assert all(a[k].equals(b[k]) for k in KINDS)


def test_missing_centroids():
    session = synthetic_session()
    session.object_centroids[:] = np.nan
    with pytest.raises(MissingInputError, match="depth images"):
        raw_features(session)
    session = synthetic_session()
    session.object_centroids[:, 1, 0] = np.arange(40.0)
    session.object_centroids[5:12, 1] = np.nan  # a gap across segments 0 and 1
    session.object_centroids[:2, 1] = np.nan  # a leading gap
    frames = frame_quantities(session)
    np.testing.assert_array_equal(frames.centroids[:, 1, 0], [2, 2, 2, 3, 4, 4, 4, 4, 4, 4, 4, 4] + list(range(12, 40)))
    features = raw_features(session, stride=1)
    np.testing.assert_allclose(features.centroid_imputed_fraction[:, 1], [7 / 10, 2 / 15, 0])
    assert column(features, "object", "displacement_x")[0, 1] == 4 - 2


def test_bad_segmentations():
    session = synthetic_session()
    with pytest.raises(SegmentationError, match="segment 1"):
        raw_features(session, [(1, 10), (10, 20)])
    with pytest.raises(SegmentationError, match="1..40"):
        raw_features(session, [(1, 10), (11, 41)])
    with pytest.raises(SegmentationError):
        raw_features(session, [(5, 4)])


def test_a_shared_builder_gives_the_same_features_and_must_be_of_the_same_frames_and_stride():
    frames = frame_quantities(synthetic_session(segments=((1, 21), (22, 40))))
    segments = [(1, 21), (22, 40)]
    shared = features_for_segments(frames, segments, 2, SegmentFeatureBuilder(frames, 2))
    alone = features_for_segments(frames, segments, 2)
    for kind in KINDS:
        assert np.array_equal(shared.array(kind), alone.array(kind), equal_nan=True)
    with pytest.raises(ValueError, match="other frames or stride"):
        features_for_segments(frames, segments, 2, SegmentFeatureBuilder(frames, 3))
    with pytest.raises(ValueError, match="other frames or stride"):
        features_for_segments(frames, segments, 2, SegmentFeatureBuilder(dataclasses.replace(frames), 2))
