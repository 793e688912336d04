"""Workspaces over session MCAP sources, through the command line: init, run, status, sql, gc."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from workspaces import atcrf

from schemas.vocab import N_JOINTS, N_ORIENTED_JOINTS
from stages.session import Session, SessionInfo, empty_object_arrays
from stages.session_mcap import write_session_mcap


def make_session(session_id: str, subject: str, n: int = 12, seed: int = 0) -> Session:
    rng = np.random.default_rng(seed)
    objects = empty_object_arrays(n, 2)
    objects["object_boxes"][:] = rng.uniform(0, 400, (n, 2, 4))
    objects["object_centroids"][:] = rng.normal(size=(n, 2, 3))
    objects["object_flags"][:] = 3
    return Session(
        info=SessionInfo(session_id, subject, "making_cereal", (1, 2), ("bowl", "milk"), "test", "0" * 64, 14.0),
        frames=np.arange(1, n + 1, dtype=np.int64),
        stamps_ns=(np.arange(n) * (1e9 / 14)).astype(np.int64),
        tracked=np.ones(n, bool),
        joint_positions=rng.normal(size=(n, N_JOINTS, 3)),
        joint_confidence=np.ones((n, N_JOINTS)),
        joint_orientations=np.full((n, N_ORIENTED_JOINTS, 9), np.nan),
        orientation_confidence=np.zeros((n, N_ORIENTED_JOINTS)),
        **objects,
    )


@pytest.fixture
def workspace(tmp_path, capsys) -> Path:
    src = tmp_path / "logs"
    src.mkdir()
    for i, subject in enumerate(("Subject1", "Subject1", "Subject3")):
        write_session_mcap(src / f"log{i}.mcap", make_session(f"log{i}", subject, seed=i))
    ws = tmp_path / "ws"
    code, out, _ = atcrf(capsys, "init", ws, "--source", f"mcap:{src}")
    assert code == 0 and "1 source" in out
    return ws


def test_run_twice_then_status_up_to_date(workspace, capsys):
    code, out, _ = atcrf(capsys, "run", "--until", "frames", "--workspace", workspace, "--quiet")
    assert (code, out.strip()) == (0, "6 steps: 6 ran, 0 cached, 0 failed")
    code, out, _ = atcrf(capsys, "run", "--until", "frames", "--workspace", workspace, "--json")
    doc = json.loads(out)
    assert code == 0 and {k: doc[k] for k in ("steps", "ran", "cached", "failed")} == {
        "steps": 6,
        "ran": 0,
        "cached": 6,
        "failed": 0,
    }
    code, out, _ = atcrf(capsys, "status", "--until", "frames", "--workspace", workspace, "--explain")
    assert code == 0 and "everything is up to date" in out
    assert (workspace / "results" / "frames" / "subject=Subject3" / "log2.parquet").is_file()


def test_catalog_tables_and_formats(workspace, capsys, tmp_path, monkeypatch):
    atcrf(capsys, "run", "--until", "frames", "--workspace", workspace, "--quiet")
    monkeypatch.chdir(tmp_path)  # the catalog opens from any directory
    code, out, _ = atcrf(
        capsys,
        "sql",
        "--workspace",
        workspace,
        "select subject, count(*) from sessions group by 1 order by 1",
        "--format",
        "json",
    )
    assert code == 0
    assert json.loads(out) == [{"subject": "Subject1", "count_star()": 2}, {"subject": "Subject3", "count_star()": 1}]
    code, out, _ = atcrf(
        capsys,
        "sql",
        "--workspace",
        workspace,
        "select session_id, subject, count(*) n, max(frame) f from frames group by 1, 2 order by 1",
        "--format",
        "csv",
    )
    assert out.splitlines() == [
        "session_id,subject,n,f",
        "log0,Subject1,12,12",
        "log1,Subject1,12,12",
        "log2,Subject3,12,12",
    ]
    code, out, _ = atcrf(
        capsys,
        "sql",
        "--workspace",
        workspace,
        "select count(*) c, bool_and(box_valid) v from object_frames",
        "--format",
        "json",
    )
    assert json.loads(out) == [{"c": 72, "v": True}]
    code, out, _ = atcrf(capsys, "sql", "--workspace", workspace, "select run_id, status from runs")
    assert code == 0 and "finished" in out and "(1 row)" in out
    code, out, _ = atcrf(
        capsys,
        "sql",
        "--workspace",
        workspace,
        "select step, count(*) from steps group by 1 order by 1",
        "--format",
        "csv",
    )
    assert out.splitlines()[1:] == ["convert,3", "frames,3"]
    code, _, err = atcrf(capsys, "sql", "--workspace", workspace, "select * from nowhere")
    assert code == 2 and "nowhere" in err


def test_corrupt_recording_fails_alone(workspace, capsys, tmp_path):
    (tmp_path / "logs" / "log1.mcap").write_bytes(b"not an mcap at all")
    code, out, err = atcrf(capsys, "run", "--until", "frames", "--workspace", workspace, "--quiet")
    assert code == 1 and out.strip() == "6 steps: 4 ran, 0 cached, 2 failed"
    assert "log1.mcap: not a readable MCAP file" in err
    code, out, _ = atcrf(
        capsys,
        "sql",
        "--workspace",
        workspace,
        "select step, target, error from steps where status = 'failed' order by 1",
        "--format",
        "json",
    )
    rows = json.loads(out)
    assert [(r["step"], r["target"]) for r in rows] == [("convert", "log1"), ("frames", "log1")]
    assert "log1.mcap: not a readable MCAP file" in rows[0]["error"]
    code, out, _ = atcrf(capsys, "sql", "--workspace", workspace, "select count(*) n from sessions", "--format", "csv")
    assert out.splitlines()[1] == "2"


def test_parameter_change_and_gc(workspace, capsys):
    atcrf(capsys, "run", "--until", "frames", "--workspace", workspace, "--quiet")
    toml = workspace / "atcrf.toml"
    text = toml.read_text()
    assert "[steps.convert]\nrate_hz = 14.0\ndepth_scale = 1.0\n" in text  # init spells the defaults out
    toml.write_text(text.replace("[steps.convert]\n", "[steps.convert]\nbogus = 1\n"))
    code, _, err = atcrf(capsys, "run", "--until", "frames", "--workspace", workspace, "--quiet")
    assert code == 2 and "unknown parameter bogus" in err
    toml.write_text(
        text.replace("[steps.convert]\nrate_hz = 14.0", "[steps.convert]\nrate_hz = 10.0")
    )  # not frames' rate_hz
    code, out, _ = atcrf(capsys, "status", "--until", "frames", "--workspace", workspace, "--explain")
    assert "convert log0: parameter rate_hz: 14.0 -> 10.0" in out and "frames log0: waits on convert log0" in out
    code, out, _ = atcrf(capsys, "run", "--until", "frames", "--workspace", workspace, "--quiet")
    # MCAP sources are copied as they are: rate_hz changes the key but not the bytes (early cutoff)
    assert out.strip() == "6 steps: 3 ran, 3 cached, 0 failed"
    code, out, _ = atcrf(capsys, "gc", "--workspace", workspace)
    assert out.strip().startswith("removed 3 cache entries")
    code, out, _ = atcrf(capsys, "run", "--until", "frames", "--workspace", workspace, "--quiet")
    assert out.strip() == "6 steps: 0 ran, 6 cached, 0 failed"


def test_usage_errors_exit_2(tmp_path, capsys):
    code, _, err = atcrf(capsys, "run", "--until", "frames", "--workspace", tmp_path)
    assert code == 2 and "not a workspace" in err
    code, _, err = atcrf(capsys, "init", tmp_path / "w", "--source", "tape:/nowhere")
    assert code == 2 and "expected cad120:PATH" in err
    code, _, err = atcrf(capsys, "init", tmp_path / "w")
    assert code == 2 and "at least one" in err


def test_until_and_sessions_select_part_of_the_graph(workspace, capsys):
    code, out, _ = atcrf(capsys, "run", "--workspace", workspace, "--until", "convert", "--quiet")
    assert (code, out.strip()) == (0, "3 steps: 3 ran, 0 cached, 0 failed")
    code, out, _ = atcrf(
        capsys, "run", "--until", "frames", "--workspace", workspace, "--sessions", "log[12]", "--quiet"
    )
    assert out.strip() == "4 steps: 2 ran, 2 cached, 0 failed"
    code, out, _ = atcrf(capsys, "status", "--until", "frames", "--workspace", workspace, "--json")
    assert json.loads(out)["steps"]["frames"] == {"total": 3, "cached": 2, "stale": 1, "waits": 0}
    # the catalog covers the whole workspace, not only the sessions of the last run
    code, out, _ = atcrf(capsys, "sql", "--workspace", workspace, "select count(*) from sessions", "--format", "csv")
    assert out.splitlines()[1] == "2"
    code, _, err = atcrf(capsys, "run", "--workspace", workspace, "--until", "nothing")
    assert code == 2 and "no such step" in err
    code, out, _ = atcrf(capsys, "sql", "--workspace", workspace, "--list", "--format", "csv")
    assert {"sessions", "frames", "object_frames", "runs", "steps", "failed_steps"} <= {
        line.split(",")[0] for line in out.splitlines()
    }


def test_rosbag_sources_convert_in_the_pipeline(tmp_path, capsys):
    from stages.ingest.robot_bag_writer import RobotRecording, write_robot_bag

    logs = tmp_path / "bags"
    logs.mkdir()
    n = 30
    rng = np.random.default_rng(1)
    base = np.array([2.3, 0.0, 1.0]) + rng.normal(0, 0.2, (N_JOINTS, 3))
    write_robot_bag(
        logs / "kitchen.bag",
        RobotRecording("kitchen", (np.arange(n) * 71_428_571).astype(np.int64), np.tile(base, (n, 1, 1))),
    )
    ws = tmp_path / "ws"
    assert atcrf(capsys, "init", ws, "--source", f"rosbag:{logs}")[0] == 0
    code, out, err = atcrf(capsys, "run", "--until", "frames", "--workspace", ws, "--quiet")
    assert (code, out.strip()) == (0, "2 steps: 2 ran, 0 cached, 0 failed"), err
    code, out, _ = atcrf(
        capsys, "sql", "--workspace", ws, "select session_id, n_frames from sessions", "--format", "csv"
    )
    assert out.splitlines()[1] == f"kitchen,{n}"
