"""A real-format ROS1 bag with /instructions (written here by the bag writer, its header clock
jumping) through a workspace: converted, decided by every policy, scored, in the annotated MCAP
and in replay."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from pipeline import workspace
from pipeline.cli import main
from pipeline.demo import lighten
from stages.export.annotate import read_decisions
from stages.ingest.robot_bag_writer import Untidiness, write_robot_bag
from stages.ingest.robot_scenarios import scenario_instructions
from stages.ingest.robot_simulation import CLOCK_START_NS, FIRST_PERFORMANCE, recording_from_video
from stages.ingest.simulate import SimulationConfig, simulate_video

LOG = "robot_meal"
POLICIES = ["atcrf_discrete", "markov", "always_pour"]


def write_log(path: Path) -> tuple[int, ...]:
    """A having_meal performance as a ROS1 bag with four pour instructions; the stamps given."""
    config = SimulationConfig(seed=1, depth=False)
    video = simulate_video(config, 1, "having_meal", FIRST_PERFORMANCE)
    recording = recording_from_video(video, LOG, config.rate_hz, CLOCK_START_NS)
    recording = replace(recording, instructions=scenario_instructions(recording, "pour", np.random.default_rng(3)))
    write_robot_bag(path, recording, "ros1", Untidiness(clock_jump_s=1.5))  # headers jump 1.5 s at 3/4
    return tuple(i.stamp_ns for i in recording.instructions)


@pytest.mark.slow
@pytest.mark.timeout(900)
def test_a_ros1_bag_with_instructions_converts_runs_and_gets_decisions(tmp_path: Path, capsys) -> None:
    logs = tmp_path / "logs"
    logs.mkdir()
    given = write_log(logs / f"{LOG}.bag")
    ws = tmp_path / "ws"
    init = ["init", "--workspace", str(ws), "--simulate", "--subjects", "1,3", "--activities", "having_meal"]
    assert main([*init, "--videos-per-activity", "1", "--source", f"rosbag:{logs}"]) == 0
    lighten(ws)
    loaded = workspace.load(ws)  # lighter still: one anticipation method, every 2 s
    loaded.steps["anticipate"].update({"methods": ["markov"], "segmentations": ["ground_truth"], "every_s": 2.0})
    loaded.steps["respond"]["policies"] = POLICIES
    loaded.save()
    assert main(["run", "--workspace", str(ws), "--quiet"]) == 0
    capsys.readouterr()

    def sql(query: str) -> list[dict]:
        assert main(["sql", "--workspace", str(ws), query, "--format", "json"]) == 0
        return json.loads(capsys.readouterr().out)

    rows = sql("select instruction_stamp_ns, policy, decision, kind from decisions order by 1, 2")
    assert sorted({r["instruction_stamp_ns"] for r in rows}) == list(given)  # moved back across the jump
    assert len(rows) == 4 * len(POLICIES) and all(r["kind"] == "pour" for r in rows)
    assert {r["decision"] for r in rows if r["policy"] == "always_pour"} == {"pour"}
    scored = sql("select policy, decisions, success_rate from response_success where kind = 'pour' order by 1")
    assert [(r["policy"], r["decisions"]) for r in scored] == [(p, 4) for p in sorted(POLICIES)]
    annotated = ws / "results" / "annotated" / f"{LOG}.mcap"
    messages = read_decisions(annotated)
    assert sorted((m.header.stamp.sec * 10**9 + m.header.stamp.nanosec, m.policy) for m in messages) == sorted(
        (r["instruction_stamp_ns"], r["policy"]) for r in rows
    )
    assert main(["replay", LOG, "--workspace", str(ws), "--out", str(tmp_path / "r.rrd"), "--json"]) == 0
    assert json.loads(capsys.readouterr().out.splitlines()[-1])["decisions"] == len(rows)


@pytest.mark.slow
@pytest.mark.timeout(900)
def test_a_converted_robot_log_as_an_mcap_source_gets_decisions_of_the_every_subject_model(
    tmp_path: Path, capsys
) -> None:
    """An `mcap:` source has no subject (discovery does not open it): fold-unknown, trained on
    every training subject, tests it."""
    logs, converted = tmp_path / "logs", tmp_path / "converted"
    logs.mkdir()
    given = write_log(logs / f"{LOG}.bag")
    assert main(["convert", "rosbag", str(logs / f"{LOG}.bag"), "--out", str(converted)]) == 0
    ws = tmp_path / "ws"
    init = ["init", "--workspace", str(ws), "--simulate", "--subjects", "1,3", "--activities", "having_meal"]
    assert main([*init, "--videos-per-activity", "1", "--source", f"mcap:{converted}"]) == 0
    lighten(ws)
    loaded = workspace.load(ws)
    loaded.steps["respond"]["policies"] = ["markov", "always_pour"]
    loaded.save()
    assert main(["run", "--workspace", str(ws), "--until", "respond", "--quiet"]) == 0
    capsys.readouterr()
    query = "select distinct instruction_stamp_ns, fold, subject from decisions order by 1"
    assert main(["sql", "--workspace", str(ws), query, "--format", "json"]) == 0
    rows = json.loads(capsys.readouterr().out)
    assert [r["instruction_stamp_ns"] for r in rows] == list(given)
    assert {(r["fold"], r["subject"]) for r in rows} == {("fold-unknown", "robot")}  # the file says robot
