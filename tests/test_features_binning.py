"""Thermometer binning: thresholds on known data, fold isolation, serialisation, graph arrays."""

from __future__ import annotations

import dataclasses

import numpy as np
import pyarrow as pa
from features_synthetic import synthetic_session

from schemas.feature_tables import KINDS
from stages.crf.energy import Weights
from stages.crf.inference import predict
from stages.features.binning import (
    BinThresholds,
    apply_bins,
    fit_bins,
    fit_fold_bins,
    quantile_thresholds,
    to_graph_arrays,
)
from stages.features.segment import RawBlocks, additive_only, raw_features


def test_thresholds_on_known_data():
    values = np.stack(
        [
            np.arange(1.0, 101.0),  # 1..100
            np.repeat([0.0, 1.0], 50),  # ties
            np.full(100, 7.0),  # constant
        ],
        axis=1,
    )
    theta, counts = quantile_thresholds(values)
    np.testing.assert_array_equal(theta[0], np.arange(10.0, 101.0, 10.0))
    np.testing.assert_array_equal(theta[1], [0.0] * 5 + [1.0] * 5)
    np.testing.assert_array_equal(theta[2], [7.0] * 10)
    assert counts.tolist() == [100, 100, 100]


def test_fewer_than_ten_values_nan_and_empty():
    theta, counts = quantile_thresholds(np.array([[3.0, np.nan], [1.0, np.nan], [2.0, np.nan], [np.nan, np.nan]]))
    np.testing.assert_array_equal(theta[0], [1, 1, 1, 2, 2, 2, 3, 3, 3, 3])
    assert np.isnan(theta[1]).all() and counts.tolist() == [3, 0]
    empty, _ = quantile_thresholds(np.zeros((0, 2)))
    assert empty.shape == (2, 10) and np.isnan(empty).all()


def test_bits_are_a_thermometer_code():
    fitted = fit_bins([raw_features(synthetic_session(seed=1))])
    kind = fitted.kinds["skeleton"]
    name = "active_hand_distance_moved"
    theta = kind.thresholds[kind.columns.index(name)]
    x = np.array([[theta[0] - 1], [theta[4]], [theta[9] + 1], [np.nan]])
    bits = fitted.binarize("skeleton", [name], x)
    assert bits.dtype == np.uint8 and bits.shape == (4, 10)
    assert bits[0].tolist() == [1] * 10
    assert bits[1].tolist() == [int(theta[4] <= t) for t in theta]
    assert bits[2].tolist() == [0] * 10 and bits[3].tolist() == [0] * 10
    # a constant feature (without noise the neck is always 0.2 m below the head) -> constant bits
    still = raw_features(synthetic_session())
    bits = apply_bins(still, fit_bins([still])).arrays["skeleton"]
    i = still.columns["skeleton"].index("neck_rel_head_z")
    assert (bits[:, 10 * i : 10 * i + 10] == 1).all()


def test_pooling_counts():
    sets = [raw_features(synthetic_session(seed=s, session_id=f"s{s}")) for s in range(3)]
    fitted = fit_bins(sets)
    s, k = 3 * 3, 2
    assert (fitted.kinds["object"].counts == s * k).all()
    assert (fitted.kinds["object_object"].counts == s * k * (k - 1)).all()
    assert (fitted.kinds["temporal_object"].counts == (3 * 2) * k).all()
    assert (fitted.kinds["skeleton"].counts == s).all()


def corrupted(features, rng):
    arrays = {
        f.name: rng.normal(1e3, 1e3, getattr(features.arrays, f.name).shape) for f in dataclasses.fields(RawBlocks)
    }
    return dataclasses.replace(features, arrays=RawBlocks(**arrays))


def test_thresholds_never_depend_on_the_held_out_subject():
    sets = [
        raw_features(synthetic_session(seed=10 * int(subject) + v, session_id=f"{subject}-{v}", subject=subject))
        for subject in "1345"
        for v in range(2)
    ]
    fitted = fit_fold_bins(sets, "3")
    rng = np.random.default_rng(0)
    swapped = [corrupted(f, rng) if f.subject == "3" else f for f in sets]
    assert fit_fold_bins(swapped, "3").to_json() == fitted.to_json()
    assert fit_fold_bins(swapped, "4").to_json() != fit_fold_bins(sets, "4").to_json()
    # the same from the Arrow tables (what the fit step reads back from Parquet)
    assert fit_fold_bins([f.tables() for f in swapped], "3").to_json() == fitted.to_json()


def test_serialisation_round_trips_deterministically():
    sets = [raw_features(synthetic_session(seed=s, session_id=f"s{s}")) for s in range(2)]
    fitted = fit_bins(sets)
    text = fitted.to_json()
    assert text == fit_bins(sets).to_json()
    assert BinThresholds.from_json(text).to_json() == text
    table = fitted.to_arrow()
    assert isinstance(table, pa.Table) and table.num_rows == sum(len(t.columns) for t in fitted.kinds.values())
    assert BinThresholds.from_arrow(table).to_json() == text
    # a column with no finite value survives both forms as NaN
    kinds = dict(fitted.kinds)
    kinds["object"] = dataclasses.replace(kinds["object"], thresholds=np.full_like(kinds["object"].thresholds, np.nan))
    empty = BinThresholds(kinds)
    assert BinThresholds.from_json(empty.to_json()).to_json() == empty.to_json()
    assert BinThresholds.from_arrow(empty.to_arrow()).to_json() == empty.to_json()


def test_graph_arrays_full_and_additive():
    train = [raw_features(synthetic_session(seed=s, session_id=f"s{s}")) for s in range(2)]
    fitted = fit_bins(train)
    test = raw_features(synthetic_session(seed=9, object_positions=((2, 0, 1), (2, 1, 1), (3, 0, 1))))
    graph = to_graph_arrays(apply_bins(test, fitted))
    assert (graph.sizes.object, graph.sizes.skeleton, graph.sizes.object_object) == (180, 650, 200)
    assert (graph.sizes.skeleton_object, graph.sizes.temporal_object, graph.sizes.temporal_skeleton) == (300, 50, 180)
    assert graph.phi_oo.shape == (3, 3, 3, 200) and graph.phi_to.shape == (2, 3, 50)
    assert (graph.phi_oo[:, np.arange(3), np.arange(3)] == 0).all()
    assert set(np.unique(graph.phi_s)) <= {0.0, 1.0}
    small = to_graph_arrays(apply_bins(additive_only(test), fitted))
    assert small.sizes.skeleton == 550 and small.sizes.temporal_skeleton == 60
    # feature-major: bits 10 i .. 10 i + 9 belong to raw column i
    raw = test.array("skeleton")
    i = test.columns["skeleton"].index("active_hand_distance_moved")
    theta = fitted.kinds["skeleton"].thresholds[i]
    np.testing.assert_array_equal(graph.phi_s[:, 10 * i : 10 * i + 10], (raw[:, i, None] <= theta).astype(float))
    assert list(fitted.kinds) == list(KINDS)


def test_the_crf_runs_on_both_variants():
    features = raw_features(synthetic_session(seed=2))
    fitted = fit_bins([features])
    for variant in (features, additive_only(features)):
        graph = to_graph_arrays(apply_bins(variant, fitted))
        weights = Weights.from_flat(np.random.default_rng(0).normal(size=Weights.dimension(graph.sizes)), graph.sizes)
        result = predict(graph, weights)
        assert result.labels.sub_activity.shape == (3,) and result.labels.affordance.shape == (3, 2)
