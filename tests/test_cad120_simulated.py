"""The converter on the simulator's corpus: an exact round trip of the text files (fast), objects
lifted to within 5 cm of the hand that holds them and a wrong depth scale reported (slow).

For the depth tests, depth is rendered only for every other frame in which some object is held
(rendering is the slow part); the converter leaves the other frames' objects without 3D position.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from pipeline.cli import main
from schemas import messages as m
from stages.ingest.simulate import DepthRenderer, SimulationConfig, simulate_cad120, simulate_video
from stages.ingest.simulate.cad120_writer import depth_folder, write_png_depth

CONFIG = SimulationConfig(subjects=(1, 3), activities=("picking_objects",), videos_per_activity=1, seed=11, depth=False)
TASKS = [(s, a) for s in CONFIG.subjects for a in CONFIG.activities]
# Held objects of every type: upright ones (cup, box, milk, medicine box) and flat ones (book,
# plate, bowl, cloth, remote).
DEPTH_CONFIG = SimulationConfig(
    subjects=(1, 3),
    activities=(
        "arranging_objects",
        "taking_medicine",
        "making_cereal",
        "stacking_objects",
        "unstacking_objects",
        "cleaning_objects",
        "picking_objects",
    ),
    videos_per_activity=1,
    seed=11,
    depth=False,
)


@pytest.fixture(scope="module")
def corpus(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict]:
    """A small simulated corpus without depth and each video's truth, by video id."""
    root = tmp_path_factory.mktemp("simulated")
    simulate_cad120(root, CONFIG)
    return root, {v.video_id: v for v in (simulate_video(CONFIG, s, a, 0) for s, a in TASKS)}


