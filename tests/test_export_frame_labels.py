"""Labelings spread over frames, and the checks that a labeling fits its session."""

from __future__ import annotations

import numpy as np
from export_data import synthetic_session

from schemas.vocab import AFFORDANCE_INDEX, SUB_ACTIVITY_INDEX
from stages.export.frame_labels import current_label_text, frame_labels, labeling_name, labeling_problem
from stages.export.palette import AFFORDANCE_RGBA, SUB_ACTIVITY_RGBA, UNKNOWN_RGBA, packed_rgba, rgba_lookup
from stages.session import Labeling, SegmentLabel


def labeling(*segments: SegmentLabel, method: str = "full") -> Labeling:
    return Labeling(method, "dp", "", (1,), segments)


def test_frames_outside_every_segment_are_unknown() -> None:
    lab = labeling(SegmentLabel(3, 4, "reaching", ("reachable",)), SegmentLabel(7, 8, "moving", ("movable",)))
    fl = frame_labels(lab, np.arange(1, 11), 1)
    r, mv = SUB_ACTIVITY_INDEX["reaching"], SUB_ACTIVITY_INDEX["moving"]
    assert fl.sub_activity.tolist() == [-1, -1, r, r, -1, -1, mv, mv, -1, -1]
    assert fl.segment.tolist() == [-1, -1, 0, 0, -1, -1, 1, 1, -1, -1]
    assert fl.affordances[6, 0] == AFFORDANCE_INDEX["movable"]
    assert current_label_text([fl], 10)[[0, 2]].tolist() == ["full/dp: -", "full/dp: reaching"]
    assert frame_labels(labeling(), np.arange(1, 4), 1).sub_activity.tolist() == [-1, -1, -1]


def test_labeling_problems_are_named() -> None:
    session = synthetic_session(n=10, k=1)
    ok = labeling(SegmentLabel(1, 10, "reaching", ("reachable",)))
    assert labeling_problem(ok, session) is None
    assert "unknown sub-activity 'running'" in labeling_problem(
        labeling(SegmentLabel(1, 10, "running", ("reachable",))), session
    )
    assert "unknown affordance" in labeling_problem(labeling(SegmentLabel(1, 10, "reaching", ("edible",))), session)
    assert "2 affordances for 1 objects" in labeling_problem(
        labeling(SegmentLabel(1, 10, "reaching", ("reachable",) * 2)), session
    )
    overlap = labeling(SegmentLabel(1, 5, "reaching", ("reachable",)), SegmentLabel(5, 10, "moving", ("movable",)))
    assert "inside the previous segment" in labeling_problem(overlap, session)
    assert labeling_name(session.ground_truth) == "ground_truth" and labeling_name(ok) == "full/dp"


def test_palette_has_one_colour_per_label_and_grey_for_unknown() -> None:
    assert len({tuple(c) for c in AFFORDANCE_RGBA[:-1]}) == len(AFFORDANCE_INDEX)
    assert len({tuple(c) for c in SUB_ACTIVITY_RGBA[:-1]}) == len(SUB_ACTIVITY_INDEX)
    assert rgba_lookup(AFFORDANCE_RGBA, np.array([-1])).tolist() == [list(UNKNOWN_RGBA)]
    assert packed_rgba(np.array([[1, 2, 3, 4]], np.uint8)) == [0x01020304]
