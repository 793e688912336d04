"""Robot logs in a workspace: evaluation-only sessions of their own subject, tested in one extra
fold by the model of every training subject; their metrics beside the CAD-120 folds'."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import pytest

from pipeline import sources, workspace
from pipeline.cli import main
from pipeline.engine.graph import leave_one_subject_out
from pipeline.engine.step import SessionRef
from pipeline.workflow import build_graph
from stages.errors import UsageError

UNLABELLED = "robot_unlabelled"


def write_unlabelled_robot_log(path: Path) -> None:
    """A simulated robot log as `atcrf simulate robot` writes them, without its ground-truth topic."""
    from schemas.vocab import SUBJECTS
    from stages.ingest.robot_bag_writer import write_robot_bag
    from stages.ingest.robot_simulation import CLOCK_START_NS, FIRST_PERFORMANCE, recording_from_video
    from stages.ingest.simulate import SimulationConfig, simulate_video

    config = SimulationConfig(seed=1, depth=False)
    video = simulate_video(config, SUBJECTS[0], "arranging_objects", FIRST_PERFORMANCE + 1)
    recording = dataclasses.replace(
        recording_from_video(video, UNLABELLED, config.rate_hz, CLOCK_START_NS), ground_truth=None
    )
    write_robot_bag(path, recording)


def ref(session_id: str, subject: str, evaluation_only: bool = False) -> SessionRef:
    return SessionRef(
        session_id, "rosbag" if evaluation_only else "simulated", subject=subject, evaluation_only=evaluation_only
    )


def test_robot_sessions_get_one_fold_trained_on_every_training_session() -> None:
    sessions = [
        ref("a1", "Subject1"),
        ref("a3", "Subject3"),
        ref("b1", "Subject1"),
        ref("r0", "robot", True),
        ref("r1", "robot", True),
        ref("x", ""),
    ]
    folds = {f.name: f for f in leave_one_subject_out(sessions)}
    assert list(folds) == ["fold-Subject1", "fold-Subject3", "fold-robot", "fold-unknown"]
    assert folds["fold-Subject1"].train == ("a3",) and folds["fold-Subject1"].test == ("a1", "b1")
    assert folds["fold-Subject3"].train == ("a1", "b1") and folds["fold-Subject3"].test == ("a3",)
    assert folds["fold-robot"].test_subject == "robot"
    assert folds["fold-robot"].train == ("a1", "a3", "b1") and folds["fold-robot"].test == ("r0", "r1")
    # a session of unknown subject is tested like a robot log, by the model of every training session
    assert folds["fold-unknown"].train == ("a1", "a3", "b1") and folds["fold-unknown"].test == ("x",)
    # robot logs and sessions of unknown subject are never training data
    assert not any({"r0", "r1", "x"} & set(f.train) for f in folds.values())


def test_robot_sessions_alone_are_in_no_fold() -> None:
    assert leave_one_subject_out([ref("r0", "robot", True), ref("x", "")]) == []


def test_a_subject_both_training_and_evaluation_only_is_refused() -> None:
    with pytest.raises(UsageError, match="subject robot has both"):
        leave_one_subject_out([ref("a", "robot"), ref("r", "robot", True)])


def test_workspace_rosbag_sources_are_evaluation_only_robot_sessions(tmp_path: Path) -> None:
    from rosbag_data import recording

    from stages.ingest.robot_bag_writer import write_robot_bag

    logs = tmp_path / "logs"
    logs.mkdir()
    write_robot_bag(logs / "ros2_log", recording(10), "ros2")
    write_robot_bag(logs / "a.bag", recording(10), "ros1")
    ws = workspace.init(
        tmp_path / "ws",
        [
            sources.SourceSpec(
                "simulated", None, {"subjects": [1, 3], "activities": ["arranging_objects"], "videos_per_activity": 1}
            ),
            sources.parse_source(f"rosbag:{logs}", tmp_path),
        ],
    )
    found = {s.session_id: s for s in sources.discover_sessions(ws.sources)}
    assert {(s.subject, s.evaluation_only) for sid, s in found.items() if s.kind == "rosbag"} == {("robot", True)}
    graph = build_graph(ws)
    fit = graph.instances[("fit", "fold-robot")]
    simulated = sorted(sid for sid, s in found.items() if s.kind == "simulated")
    assert sorted(sid for step, sid in fit.deps if step == "features") == simulated
    assert sorted(sid for step, sid in fit.deps if step == "convert") == simulated  # the temperature's sessions
    label = graph.instances[("label", "fold-robot")]
    assert {sid for step, sid in label.deps if step == "features"} == {"a", "ros2_log"}
    assert graph.instances[("frames", "a")].params["rate_hz"] == 14.0


def test_a_converted_robot_log_of_an_mcap_source_is_decided_by_the_every_subject_model(tmp_path: Path) -> None:
    """An mcap: source's session has no subject at discovery: fold-unknown (every training
    session) tests it, so respond gets a model and the log is labelled and annotated."""
    from rosbag_data import recording

    from stages.ingest.robot_bag_writer import write_robot_bag
    from stages.ingest.rosbag import convert_rosbag

    write_robot_bag(tmp_path / "log.bag", recording(10), "ros1")
    convert_rosbag(tmp_path / "log.bag", tmp_path / "converted")
    simulated = {"subjects": [1, 3], "activities": ["arranging_objects"], "videos_per_activity": 1}
    ws = workspace.init(
        tmp_path / "ws",
        [sources.SourceSpec("simulated", None, simulated), sources.parse_source("mcap:converted", tmp_path)],
    )
    graph = build_graph(ws)
    (converted,) = [s.session_id for s in graph.sessions if s.kind == "mcap"]
    training = sorted(s.session_id for s in graph.sessions if s.kind == "simulated")
    fit = graph.instances[("fit", "fold-unknown")]
    assert sorted(sid for step, sid in fit.deps if step == "features") == training
    assert ("fit", "fold-unknown") in graph.instances[("respond", converted)].deps
    assert ("label", "fold-unknown") in graph.instances[("annotate", converted)].deps


@pytest.mark.slow
def test_cad120_and_robot_sources_run_end_to_end_with_robot_metrics_beside_the_folds(tmp_path: Path, capsys) -> None:
    """2 simulated subjects x 2 activities x 1 video, 2 simulated robot logs of those activities
    (other performances than the training videos, whatever the seed), and 1 robot log without
    ground-truth labels, which must be labelled over detected segments without failing the
    robot fold. Measured: 80-100 s."""
    robot = tmp_path / "robot"
    assert main(["simulate", "robot", str(robot), "--sessions", "2", "--seed", "1"]) == 0
    write_unlabelled_robot_log(robot / f"{UNLABELLED}.bag")
    ws = tmp_path / "ws"
    assert (
        main(
            [
                "init",
                str(ws),
                "--simulate",
                "--subjects",
                "1,3",
                "--activities",
                "arranging_objects,cleaning_objects",
                "--videos-per-activity",
                "1",
                "--seed",
                "2",
                "--source",
                f"rosbag:{robot}",
            ]
        )
        == 0
    )
    config = ws / "atcrf.toml"
    config.write_text(config.read_text().replace("max_iterations = 300", "max_iterations = 60"))
    assert main(["run", "--workspace", str(ws), "--quiet"]) == 0
    capsys.readouterr()

    def sql(query: str) -> list[dict]:
        assert main(["sql", "--workspace", str(ws), query, "--format", "json"]) == 0
        return json.loads(capsys.readouterr().out)

    rows = sql(
        "select fold, subject, value from metrics where method = 'full' and segmentation = 'ground_truth' "
        "and task = 'detection' and target = 'sub_activity' and metric = 'micro_pr' order by fold"
    )
    assert [(r["fold"], r["subject"]) for r in rows] == [("1", "Subject1"), ("3", "Subject3"), ("robot", "robot")]
    assert all(0.0 <= r["value"] <= 1.0 for r in rows)
    robot_sessions = sql(
        "select session_id, rate_hz, n_frames, duration_s from sessions where subject = 'robot' order by 1"
    )
    assert [r["session_id"] for r in robot_sessions] == [
        "robot_000_arranging_objects",
        "robot_001_cleaning_objects",
        UNLABELLED,
    ]
    assert all(r["rate_hz"] == 14.0 and r["n_frames"] == int(r["duration_s"] * 14 + 1e-6) + 1 for r in robot_sessions)
    predicted = sql(
        "select count(distinct session_id) as n from predictions where fold = 'robot' and truth is not null"
    )
    assert predicted == [{"n": 2}]
    # the unlabelled log: labels over detected segments only, no truth, so nothing to score
    assert sql(f"select count(*) as n from predictions where session_id = '{UNLABELLED}'") == [{"n": 0}]
    segmented = sql(
        f"select count(*) as n, count(truth) as with_truth from segment_predictions where session_id = '{UNLABELLED}'"
    )
    assert segmented[0]["n"] > 0 and segmented[0]["with_truth"] == 0
    assert (ws / "results" / "annotated" / f"{UNLABELLED}.mcap").is_file()
    summary = sql(
        "select folds from metrics_summary where task = 'detection' and method = 'full' "
        "and segmentation = 'ground_truth' and target = 'sub_activity' and metric = 'micro_pr'"
    )
    assert summary == [{"folds": 2}]  # the cross-validation over the CAD-120 subjects only
