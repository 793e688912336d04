"""Simulated robot logs: the scripted world of stages.ingest.simulate, recorded as a robot would.

A simulated video (CAD-120's 14 Hz, OpenNI millimetres) becomes a RobotRecording at the robot's
Kinect rate (30 Hz): the tracker's noisy joints and the objects' centroids are resampled in time
(linear between the source frames: the same motion, seen more often), orientations and tracker
failures are taken from the latest source frame, and segments keep their times. Then:
- joints: openni_tracker's frame (stages.ingest.openni_tf), orientations as it publishes them;
- objects: true centroids and the axis-aligned extents of the rotated object boxes in the
  canonical frame; an object the tracker has lost (the video's tracker failures) is not detected;
- labels: the video's segments as simulated ground truth (their own topic; see robot_bag_writer);
- instructions (a scenario's, stages.ingest.robot_scenarios): on /instructions.
Deterministic for a seed; every log is flagged as simulated.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from schemas.vocab import ACTIVITIES, N_JOINTS, N_ORIENTED_JOINTS, SUBJECTS
from stages.geometry import openni_mm_to_canonical
from stages.ingest.openni_tf import OPENNI_TO_CANONICAL, openni_rotation_to_tf
from stages.ingest.robot_bag_writer import BagFormat, Injected, RobotRecording, Untidiness, write_robot_bag
from stages.resample import segments_over
from stages.session import Labeling

ROBOT_RATE_HZ = 30.0
CLOCK_START_NS = 1_700_000_000_000_000_000  # the robot clock of the first log (fixed: same bytes per seed)
BETWEEN_LOGS_S = 60.0  # the robot's clock advances this much between two logs
FIRST_PERFORMANCE = 1000


@dataclass(frozen=True)
class SimulatedLog:
    path: Path
    subject: int
    activity: str
    frames: int
    injected: Injected
    instructions: int = 0


def performance_index(n: int, scenario: str | None) -> int:
    """The world's video index robot log n performs: FIRST_PERFORMANCE + n // 10 (of a scenario:
    FIRST_PERFORMANCE + n, as its tasks' period is not 10 and a (subject, activity) pair would
    otherwise repeat a performance). No simulated CAD-120 corpus of the same seed holds it (those
    are videos 0..videos_per_activity - 1), so a model trained on such a corpus is never scored
    on a video it was trained on, and no two logs are the same performance."""
    return FIRST_PERFORMANCE + (n if scenario is not None else n // len(ACTIVITIES))


def _resample_index(n_source: int, source_hz: float, rate_hz: float) -> tuple[np.ndarray, np.ndarray]:
    """For each robot frame: the source frame before it (0-based) and the fraction towards the next."""
    duration = (n_source - 1) / source_hz
    t = np.arange(int(np.floor(duration * rate_hz)) + 1) / rate_hz
    position = np.minimum(t * source_hz, n_source - 1)
    before = np.minimum(np.floor(position).astype(np.int64), n_source - 1)
    return before, position - before


def _lerp(values: np.ndarray, before: np.ndarray, fraction: np.ndarray) -> np.ndarray:
    after = np.minimum(before + 1, len(values) - 1)
    w = fraction.reshape(-1, *([1] * (values.ndim - 1)))
    return values[before] * (1 - w) + values[after] * w


def recording_from_video(
    video, session_id: str, source_hz: float, start_ns: int, rate_hz: float = ROBOT_RATE_HZ
) -> RobotRecording:
    """What the robot records of a SimulatedVideo (stages.ingest.simulate), at `rate_hz`."""
    before, fraction = _resample_index(video.n_frames, source_hz, rate_hz)
    n = len(before)
    rotations = np.broadcast_to(np.eye(3), (n, N_JOINTS, 3, 3)).copy()
    source_rotations = video.orientations.reshape(video.n_frames, N_ORIENTED_JOINTS, 3, 3)
    rotations[:, :N_ORIENTED_JOINTS] = openni_rotation_to_tf(source_rotations[before])
    centroids = openni_mm_to_canonical(_lerp(video.true_object_centroids_mm, before, fraction))
    centroids[video.tracker_failed[before]] = np.nan
    in_canonical = np.abs(OPENNI_TO_CANONICAL @ video.object_rotations[before])  # (n, K, 3, 3)
    extents = np.einsum("nkij,kj->nki", in_canonical, video.object_sizes_mm) / 1000.0
    labels = Labeling(
        method="ground_truth",
        segmentation="ground_truth",
        activity=video.activity,
        object_ids=tuple(video.object_ids),
        segments=segments_over(video.segments, before + 1),  # each over the robot frames whose source frame it covers
    )
    return RobotRecording(
        session_id=session_id,
        stamps_ns=start_ns + np.rint(np.arange(n) * 1e9 / rate_hz).astype(np.int64),
        joint_positions=openni_mm_to_canonical(_lerp(video.noisy_joints_mm, before, fraction)),
        joint_rotations=rotations,
        object_ids=tuple(video.object_ids),
        object_types=tuple(video.object_types),
        object_centroids=centroids,
        object_extents=extents,
        ground_truth=labels,
    )


def simulate_robot_logs(
    out: Path,
    fmt: BagFormat = "ros1",
    sessions: int = 1,
    seed: int = 0,
    untidiness_rate: float = 0.01,
    progress=None,
    scenario: str | None = None,
) -> list[SimulatedLog]:
    """Write `sessions` simulated robot logs into `out`: OUT/robot_<n>_<activity>.bag (ROS1) or
    OUT/robot_<n>_<activity>/ (ROS 2, MCAP storage). Session n performs activity n mod 10 by
    subject n mod 4 (CAD-120's subjects and styles), the same scripted activities as the CAD-120
    simulator's, in other performances (performance_index). With a `scenario`
    (stages.ingest.robot_scenarios) the activities are the scenario's tasks, each log carries its
    instructions, and the log's clock does not jump (an instruction's stamp then maps onto the
    session's frames as recorded)."""
    from stages.ingest.robot_scenarios import door_variant, scenario_instructions, scenario_subject, scenario_tasks
    from stages.ingest.simulate import SimulationConfig, simulate_video

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    config = SimulationConfig(seed=seed, depth=False)
    untidiness = Untidiness.every_kind(untidiness_rate) if untidiness_rate > 0 else Untidiness()
    tasks: list[tuple[str | None, str]] = [(None, ACTIVITIES[n % len(ACTIVITIES)]) for n in range(sessions)]
    if scenario is not None:
        tasks = list(scenario_tasks(scenario, sessions))
        untidiness = replace(untidiness, clock_jump_s=0.0)
    logs: list[SimulatedLog] = []
    start_ns = CLOCK_START_NS
    for n, (kind, activity) in enumerate(tasks):
        subject = SUBJECTS[n % len(SUBJECTS)] if scenario is None else scenario_subject(scenario, n, SUBJECTS)
        video = simulate_video(
            config, subject, activity, performance_index(n, scenario), **door_variant(kind, activity)
        )
        name = f"robot_{n:03d}_{activity}"
        recording = recording_from_video(video, name, config.rate_hz, start_ns)
        if kind is not None:
            rng = np.random.default_rng([seed, n, 17])
            recording = replace(recording, instructions=scenario_instructions(recording, kind, rng))
        path = out / (f"{name}.bag" if fmt == "ros1" else name)
        injected = write_robot_bag(path, recording, fmt, untidiness, seed=seed * 100_003 + n)
        logs.append(
            SimulatedLog(path, subject, activity, len(recording.stamps_ns), injected, len(recording.instructions))
        )
        start_ns = int(recording.stamps_ns[-1]) + int(BETWEEN_LOGS_S * 1e9)
        if progress:
            progress(n + 1, sessions)
    return logs
