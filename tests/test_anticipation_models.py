"""The anticipation model: known values of the transition and duration tables on tiny hand-made
label sequences, hand contact, training sessions only, byte-deterministic save and load."""

from __future__ import annotations

from dataclasses import fields
from pathlib import Path

import numpy as np
import pytest

from schemas.vocab import AFFORDANCE_INDEX, OBJECT_TYPES, SUB_ACTIVITY_INDEX, TYPE_AFFORDANCES
from stages.anticipation.models import (
    ANTICIPATION_MODEL_FILES,
    NULL,
    TYPE_INDEX,
    AnticipationModel,
    affordance_tables,
    duration_table,
    fit_anticipation_model,
    hand_contact,
    remaining_distribution,
    sub_activity_tables,
)
from stages.features.segment import raw_features
from tests.anticipation_data import fold_models, session_features, simulated_session, training_features
from tests.features_synthetic import synthetic_session


def test_first_order_table_known_values() -> None:
    # one sequence 0 1 0 1, never in contact: 0 -> 1 twice, 1 -> 0 once; smoothing 1 (b = 10)
    first, second = sub_activity_tables([np.array([0, 1, 0, 1])], [np.zeros(4, bool)], smoothing=1.0)
    by_last = np.full(10, 1 / 12)
    by_last[1] = 3 / 12  # (2 + 1) / (2 + 10)
    expected = (np.eye(10)[1] * 2 + 10 * by_last) / 12  # smoothed towards by_last
    expected[NULL] = 0.0
    assert first[0, 0] == pytest.approx(expected / expected.sum())
    assert first[0, 0, 1] == pytest.approx(0.375 / (1 - 10 / 144))
    # the contact context never seen: the first-order row without contact's base, null removed
    base = by_last.copy()
    base[NULL] = 0
    assert first[1, 0] == pytest.approx(base / base.sum())
    # second order 0 1 -> 0 once, smoothed towards the first-order row of 1 (1 -> 0 once) before
    # null is removed: (e0 + 10 ((e0 + 10 (e0 + 1) / 11) / 11)) / 11
    raw_first = (np.eye(10)[0] + 10 * (np.eye(10)[0] + 1) / 11) / 11
    expected_second = (np.eye(10)[0] + 10 * raw_first) / 11
    expected_second[NULL] = 0.0
    assert second[0, 0, 1] == pytest.approx(expected_second / expected_second.sum())
    assert (first[..., NULL] == 0).all() and (second[..., NULL] == 0).all()
    assert np.allclose(first.sum(axis=-1), 1) and np.allclose(second.sum(axis=-1), 1)


def test_affordance_table_known_values() -> None:
    cup, reachable, movable = TYPE_INDEX["cup"], AFFORDANCE_INDEX["reachable"], AFFORDANCE_INDEX["movable"]
    moving = SUB_ACTIVITY_INDEX["moving"]
    typed, free = affordance_tables(np.array([[cup, 1, reachable, moving, movable]]), smoothing=1.0)
    # b = 5 (the cup's five affordances): (1 + 5 * 0.2) / 6, then (1 + 5 * 1/3) / 6, then (1 + 5 * 4/9) / 6
    assert typed[cup, 1, reachable, moving, movable] == pytest.approx((1 + 5 * (1 + 5 / 3) / 6) / 6)
    allowed = np.zeros(12, bool)
    allowed[[AFFORDANCE_INDEX[a] for a in TYPE_AFFORDANCES["cup"]]] = True
    assert (typed[cup][..., ~allowed] == 0).all()
    assert typed[TYPE_INDEX["book"], 0, 0, 0] == pytest.approx(
        np.isin(np.arange(12), [AFFORDANCE_INDEX[a] for a in TYPE_AFFORDANCES["book"]]) / 4
    )
    assert np.allclose(typed.sum(axis=-1), 1) and np.allclose(free.sum(axis=-1), 1)
    assert free[1, reachable, moving, movable] > free[1, reachable, moving, reachable] > 0


def test_duration_model_known_values_and_survival() -> None:
    duration = duration_table(np.array([2, 2, 4]), np.array([0, 0, 0]), smoothing=0.5, max_length=4)
    # pooled: (counts + 2 * 1/4) / 5 = .1 .5 .1 .3; sub-activity 0: (counts + 2 * pooled) / 5
    assert duration[0] == pytest.approx([0, 0.04, 0.6, 0.04, 0.32])
    assert duration[1] == pytest.approx([0, 0.1, 0.5, 0.1, 0.3])
    assert remaining_distribution(duration[0], 2) == pytest.approx(np.array([0.6, 0.04, 0.32]) / 0.96)
    assert remaining_distribution(duration[0], 4) == pytest.approx([1.0])
    assert remaining_distribution(duration[0], 9) == pytest.approx([1.0])


def test_hand_contact_is_the_hands_distance_at_the_segment_end() -> None:
    # object 0 rides 0.1 m in front of the right hand, object 1 stays 0.5 m or more away
    features = raw_features(synthetic_session(), stride=2)
    assert hand_contact(features, 0.15).tolist() == [[True, False]] * 3
    assert not hand_contact(features, 0.05).any()


def arrays_equal(a: AnticipationModel, b: AnticipationModel) -> bool:
    return all(
        np.array_equal(getattr(a, f.name), getattr(b, f.name))
        if isinstance(getattr(a, f.name), np.ndarray)
        else getattr(a, f.name) == getattr(b, f.name)
        for f in fields(a)
    )


def test_fitting_sees_the_training_sessions_only() -> None:
    detection, model = fold_models()
    train = list(training_features())
    again = fit_anticipation_model(train, detection.thresholds)
    assert arrays_equal(model, again)
    extra = session_features(simulated_session(5, "taking_food"))
    widened = fit_anticipation_model([*train, extra], detection.thresholds)
    assert not np.array_equal(widened.sub_first, model.sub_first)
    assert widened.training_sessions == (*model.training_sessions, extra.features.session_id)
    assert len(widened.exemplar_start) == len(model.exemplar_start) + extra.features.n_segments
    assert (model.frame_sub != NULL).all() and model.frame_sub.shape[0] == model.frame_aff.shape[0]
    assert model.frame_aff.shape[1] == len(OBJECT_TYPES)


def test_save_load_round_trip_is_byte_deterministic(tmp_path: Path) -> None:
    _, model = fold_models()
    model.save(tmp_path / "a")
    model.save(tmp_path / "b")
    assert sorted(p.name for p in (tmp_path / "a").iterdir()) == sorted(ANTICIPATION_MODEL_FILES)
    for name in ANTICIPATION_MODEL_FILES:
        assert (tmp_path / "a" / name).read_bytes() == (tmp_path / "b" / name).read_bytes()
    assert arrays_equal(AnticipationModel.load(tmp_path / "a"), model)
    with pytest.raises(FileNotFoundError, match="fit step"):
        AnticipationModel.load(tmp_path)
