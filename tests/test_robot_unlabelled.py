"""An unlabelled robot log (no ground-truth segments) in the detection steps: features writes
an explicit unlabelled output instead of failing its fold, fit never trains on it, label skips it."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import pyarrow.parquet as pq
import pytest
from robot_sessions import session_at

from pipeline.engine.step import Fold, StepContext
from pipeline.steps import features, fit, label
from schemas.files import FEATURE_FILES, SEGMENTS_FILE, SESSION_FILE, SESSION_MCAP
from stages.detection.store import is_labelled, load_session_features
from stages.errors import MissingInputError
from stages.session import Session
from stages.session_mcap import write_session_mcap


def run_features(tmp_path: Path, session: Session) -> Path:
    source, out = tmp_path / session.info.session_id / "convert", tmp_path / session.info.session_id / "features"
    source.mkdir(parents=True)
    out.mkdir()
    write_session_mcap(source / SESSION_MCAP, session)
    ctx = StepContext("features", session.info.session_id, dict(features.STEP.params), {"session": source}, out)
    facts = features.STEP.func(ctx)
    assert all((out / name).exists() for name in features.STEP.outputs)  # what the runner checks
    assert facts["labelled"] == is_labelled(out)
    return out


def robot_session(session_id: str, labelled: bool) -> Session:
    session = session_at(14.0)
    return dataclasses.replace(
        session,
        info=dataclasses.replace(session.info, session_id=session_id),
        ground_truth=session.ground_truth if labelled else None,
    )


@pytest.fixture(scope="module")
def folders(tmp_path_factory) -> dict[str, Path]:
    tmp = tmp_path_factory.mktemp("unlabelled")
    return {
        sid: run_features(tmp, robot_session(sid, sid.startswith("labelled")))
        for sid in ("labelled_a", "labelled_b", "unlabelled")
    }


def test_features_of_an_unlabelled_session_are_an_explicit_empty_output(folders: dict[str, Path]) -> None:
    out = folders["unlabelled"]
    meta = json.loads((out / SESSION_FILE).read_text())
    assert meta["labelled"] is False and meta["session_id"] == "unlabelled" and meta["object_ids"] == [1]
    for name in (*FEATURE_FILES, SEGMENTS_FILE):
        table = pq.read_table(out / name)
        assert table.num_rows == 0
        assert table.schema.names == pq.read_table(folders["labelled_a"] / name).schema.names
    assert is_labelled(folders["labelled_a"]) and pq.read_table(folders["labelled_a"] / SEGMENTS_FILE).num_rows == 4
    with pytest.raises(MissingInputError, match="unlabelled.*no ground-truth segments"):
        load_session_features(out)


def test_fit_leaves_out_and_label_skips_unlabelled_sessions(folders: dict[str, Path], tmp_path: Path) -> None:
    params = {**fit.STEP.params, "max_iterations": 10}
    model_dir = tmp_path / "fit"
    model_dir.mkdir()
    train = {sid: folders[sid] for sid in ("labelled_a", "unlabelled")}
    sessions = {sid: folder.parent / "convert" for sid, folder in train.items()}
    inputs = {"train": train, "train_sessions": sessions}
    facts = fit.STEP.func(StepContext("fit", "fold-robot", params, inputs, model_dir))
    assert facts["training_sessions"] == 1

    fold = Fold("fold-robot", "robot", ("labelled_a",), ("labelled_b", "unlabelled"))
    label_dir = tmp_path / "label"
    label_dir.mkdir()
    test = {sid: folders[sid] for sid in fold.test}
    facts = label.STEP.func(
        StepContext(
            "label", fold.name, dict(label.STEP.params), {"model": model_dir, "test": test}, label_dir, fold=fold
        )
    )
    assert facts == {"test_sessions": 2, "labelled_test_sessions": 1}
    predictions = pq.read_table(label_dir / label.PREDICTIONS_FILE)
    assert predictions.num_rows > 0 and set(predictions["session_id"].to_pylist()) == {"labelled_b"}


def test_fit_refuses_a_fold_without_labelled_training_sessions(folders: dict[str, Path], tmp_path: Path) -> None:
    with pytest.raises(MissingInputError, match="no labelled training session"):
        fit.STEP.func(
            StepContext(
                "fit", "fold-x", dict(fit.STEP.params), {"train": {"unlabelled": folders["unlabelled"]}}, tmp_path
            )
        )
