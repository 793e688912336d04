"""The fast tf decoder gives what rosbags gives, on real and written logs, or declines."""

from __future__ import annotations

from pathlib import Path

import pytest
from rosbag_data import recording

from stages.ingest.robot_bag_writer import BagLayout, Untidiness, write_robot_bag
from stages.ingest.tf_decode import decode_tf


def both_decodings(path: Path) -> tuple[list, list]:
    from rosbags.highlevel import AnyReader

    fast, slow = [], []
    with AnyReader([path]) as reader:
        conns = [c for c in reader.connections if c.msgtype in ("tf/msg/tfMessage", "tf2_msgs/msg/TFMessage")]
        for conn, _, raw in reader.messages(connections=conns):
            fast.append(decode_tf(raw, not reader.is2))
            msg = reader.deserialize(raw, conn.msgtype)
            slow.append(
                [
                    (
                        x.header.stamp.sec * 10**9 + x.header.stamp.nanosec,
                        x.header.frame_id,
                        x.child_frame_id,
                        (x.transform.translation.x, x.transform.translation.y, x.transform.translation.z),
                        (
                            x.transform.rotation.x,
                            x.transform.rotation.y,
                            x.transform.rotation.z,
                            x.transform.rotation.w,
                        ),
                    )
                    for x in msg.transforms
                ]
            )
    return fast, slow


def test_real_turtlesim_bag(third_party: Path) -> None:
    fast, slow = both_decodings(third_party / "example.bag")
    assert len(fast) == 2689 and fast == slow  # /tf (tf/tfMessage) and /tf_static (tf2_msgs/TFMessage)


@pytest.mark.parametrize("fmt", ["ros1", "ros2"])
def test_written_logs_with_several_transforms_per_message(tmp_path: Path, fmt: str) -> None:
    path = tmp_path / ("log.bag" if fmt == "ros1" else "log")
    write_robot_bag(path, recording(10), fmt, Untidiness(second_user=True), layout=BagLayout(objects_as_tf=True))
    fast, slow = both_decodings(path)
    assert fast == slow and any(len(transforms) == 2 for transforms in fast)


def test_declines_what_it_cannot_read() -> None:
    assert decode_tf(b"\x01\x00\x00\x00\x00", ros1=True) is None  # truncated
    assert decode_tf(b"\x00\x00\x00\x00" + b"\x00" * 8, ros1=False) is None  # big-endian CDR
    assert decode_tf(b"\x00\x00\x00\x00\xff", ros1=True) is None  # trailing bytes