@pytest.fixture(scope="module")
def converted(corpus, tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("converted")
    assert main(["convert", "cad120", str(corpus[0]), "--out", str(out)]) == 0
    return out


@pytest.fixture(scope="module")
def depth_corpus(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict, dict]:
    """A simulated corpus with depth on every other held frame, each video's truth, and the
    rendered depth images by (video id, frame position)."""
    root = tmp_path_factory.mktemp("simulated-depth")
    simulate_cad120(root, DEPTH_CONFIG)
    truths, depths = {}, {}
    for subject in DEPTH_CONFIG.subjects:
        for activity in DEPTH_CONFIG.activities:
            video = simulate_video(DEPTH_CONFIG, subject, activity, 0)
            renderer = DepthRenderer(video, DEPTH_CONFIG)
            folder = depth_folder(root, subject, activity, video.video_id)
            for f in np.flatnonzero((video.held_by >= 0).any(axis=1))[::2]:
                depths[video.video_id, int(f)] = renderer.render(int(f))
                write_png_depth(
                    folder / f"Depth_{f + 1}.png", depths[video.video_id, int(f)], DEPTH_CONFIG.png_compress_level
                )
            truths[video.video_id] = video
    return root, truths, depths


def read_messages(path: Path) -> dict[str, list]:
    """Every message of an MCAP, decoded by rosbags through the schema typestore."""
    from rosbags.highlevel import AnyReader

    topics: dict[str, list] = {}
    with AnyReader([path], default_typestore=m.typestore()) as reader:
        for connection, _, raw in reader.messages():
            topics.setdefault(connection.topic, []).append(m.deserialize(raw, connection.msgtype))
    return topics


def text_rows(path: Path) -> list[list[str]]:
    lines = path.read_text().splitlines()
    assert lines[-1] == "END"
    return [line.rstrip(",").split(",") for line in lines[:-1]]


def expected_positions_m(row: list[str]) -> np.ndarray:
    """The 15 joint positions of a skeleton line, OpenNI mm -> canonical m (x=z, y=-x, z=y)."""
    values = [float(t) for t in row]
    openni = [values[1 + 14 * j + 10 : 1 + 14 * j + 13] for j in range(11)]
    openni += [values[155 + 4 * j : 155 + 4 * j + 3] for j in range(4)]
    x, y, z = np.array(openni).T
    return np.stack([z, -x, y], axis=-1) / 1000.0


@pytest.mark.parametrize("subject,activity", TASKS)
def test_round_trip_equals_the_text_files(corpus, converted, subject: int, activity: str) -> None:
    root, truths = corpus
    (video_id,) = [v for v, t in truths.items() if (t.subject, t.activity) == (subject, activity)]
    folder = root / f"Subject{subject}_annotations" / activity
    topics = read_messages(converted / f"Subject{subject}" / activity / f"{video_id}.mcap")
    info = topics["/session"][0]
    assert (info.session_id, info.subject, info.activity, info.source, info.simulated) == (
        video_id,
        f"Subject{subject}",
        activity,
        "simulated-cad120",
        True,
    )

    skeleton = text_rows(folder / f"{video_id}.txt")
    assert [s.frame for s in topics["/skeleton"]] == [int(r[0]) for r in skeleton]
    got = np.array([np.asarray(s.positions).reshape(15, 3) for s in topics["/skeleton"]])
    assert np.abs(got - np.array([expected_positions_m(r) for r in skeleton])).max() < 1e-6
    stamps = [s.header.stamp.sec * 10**9 + s.header.stamp.nanosec for s in topics["/skeleton"]]
    assert stamps == [round((int(r[0]) - 1) * 1e9 / 14) for r in skeleton]

    labels = [
        line.split(",") for line in (folder / "labeling.txt").read_text().splitlines() if line.startswith(video_id)
    ]
    segments = topics["/labels/ground_truth"][0].segments
    assert [(s.start_frame, s.end_frame, s.sub_activity, list(s.affordances)) for s in segments] == [
        (int(r[1]), int(r[2]), r[3], r[4:]) for r in labels
    ]

    for k, object_id in enumerate(info.object_ids):
        rows = text_rows(folder / f"{video_id}_obj{object_id}.txt")
        boxes = np.array([np.asarray(o.boxes).reshape(-1, 4)[k] for o in topics["/objects"]])
        assert np.array_equal(boxes, np.array([[float(t) for t in r[2:6]] for r in rows]))


def visible(depth_mm: np.ndarray, box: np.ndarray, centroid_z: float, size: float) -> bool:
    """Whether the object shows in its true box (not hidden behind something nearer)."""
    x0, y0 = np.floor(np.maximum(box[:2], 0)).astype(int)
    x1, y1 = np.ceil(np.minimum(box[2:], [640, 480])).astype(int)
    crop = depth_mm[y0:y1, x0:x1]
    return crop.size > 0 and np.mean(np.abs(crop - centroid_z) < 0.75 * size) > 0.3


@pytest.mark.slow
def test_held_objects_lie_within_5_cm_of_the_hand(depth_corpus) -> None:
    """Issue 2's criterion over the frames with a depth image where a hand holds an object, its
    box is valid, the tracker is not failing and the object shows in its box: >= 90% have a
    centroid within 5 cm of the true hand joint (a frame without a centroid counts as a miss;
    measured 0.928). Where the object is hidden behind something nearer (a cloth wiping inside
    the microwave, behind its wall) the converter reports no centroid rather than the wall's
    (measured: none of 69 frames). Over all these held frames, hidden ones included, the share is
    0.867: the hidden cloth and a remote held broadside at eye level (bench/held_objects.py)."""
    from stages.geometry import canonical_to_openni_mm
    from stages.ingest.cad120 import find_videos, read_video

    root, truths, depths = depth_corpus
    near, lifted_hidden = [], []
    for ref in find_videos(root):
        truth = truths[ref.video_id]
        session, _ = read_video(ref)
        centroids = canonical_to_openni_mm(session.object_centroids)
        counted = (truth.held_by >= 0) & ((session.object_flags & m.FLAG_BOX_VALID) > 0) & ~truth.tracker_failed
        for f, k in np.argwhere(counted):
            if (ref.video_id, int(f)) not in depths:
                continue
            if visible(
                depths[ref.video_id, int(f)],
                truth.true_boxes[f, k],
                truth.true_object_centroids_mm[f, k, 2],
                truth.object_sizes_mm[k].max(),
            ):
                hand = truth.true_joints_mm[f, 11 if truth.held_by[f, k] == 0 else 12]
                near.append(bool(np.linalg.norm(centroids[f, k] - hand) < 50.0))
            else:
                lifted_hidden.append(bool(session.object_flags[f, k] & m.FLAG_CENTROID))
    assert len(near) > 900 and len(lifted_hidden) > 50
    assert np.mean(near) >= 0.9, f"{sum(near)} of {len(near)} frames showing the held object"
    assert np.mean(lifted_hidden) <= 0.1, f"a centroid in {sum(lifted_hidden)} of {len(lifted_hidden)} frames hiding it"


@pytest.mark.slow
def test_wrong_depth_scale_is_reported_on_simulated_data(
    depth_corpus, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    root, truths, _ = depth_corpus
    assert main(["convert", "cad120", str(root), "--out", str(tmp_path), "--depth-scale", "12.5"]) == 1
    lines = capsys.readouterr().err.splitlines()
    assert len(lines) == len(truths)
    assert all("depth scale 12.5 looks wrong" in line for line in lines), lines
    suggested = [float(line.split("suggests about ")[1].split()[0]) for line in lines]
    assert all(1 / 1.25 < x < 1.25 for x in suggested), suggested
