"""Detection steps on the engine (features -> fit per fold -> label -> evaluate), through the CLI,
on a tiny simulated corpus with depth (one short video per subject, run until evaluate): fold
isolation, a structural SVM that converges (at a loose tolerance), and metrics equal to a count
over the predictions table. Accuracy is not asserted: two training videos make no good model."""

from __future__ import annotations

import json
import math
import statistics
from collections import defaultdict
from pathlib import Path

import pytest
from workspaces import simulated_workspace, sql

SUBJECTS = ("1", "3", "4")
MAX_ITERATIONS = 100


@pytest.fixture(scope="module")
def workspace(tmp_path_factory) -> Path:
    ws = tmp_path_factory.mktemp("detection") / "ws"
    return simulated_workspace(
        ws,
        ",".join(SUBJECTS),
        "arranging_objects",
        seed=2,
        max_iterations=MAX_ITERATIONS,
        until="evaluate",
        epsilon=1.0,
    )


def test_every_fold_fit_converges_before_its_iteration_cap(workspace: Path) -> None:
    facts = [json.loads(m.read_text())["facts"] for m in sorted(workspace.glob(".atcrf/cache/fit/*/manifest.json"))]
    assert len(facts) == len(SUBJECTS)
    for f in facts:
        assert f["full_converged"] is True and f["additive_converged"] is True
        assert 1 < f["full_iterations"] < MAX_ITERATIONS and 1 < f["additive_iterations"] < MAX_ITERATIONS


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


def counted_scores(pairs: list[tuple[str, str]]) -> dict[str, float]:
    """Micro P/R and macro F1 of (truth, predicted) pairs by counting, with
    stages.evaluation.metrics' conventions (macro over the classes in the truth or the prediction)."""
    f1 = []
    for c in {t for t, _ in pairs} | {p for _, p in pairs}:
        hits = sum(t == p == c for t, p in pairs)
        predicted, true = sum(p == c for _, p in pairs), sum(t == c for t, _ in pairs)
        precision, recall = hits / predicted if predicted else 0.0, hits / true if true else 0.0
        f1.append(2 * precision * recall / (precision + recall) if precision + recall else 0.0)
    return {"micro_pr": sum(t == p for t, p in pairs) / len(pairs), "macro_f1": sum(f1) / len(f1)}


def test_metrics_equal_a_count_over_the_predictions(workspace: Path, capsys) -> None:
    rows = sql(
        capsys,
        workspace,
        "select fold, method, target, truth, predicted from predictions where segmentation = 'ground_truth' "
        "and truth is not null and target in ('sub_activity', 'affordance')",
    )
    pairs: dict[tuple[str, str, str], list[tuple[str, str]]] = defaultdict(list)
    for r in rows:
        pairs[(r["fold"], r["method"], r["target"])].append((r["truth"], r["predicted"]))
    metrics = sql(
        capsys,
        workspace,
        "select fold, method, target, metric, value from metrics where task = 'detection' and segmentation = "
        "'ground_truth' and target in ('sub_activity', 'affordance') and metric in ('micro_pr', 'macro_f1')",
    )
    assert len(metrics) == 2 * len(pairs) == 2 * len(SUBJECTS) * 4 * 2  # folds x methods x targets
    for m in metrics:
        assert m["value"] == pytest.approx(counted_scores(pairs[(m["fold"], m["method"], m["target"])])[m["metric"]])
    by_metric: dict[tuple[str, str, str], list[float]] = defaultdict(list)
    for m in metrics:
        by_metric[(m["method"], m["target"], m["metric"])].append(m["value"])
    summary = sql(
        capsys,
        workspace,
        "select method, target, metric, mean, stderr, folds from metrics_summary where task = 'detection' "
        "and segmentation = 'ground_truth' and target in ('sub_activity', 'affordance') "
        "and metric in ('micro_pr', 'macro_f1')",
    )
    assert len(summary) == len(by_metric)
    for row in summary:
        values = by_metric[(row["method"], row["target"], row["metric"])]
        assert row["folds"] == len(values) == len(SUBJECTS)
        assert row["mean"] == pytest.approx(statistics.mean(values))
        assert row["stderr"] == pytest.approx(statistics.stdev(values) / math.sqrt(len(values)))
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
