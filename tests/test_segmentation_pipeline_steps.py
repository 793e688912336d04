"""The segment and evaluate_segmentation steps on a tiny simulated workspace, through the CLI:
every test frame predicted once per segmentation, the metrics rows of Table 1 rows 6-9."""

from __future__ import annotations

from pathlib import Path

import pytest
from workspaces import simulated_workspace, sql

SUBJECTS = ("1", "3", "4")
SEGMENTATIONS = {"dp", "dp_moves", "heuristic", "combined"}


@pytest.fixture(scope="module")
def workspace(tmp_path_factory) -> Path:
    ws = tmp_path_factory.mktemp("segmentation") / "ws"
    return simulated_workspace(ws, ",".join(SUBJECTS), "making_cereal", seed=3, until="evaluate_segmentation")


@pytest.mark.slow
def test_segmented_predictions_cover_every_frame_once(workspace: Path, capsys) -> None:
    rows = sql(
        capsys,
        workspace,
        "select session_id, segmentation, start_frame, end_frame from segment_predictions "
        "where target = 'sub_activity' order by 1, 2, 3",
    )
    spans: dict[tuple[str, str], list[tuple[int, int]]] = {}
    for r in rows:
        spans.setdefault((r["session_id"], r["segmentation"]), []).append((r["start_frame"], r["end_frame"]))
    sessions = {s for s, _ in spans}
    assert len(sessions) == len(SUBJECTS) and {g for _, g in spans} == SEGMENTATIONS
    for session in sessions:
        covered = {g: spans[(session, g)] for g in SEGMENTATIONS}
        first_last = {(segs[0][0], segs[-1][1]) for segs in covered.values()}
        assert len(first_last) == 1  # every segmentation covers the same frames
        for segs in covered.values():
            assert all(b >= a for a, b in segs) and all(n[0] == p[1] + 1 for p, n in zip(segs, segs[1:]))


@pytest.mark.slow
def test_metrics_rows_per_fold_and_segmentation(workspace: Path, capsys) -> None:
    rows = sql(
        capsys,
        workspace,
        "select fold, segmentation, target, metric, value from metrics where segmentation <> 'ground_truth'",
    )
    assert {r["fold"] for r in rows} == set(SUBJECTS)
    assert {r["segmentation"] for r in rows} == SEGMENTATIONS
    keys = {(r["target"], r["metric"]) for r in rows}
    assert {
        ("sub_activity", "macro_f1"),
        ("affordance", "macro_f1"),
        ("segmentation", "boundary_f1"),
        ("segmentation", "segments_ratio"),
    } <= keys
    for r in rows:
        if r["metric"] != "segments_ratio":
            assert 0.0 <= r["value"] <= 1.0
        else:
            assert r["value"] > 0
