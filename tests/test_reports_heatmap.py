"""Fig. 10: the heatmap of a carried object at the first frame of its 'moving' or 'placing'
segment, seen from the past only, with trajectories from the object to each sampled target."""

from __future__ import annotations

import numpy as np
from PIL import Image

from reports.heatmap_figure import CARRYING, N_TARGETS, heatmap_example, write_heatmap_figure
from stages.anticipation.observe import truncate_session
from tests.anticipation_data import TEST, fold_motion, simulated_session


def test_the_heatmap_of_the_first_carrying_segment_from_the_past_only(tmp_path) -> None:
    session = simulated_session(*TEST[0])
    example = heatmap_example(session, fold_motion())
    assert example is not None and example.sub_activity in CARRYING
    first = int(np.searchsorted(session.frames, example.frame))
    assert abs(example.weights.sum() - 1) < 1e-12 and example.targets.shape == (N_TARGETS, 3)
    for curve, target in zip(example.curves, example.targets):
        assert np.allclose(curve[0], example.true_path[0]) and np.allclose(curve[-1], target)
    # what comes after the observed frame does not change the heatmap or the draws
    later = truncate_session(session, first + 1 + len(example.true_path) // 2)
    again = heatmap_example(later, fold_motion())
    assert again is not None and np.array_equal(again.weights, example.weights)
    assert np.array_equal(again.targets, example.targets)
    path = write_heatmap_figure(example, tmp_path, note="simulated data")
    assert Image.open(path).info["Title"].startswith("Fig. 10: placeable heatmap and sampled trajectories\n")


def test_a_session_without_ground_truth_has_no_example() -> None:
    from dataclasses import replace

    assert heatmap_example(replace(simulated_session(*TEST[0]), ground_truth=None), fold_motion()) is None
