"""Untidy robot logs: each kind of fault is handled, counted, and lost frames are marked."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from rosbag_data import PERIOD_NS, recording

from stages.ingest.robot_bag_writer import SECOND_USER_OFFSET_M, SECOND_USER_SHARE, Untidiness, write_robot_bag
from stages.ingest.rosbag import correct_clock_jumps, read_rosbag
from stages.session_mcap import read_session_mcap

N = 300


@pytest.fixture(scope="module", params=["ros1", "ros2"])
def untidy(request, tmp_path_factory):
    fmt = request.param
    path = tmp_path_factory.mktemp(fmt) / ("untidy.bag" if fmt == "ros1" else "untidy")
    injected = write_robot_bag(path, recording(N), fmt, Untidiness.every_kind(0.02), seed=11)
    return path, injected


def lost_frames(injected, users: tuple[int, ...]) -> list[int]:
    """Recording frames without a complete skeleton of `users`: the loss and the dropped joints."""
    return sorted(set(injected.lost_frames) | {f for f, u in injected.incomplete if u in users})


def runs(frames: list[int]) -> list[tuple[int, int]]:
    """Consecutive frame numbers as (first, count)."""
    out: list[tuple[int, int]] = []
    for f in frames:
        if out and out[-1][0] + out[-1][1] == f:
            out[-1] = (out[-1][0], out[-1][1] + 1)
        else:
            out.append((f, 1))
    return out


def test_every_fault_is_counted(untidy) -> None:
    path, injected = untidy
    assert injected.out_of_order > 0 and injected.duplicates > 0 and injected.incomplete
    session, report = read_rosbag(path)
    assert report.out_of_order == injected.out_of_order
    assert report.duplicates == injected.duplicates
    assert report.incomplete_frames == len(injected.incomplete)
    dropped = {u: sum(1 for _, v in injected.incomplete if v == u) for u in (1, 2, 3)}
    assert report.users == {1: 150 - dropped[1], 2: int(SECOND_USER_SHARE * N) - dropped[2], 3: 130 - dropped[3]}
    assert report.followed == (1, 3) and report.chosen_by == "longest"
    assert [(old, new) for old, new, _ in report.user_changes] == [injected.id_change]
    assert len(report.clock_jumps) == 1 and report.clock_jumps[0][1] == pytest.approx(5.0, abs=1e-6)
    lost = lost_frames(injected, (1, 3))
    assert report.gaps == runs(lost)
    summary = "\n".join(report.summary_lines())
    for expected in (
        f"{injected.out_of_order} out of order",
        f"{injected.duplicates} duplicates",
        f"{len(injected.incomplete)} incomplete frames",
        f"{len(lost)} marked lost in {len(runs(lost))} gaps",
        "user id changed 1 -> 3",
        "clock jump of +5.000 s",
        "followed 1 -> 3 (tracked longest)",
    ):
        assert expected in summary


def test_lost_frames_are_marked_never_interpolated(untidy, tmp_path: Path) -> None:
    path, injected = untidy
    rec = recording(N)
    session, _ = read_rosbag(path)
    lost = np.asarray(lost_frames(injected, (1, 3))) - 1
    assert 0 not in lost and N - 1 not in lost  # else the session would start or end elsewhere
    assert session.n_frames == N
    assert np.array_equal(np.flatnonzero(~session.tracked), lost)
    assert np.isnan(session.joint_positions[lost]).all() and np.isnan(session.joint_orientations[lost]).all()
    assert (session.joint_confidence[lost] == 0).all()
    tracked = session.tracked
    assert np.allclose(session.joint_positions[tracked], rec.joint_positions[tracked], rtol=0, atol=1e-6)
    # Stamps: the log's, continuous across the clock jump, the gaps at the nominal period.
    assert np.array_equal(session.stamps_ns, rec.stamps_ns)
    # Objects are still detected while the person is lost.
    assert np.isfinite(session.object_centroids[lost]).all()
    from stages.session_mcap import write_session_mcap

    write_session_mcap(tmp_path / "s.mcap", session)
    back = read_session_mcap(tmp_path / "s.mcap")
    assert np.array_equal(back.tracked, session.tracked)


def test_user_option_follows_the_bystander(untidy) -> None:
    path, injected = untidy
    rec = recording(N)
    session, report = read_rosbag(path, user=2, rate_hz=30.0)
    n2 = int(SECOND_USER_SHARE * N)
    assert report.followed == (2,) and report.chosen_by == "--user" and report.rate_from == "--rate"
    assert session.n_frames == n2
    assert np.array_equal(np.flatnonzero(~session.tracked) + 1, sorted(f for f, u in injected.incomplete if u == 2))
    tracked = session.tracked
    expected = rec.joint_positions[:n2][tracked] + SECOND_USER_OFFSET_M
    assert np.allclose(session.joint_positions[tracked], expected, rtol=0, atol=1e-6)
    assert report.detections_ignored  # detections after the bystander left lie outside its frames


def test_user_given_after_an_id_change_starts_there(untidy) -> None:
    path, _ = untidy
    session, report = read_rosbag(path, user=3)
    assert report.followed == (3,) and session.n_frames == 130 - sum(
        1 for f, u in untidy[1].incomplete if u == 3 and f == N
    )


@pytest.mark.parametrize("jump_s", [-3.0, 40.0])
def test_backward_and_forward_clock_jumps(tmp_path: Path, jump_s: float) -> None:
    path = tmp_path / "jump.bag"
    rec = recording(120)
    write_robot_bag(path, rec, "ros1", Untidiness(out_of_order_rate=0.05, clock_jump_s=jump_s), seed=3)
    session, report = read_rosbag(path)
    assert [round(size, 6) for _, size in report.clock_jumps] == [jump_s]
    assert np.array_equal(session.stamps_ns, rec.stamps_ns) and session.tracked.all()


def test_recorder_clock_jump_leaves_stamps_alone() -> None:
    stamps = np.arange(100, dtype=np.int64) * PERIOD_NS
    log = stamps + 3_000_000
    log[60:] += 7_000_000_000  # the recording computer's clock jumped
    corrected, jumps, recorder = correct_clock_jumps(stamps, log, 1_000_000_000)
    assert np.array_equal(corrected, stamps) and jumps == [] and recorder == 1


def test_nominal_rate_is_the_median_step(tmp_path: Path) -> None:
    path = tmp_path / "slow.bag"
    rec = recording(60)
    rec.stamps_ns = rec.stamps_ns[0] + np.arange(60, dtype=np.int64) * 66_666_667  # 15 Hz
    write_robot_bag(path, rec, "ros1", Untidiness(tracker_loss_frames=5))
    session, report = read_rosbag(path)
    assert report.rate_hz == pytest.approx(15.0, abs=1e-3)
    assert report.gaps == [(31, 5)] and session.n_frames == 60
