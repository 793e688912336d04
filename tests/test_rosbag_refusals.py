"""Logs that `atcrf convert rosbag` must refuse: one clear line, exit 1, no traceback, no file."""

from __future__ import annotations

from pathlib import Path

import pytest
from rosbag_data import recording

import pipeline.cli as cli
from stages.errors import InputError
from stages.ingest.robot_bag_writer import write_robot_bag
from stages.ingest.rosbag_profile import RosbagProfile


def convert(capsys, monkeypatch, *args: str) -> tuple[int, str, str]:
    monkeypatch.setattr(cli, "COMMANDS", ("convert",))  # only the command under test
    code = cli.main(["convert", "rosbag", *args])
    out, err = capsys.readouterr()
    return code, out, err


def refused(capsys, monkeypatch, path: Path, out_dir: Path, *extra: str) -> str:
    code, out, err = convert(capsys, monkeypatch, str(path), "--out", str(out_dir), *extra)
    assert code == 1
    assert "Traceback" not in out + err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and str(path) in lines[0]
    assert not out_dir.exists() or not any(out_dir.iterdir())
    return lines[0]


@pytest.mark.parametrize("name", ["example.bag", "example-lz4.bag"])
def test_turtlesim_tf_lists_the_frames_and_the_pattern(
    capsys, monkeypatch, third_party: Path, tmp_path: Path, name: str
) -> None:
    line = refused(capsys, monkeypatch, third_party / name, tmp_path / "out")
    assert "no skeleton frames on /tf" in line
    assert "turtle1 (parent world)" in line and "turtle2 (parent world)" in line
    assert "<joint>" in line and "head_1" in line and "openni_depth_frame" in line


def test_talker_mcap_has_no_tf(capsys, monkeypatch, third_party: Path, tmp_path: Path) -> None:
    line = refused(capsys, monkeypatch, third_party / "rosbag2_talker_mcap" / "talker.mcap", tmp_path / "out")
    assert "no /tf topic" in line and "/topic [std_msgs/msg/String]" in line


def test_talker_bag_directory_is_refused_too(capsys, monkeypatch, third_party: Path, tmp_path: Path) -> None:
    assert "no /tf topic" in refused(capsys, monkeypatch, third_party / "rosbag2_talker_mcap", tmp_path / "out")


def test_empty_bag(capsys, monkeypatch, third_party: Path, tmp_path: Path) -> None:
    assert "holds no messages" in refused(capsys, monkeypatch, third_party / "no-messages.bag", tmp_path / "out")


def test_not_a_bag(capsys, monkeypatch, tmp_path: Path) -> None:
    fake = tmp_path / "notes.bag"
    fake.write_text("not a bag\n")
    assert "not a readable ROS bag" in refused(capsys, monkeypatch, fake, tmp_path / "out")
    assert "no such file" in refused(capsys, monkeypatch, tmp_path / "missing.bag", tmp_path / "out")
    assert "metadata.yaml" in refused(capsys, monkeypatch, tmp_path, tmp_path / "out")


def test_a_stale_output_is_removed_when_refused(capsys, monkeypatch, third_party: Path, tmp_path: Path) -> None:
    out_dir = tmp_path / "out"
    out_dir.mkdir()
    (out_dir / "example.mcap").write_bytes(b"from an earlier run")
    refused(capsys, monkeypatch, third_party / "example.bag", out_dir)


def test_unknown_user_refused_and_bad_profile_is_a_usage_error(capsys, monkeypatch, tmp_path: Path) -> None:
    bag = tmp_path / "log.bag"
    write_robot_bag(bag, recording(20), "ros1")
    assert "user 4" in refused(capsys, monkeypatch, bag, tmp_path / "out", "--user", "4")
    profile = tmp_path / "profile.toml"
    profile.write_text("[timing]\nclock_jump = 2.0\n")
    code, _, err = convert(capsys, monkeypatch, str(bag), "--out", str(tmp_path / "out"), "--profile", str(profile))
    assert code == 2 and f"{profile}:timing.clock_jump: unknown key" in err and "Traceback" not in err


def test_usage_errors_exit_2(capsys, monkeypatch, tmp_path: Path) -> None:
    with pytest.raises(SystemExit) as exc:
        convert(capsys, monkeypatch, str(tmp_path / "log.bag"))
    assert exc.value.code == 2
    with pytest.raises(SystemExit) as exc:
        convert(capsys, monkeypatch, str(tmp_path / "log.bag"), "--out", str(tmp_path), "--rate", "0")
    assert exc.value.code == 2


def test_converts_and_prints_the_summary(capsys, monkeypatch, tmp_path: Path) -> None:
    bag = tmp_path / "log.bag"
    write_robot_bag(bag, recording(30), "ros1")
    code, out, err = convert(capsys, monkeypatch, str(bag), "--out", str(tmp_path / "out"))
    assert code == 0 and err == ""
    assert "followed 1 (tracked longest)" in out and "converted 1 of 1 logs (30 frames)" in out
    assert (tmp_path / "out" / "log.mcap").is_file()


@pytest.mark.parametrize(
    ("text", "place"),
    [
        ("[robot]\n", "robot"),
        ("[skeleton]\njoint_frame = '(oops'\n", "skeleton.joint_frame"),
        ("[skeleton]\njoint_frame = '^(?P<joint>[a-z]+)$'\n", "skeleton.joint_frame"),
        ("[skeleton.joints]\nhead = 'HEAD'\n", "skeleton.joints"),
        ("[objects.class_map]\nmug = 'teapot'\n", "objects.class_map"),
        ("[timing]\ngap_factor = -1\n", "timing.gap_factor"),
        ("[skeleton]\ntopics = '/tf'\n", "skeleton.topics"),
        ("not toml = = 1", None),
    ],
)
def test_profile_errors_name_the_key(tmp_path: Path, text: str, place: str | None) -> None:
    path = tmp_path / "p.toml"
    path.write_text(text)
    with pytest.raises(InputError) as exc:
        RosbagProfile.load(path)
    assert exc.value.place == place


def test_profile_values(tmp_path: Path) -> None:
    path = tmp_path / "p.toml"
    path.write_text(
        "[session]\nsubject = 'pr2'\n[skeleton]\ntopics = ['/tf', '/kinect/tf']\n[timing]\nreacquire_s = 2\n"
    )
    profile = RosbagProfile.load(path)
    assert profile.session.subject == "pr2" and profile.skeleton.topics == ("/tf", "/kinect/tf")
    assert profile.timing.reacquire_s == 2.0 and profile.timing.clock_jump_s == 1.0


@pytest.mark.parametrize("fmt", ["ros1", "ros2"])
def test_scrambled_logs(capsys, monkeypatch, tmp_path: Path, fmt: str) -> None:
    """Bytes flipped inside a chunk with an intact index or summary: refused (a cut log is read
    as far as valid, tests/test_recovery.py)."""
    bag = tmp_path / ("log.bag" if fmt == "ros1" else "log")
    write_robot_bag(bag, recording(60), fmt)
    storage = bag if fmt == "ros1" else next(bag.glob("*.mcap"))
    data = bytearray(storage.read_bytes())
    third = len(data) // 3
    data[third : third + 2000] = bytes(b ^ 0x5A for b in data[third : third + 2000])
    storage.write_bytes(bytes(data))
    line = refused(capsys, monkeypatch, storage, tmp_path / "out")
    assert any(
        why in line for why in ("not a readable ROS bag", "cannot read the log", "cannot decode", "could be read")
    )
