"""Detection steps on the engine (features -> fit per fold -> label -> evaluate), through the CLI,
on a tiny simulated corpus with depth (one short video per subject, a few cutting-plane
iterations, run until evaluate): fold isolation, the tables the catalog must answer. Accuracy is
not asserted here, so the model need not be good."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from workspaces import simulated_workspace, sql

SUBJECTS = ("1", "3", "4")


@pytest.fixture(scope="module")
def workspace(tmp_path_factory) -> Path:
    ws = tmp_path_factory.mktemp("detection") / "ws"
    return simulated_workspace(ws, ",".join(SUBJECTS), "arranging_objects", seed=2, max_iterations=5, until="evaluate")


def test_each_fold_trains_without_its_test_subject(workspace: Path, capsys) -> None:
    sessions = {}  # session id -> subject, as convert read it (frames, which fills the sessions table, did not run)
    for manifest_json in workspace.glob(".atcrf/cache/convert/*/manifest.json"):
        manifest = json.loads(manifest_json.read_text())
        sessions[manifest["ingredients"]["target"]] = manifest["facts"]["subject"]
    assert len(sessions) == len(SUBJECTS)
    for model_json in sorted(workspace.glob(".atcrf/cache/fit/*/model.json")):
        manifest = json.loads((model_json.parent / "manifest.json").read_text())
        held_out = manifest["ingredients"]["target"].removeprefix("fold-")
        trained_on = json.loads(model_json.read_text())["training_sessions"]
        assert trained_on and all(sessions[s] != held_out for s in trained_on)
        assert len(trained_on) == sum(1 for s in sessions.values() if s != held_out)


def test_every_test_segment_is_predicted_once_per_method(workspace: Path, capsys) -> None:
    rows = sql(
        capsys,
        workspace,
        "select method, count(*) as n from predictions where target = 'sub_activity' group by 1 order by 1",
    )
    counts = {r["method"]: r["n"] for r in rows}
    assert set(counts) == {"chance", "max_class", "full", "additive"}
    assert len(set(counts.values())) == 1
    folds = sql(capsys, workspace, "select distinct fold from predictions order by 1")
    assert [r["fold"] for r in folds] == list(SUBJECTS)


def test_metrics_and_summary_views(workspace: Path, capsys) -> None:
    per_subject = sql(
        capsys,
        workspace,
        "select subject, value from metrics where method = 'full' and task = 'detection' "
        "and target = 'sub_activity' and metric = 'micro_pr' and segmentation = 'ground_truth' order by subject",
    )
    assert [r["subject"] for r in per_subject] == [f"Subject{s}" for s in SUBJECTS]
    assert all(0.0 <= r["value"] <= 1.0 for r in per_subject)
    summary = sql(
        capsys,
        workspace,
        "select * from metrics_summary where method = 'full' and target = 'affordance' and metric = 'macro_f1' "
        "and segmentation = 'ground_truth'",
    )
    assert len(summary) == 1 and summary[0]["folds"] == len(SUBJECTS) and summary[0]["stderr"] >= 0
    run_ids = sql(capsys, workspace, "select distinct run_id from metrics")
    assert run_ids == [{"run_id": 1}]


def test_inner_cv_holds_out_only_training_subjects_and_sql_shows_the_chosen_C(workspace: Path, capsys) -> None:
    subjects = {f"Subject{s}" for s in SUBJECTS}
    chosen = sql(capsys, workspace, "select fold, C, loss, inner_folds from chosen_hyperparameters order by fold")
    assert [r["fold"] for r in chosen] == [f"fold-Subject{s}" for s in SUBJECTS]
    for row in chosen:
        test_subject = row["fold"].removeprefix("fold-")
        held_out = sql(
            capsys,
            workspace,
            f"select distinct held_out_subject as s from hyperparameters where fold = '{row['fold']}' "
            "and held_out_subject is not null",
        )
        # every training subject is an inner fold once, the outer test subject never
        assert {r["s"] for r in held_out} == subjects - {test_subject}
        assert row["inner_folds"] == len(subjects) - 1
        criteria = sql(
            capsys,
            workspace,
            f"select C, loss, avg(criterion) as c from hyperparameters where fold = '{row['fold']}' "
            "and held_out_subject is not null group by all",
        )
        assert len(criteria) == 4  # the default grid: 2 C x 2 losses
        by_point = {(r["C"], r["loss"]): r["c"] for r in criteria}
        assert by_point[(row["C"], row["loss"])] == max(by_point.values())


def test_a_test_sessions_features_are_no_ingredient_of_its_folds_fit(workspace: Path) -> None:
    """The fit's cache key is built from its ingredients: a test session's features are not among
    them, so changing them reruns nothing and leaves the chosen C and the weights as they are."""
    subject_of = {}
    for manifest_json in workspace.glob(".atcrf/cache/features/*/manifest.json"):
        manifest = json.loads(manifest_json.read_text())
        session = json.loads((manifest_json.parent / "session.json").read_text())
        subject_of[manifest["ingredients"]["target"]] = session["subject"]
    for manifest_json in workspace.glob(".atcrf/cache/fit/*/manifest.json"):
        manifest = json.loads(manifest_json.read_text())
        test_subject = manifest["ingredients"]["target"].removeprefix("fold-")
        inputs = manifest["ingredients"]["inputs"]["train"]
        assert inputs and all(subject_of[s] != test_subject for s in inputs)
        assert any(s == test_subject for s in subject_of.values())
