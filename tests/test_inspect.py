"""`atcrf inspect` on real third-party recordings, on a session MCAP and on garbage."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from cad120_files import VIDEO_ID, write_video

from pipeline.cli import main


def inspect_json(path: Path, capsys: pytest.CaptureFixture[str]) -> dict:
    assert main(["inspect", str(path), "--json"]) == 0
    return json.loads(capsys.readouterr().out)


def counts(result: dict) -> dict[str, int]:
    return {t["topic"]: t["count"] for t in result["topics"]}


@pytest.mark.parametrize("name", ["example.bag", "example-lz4.bag"])
def test_ros1_bags(third_party: Path, capsys: pytest.CaptureFixture[str], name: str) -> None:
    result = inspect_json(third_party / name, capsys)
    assert result["message_count"] == 8647 and result["notes"] == []
    assert counts(result)["/tf"] == 2688
    topics = {t["topic"]: t for t in result["topics"]}
    assert (topics["/tf"]["schema"], topics["/tf"]["encoding"]) == ("tf/tfMessage", "ros1")
    assert topics["/tf_static"]["schema"] == "tf2_msgs/TFMessage"
    assert (result["end_ns"] - result["start_ns"]) / 1e9 == pytest.approx(21.7, abs=0.05)
    assert result["session"] is None


def test_ros1_bag_without_messages(third_party: Path, capsys: pytest.CaptureFixture[str]) -> None:
    result = inspect_json(third_party / "no-messages.bag", capsys)
    assert (result["message_count"], result["topics"], result["start_ns"], result["end_ns"]) == (0, [], None, None)


@pytest.mark.parametrize("path", ["rosbag2_talker_mcap/talker.mcap", "rosbag2_talker_mcap"])
def test_ros2_talker(third_party: Path, capsys: pytest.CaptureFixture[str], path: str) -> None:
    """The folder's QoS metadata makes rosbags skip every message; its storage file has 20."""
    result = inspect_json(third_party / path, capsys)
    assert result["message_count"] == 20
    assert counts(result) == {"/parameter_events": 0, "/rosout": 10, "/topic": 10}
    assert {t["schema"] for t in result["topics"]} == {
        "rcl_interfaces/msg/ParameterEvent",
        "rcl_interfaces/msg/Log",
        "std_msgs/msg/String",
    }
    assert {t["encoding"] for t in result["topics"]} == {"cdr"}


@pytest.mark.parametrize("path", ["rosbag2_cdr_test_mcap/cdr_test_0.mcap", "rosbag2_cdr_test_mcap"])
def test_ros2_cdr_test(third_party: Path, capsys: pytest.CaptureFixture[str], path: str) -> None:
    result = inspect_json(third_party / path, capsys)
    assert counts(result) == {"/array_topic": 4, "/test_topic": 3}
    assert result["start_ns"] == 1586406456763032325


def test_session_mcap_shows_its_session(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    write_video(tmp_path / "in")
    assert main(["convert", "cad120", str(tmp_path / "in"), "--out", str(tmp_path / "out")]) == 0
    capsys.readouterr()
    mcap = tmp_path / "out" / "Subject1" / "making_cereal" / f"{VIDEO_ID}.mcap"
    result = inspect_json(mcap, capsys)
    assert counts(result) == {"/labels/ground_truth": 1, "/objects": 30, "/session": 1, "/skeleton": 30}
    assert (result["session"]["session_id"], result["session"]["subject"], result["session"]["frame_count"]) == (
        VIDEO_ID,
        "Subject1",
        30,
    )
    assert result["metadata"]["atcrf"]["session_id"] == VIDEO_ID
    assert main(["inspect", str(mcap)]) == 0
    assert f"session {VIDEO_ID}: Subject1 making_cereal, 30 frames at 14 Hz" in capsys.readouterr().out


@pytest.mark.parametrize(
    "content", [b"", b"garbage, not a recording\n" * 10, b"\x89MCAP0\r\n" + b"\0" * 40, b"#ROSBAG V2.0\n" + b"\1" * 40]
)
def test_unreadable_file_is_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str], content: bytes) -> None:
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(content)
    assert main(["inspect", str(bad)]) == 1
    captured = capsys.readouterr()
    assert (
        captured.out == ""
        and captured.err.count("\n") == 1
        and str(bad) in captured.err
        and "Traceback" not in captured.err
    )


def test_count_differing_from_metadata_is_noted(
    third_party: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    import shutil

    bag = tmp_path / "talker"
    shutil.copytree(third_party / "rosbag2_talker_mcap", bag)
    (bag / "metadata.yaml").chmod(0o644)
    text = (bag / "metadata.yaml").read_text()
    (bag / "metadata.yaml").write_text(
        text.replace(
            "  - message_count: 10\n    topic_metadata:\n      name: /topic",
            "  - message_count: 12\n    topic_metadata:\n      name: /topic",
        )
    )
    result = inspect_json(bag, capsys)
    assert result["message_count"] == 20
    assert "its metadata claims 22 messages, 20 were read" in result["notes"]
