"""Every feature column's additive mark against FEATURES_SPEC 3.7's list, written out here by hand.

The spec's additive features are the integral sums: object #14-17 (displacement per axis, summed
steps), skeleton #24-51 (per joint: displacement per axis, summed steps) and, in the additive
variant of the temporal edges, the summed vertical steps and summed steps between the two middle
frames (object) and each joint's summed steps (skeleton). Our columns keep totals where the
original divided by the frame count (a ratio of two sums is not a sum, so the per-frame columns
are non-additive), and the spec's squared steps are plain step lengths here (stages.features.segment).
"""

from __future__ import annotations

import pytest

from schemas.feature_tables import (
    ADDITIVE,
    FEATURE_COLUMNS,
    FEATURE_JOINT_ROLES,
    HAND_ROLES,
    KINDS,
    NON_ADDITIVE,
    SINGLE_FRAME,
    column_names,
)

JOINTS = list(FEATURE_JOINT_ROLES)
XYZ = "xyz"

SPEC_ADDITIVE = {
    "object": {"displacement_x", "displacement_y", "displacement_z", "distance_moved"},  # spec object #14-17
    "skeleton": {f"{j}_displacement_{a}" for j in JOINTS for a in XYZ}  # spec skeleton #24-51
    | {f"{j}_distance_moved" for j in JOINTS},
    "object_object": set(),
    "skeleton_object": set(),
    "temporal_object": {"vertical_displacement", "distance_moved"},  # sum of dz steps, sum of steps
    "temporal_skeleton": {f"{j}_distance_moved" for j in JOINTS},  # sum of steps per joint
}

SPEC_NON_ADDITIVE = {
    "object": {"displacement_norm"},  # spec object #18
    "skeleton": {f"{j}_displacement_norm" for j in JOINTS}  # spec skeleton #52-58
    | {f"{h}_height_rel_head_p{p}" for h in HAND_ROLES for p in (10, 90)},  # percentiles
    "object_object": {f"{ex}_{v}" for ex in ("min", "max") for v in ("dx", "dy", "dz", "distance")},
    "skeleton_object": {f"{ex}_{j}_distance" for ex in ("min", "max") for j in JOINTS},
    # the norm forms of the temporal edges, and every value divided by the elapsed frames
    "temporal_object": {"vertical_displacement_per_frame", "distance", "distance_per_frame"},
    "temporal_skeleton": {f"{j}_distance" for j in JOINTS} | {f"{j}_distance_per_frame" for j in JOINTS},
}


def marked(kind: str, feature_class: str) -> set[str]:
    return {c.name for c in FEATURE_COLUMNS[kind] if c.feature_class == feature_class}


@pytest.mark.parametrize("kind", KINDS)
def test_additive_marks_are_the_spec_list(kind):
    assert marked(kind, ADDITIVE) == SPEC_ADDITIVE[kind]
    assert marked(kind, NON_ADDITIVE) == SPEC_NON_ADDITIVE[kind]


@pytest.mark.parametrize("kind", KINDS)
def test_every_other_column_is_a_value_at_the_first_middle_or_last_frame(kind):
    single = marked(kind, SINGLE_FRAME)
    assert single == {c.name for c in FEATURE_COLUMNS[kind]} - SPEC_ADDITIVE[kind] - SPEC_NON_ADDITIVE[kind]
    if kind in ("object_object", "skeleton_object"):
        assert all(name.split("_")[0] in ("first", "middle", "last") for name in single)


def test_the_additive_model_keeps_every_spec_additive_feature():
    for kind in KINDS:
        kept = set(column_names(kind, additive_only=True))
        assert SPEC_ADDITIVE[kind] <= kept and not (SPEC_NON_ADDITIVE[kind] & kept)
    assert len(column_names("temporal_skeleton", additive_only=True)) == len(FEATURE_JOINT_ROLES)
