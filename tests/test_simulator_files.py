"""The simulator's files: the exact CAD-120 layout and formats, determinism, depth images, CLI."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from pipeline.cli import main
from schemas.vocab import JOINT_INDEX, SUB_ACTIVITIES
from stages.geometry import openni_mm_to_pixel, pixel_to_openni_mm
from stages.ingest.simulate import (
    MARKER_NAME,
    DepthRenderer,
    SimulationConfig,
    simulate_cad120,
    simulate_video,
    video_id_for,
    write_video,
)
from stages.ingest.simulate.cad120_writer import png_bytes, write_png_depth

TINY = {"subjects": (1, 3), "activities": ("picking_objects", "taking_food"), "videos_per_activity": 1, "depth": False}


@pytest.fixture(scope="module")
def tiny_corpus(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("sim") / "cad120"
    simulate_cad120(out, SimulationConfig(**TINY))
    return out


def _files(root: Path) -> dict[str, bytes]:
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}


def test_layout_and_marker(tiny_corpus):
    for subject in (1, 3):
        for activity in ("picking_objects", "taking_food"):
            folder = tiny_corpus / f"Subject{subject}_annotations" / activity
            names = {p.name for p in folder.iterdir()}
            assert {"activityLabel.txt", "labeling.txt"} <= names
            vid = (folder / "activityLabel.txt").read_text().split(",")[0]
            assert {f"{vid}.txt", f"{vid}_obj1.txt", f"{vid}_globalTransform.txt"} <= names
    marker = (tiny_corpus / MARKER_NAME).read_text()
    assert "SIMULATED" in marker and "seed = 0" in marker
    assert not (tiny_corpus / "Subject1_rgbd_images").exists()


def test_activity_label_and_labeling_formats(tiny_corpus):
    folder = tiny_corpus / "Subject3_annotations" / "taking_food"
    (line,) = (folder / "activityLabel.txt").read_text().splitlines()
    tokens = line.split(",")
    assert tokens[-1] == "" and tokens[2] == "subject3" and tokens[1] == "taking_food"
    assert tokens[3].startswith("1:") and ":" in tokens[4]
    picking = (tiny_corpus / "Subject1_annotations" / "picking_objects" / "activityLabel.txt").read_text()
    assert picking.split(",")[1] == "picking"
    rows = [r.split(",") for r in (folder / "labeling.txt").read_text().splitlines()]
    assert all(len(r) == 4 + 2 and r[-1] != "" for r in rows)  # two objects, no trailing comma
    assert all(r[0] == tokens[0] and r[3] in SUB_ACTIVITIES for r in rows)
    assert all(int(a[2]) + 1 == int(b[1]) for a, b in zip(rows, rows[1:]))


def test_skeleton_and_object_file_formats(tiny_corpus):
    folder = tiny_corpus / "Subject1_annotations" / "taking_food"
    vid = (folder / "activityLabel.txt").read_text().split(",")[0]
    lines = (folder / f"{vid}.txt").read_text().splitlines()
    assert lines[-1] == "END"
    frames = [line.split(",") for line in lines[:-1]]
    assert all(len(t) == 172 and t[-1] == "" for t in frames)
    assert [int(t[0]) for t in frames] == list(range(1, len(frames) + 1))
    first = frames[0]
    for j in range(11):  # orientation confidence and position confidence are integers
        base = 1 + 14 * j
        assert first[base + 9].isdigit() and first[base + 13].isdigit()
        r = np.array([float(x) for x in first[base : base + 9]]).reshape(3, 3)
        assert np.allclose(r @ r.T, np.eye(3), atol=1e-4)
    for j in range(4):
        assert first[155 + 4 * j + 3].isdigit()
    for k in (1, 2):
        obj = (folder / f"{vid}_obj{k}.txt").read_text().splitlines()
        assert obj[-1] == "END" and len(obj) == len(lines)
        values = [line.rstrip(",").split(",") for line in obj[:-1]]
        assert all(len(v) == 12 and v[1] == str(k) for v in values)
        assert all(v[2].lstrip("-").isdigit() for v in values)
    transform = [
        [float(x) for x in row.split(",")] for row in (folder / f"{vid}_globalTransform.txt").read_text().splitlines()
    ]
    g = np.array(transform)
    assert g.shape == (4, 4) and np.allclose(g[:3, :3] @ g[:3, :3].T, np.eye(3), atol=1e-5)


def test_files_hold_the_simulated_truth(tiny_corpus):
    config = SimulationConfig(**TINY)
    v = simulate_video(config, 1, "taking_food", 0)
    folder = tiny_corpus / "Subject1_annotations" / "taking_food"
    rows = [line.split(",")[:-1] for line in (folder / f"{v.video_id}.txt").read_text().splitlines()[:-1]]
    values = np.array(rows, dtype=float)
    head = values[:, 1 + 14 * JOINT_INDEX["HEAD"] + 10 : 1 + 14 * JOINT_INDEX["HEAD"] + 13]
    assert np.array_equal(head, v.noisy_joints_mm[:, JOINT_INDEX["HEAD"]])
    right_hand = values[:, 155 + 4 : 155 + 7]
    assert np.array_equal(right_hand, v.noisy_joints_mm[:, JOINT_INDEX["RIGHT_HAND"]])
    obj = np.array(
        [line.rstrip(",").split(",") for line in (folder / f"{v.video_id}_obj2.txt").read_text().splitlines()[:-1]],
        float,
    )
    assert np.array_equal(obj[:, 2:6], v.tracked_boxes[:, 1])
    labels = (folder / "labeling.txt").read_text().splitlines()
    assert [tuple(r.split(",")[1:4]) for r in labels] == [
        (str(s.start_frame), str(s.end_frame), s.sub_activity) for s in v.segments
    ]


def test_same_seed_same_bytes_other_seed_differs(tiny_corpus, tmp_path):
    again = tmp_path / "again"
    simulate_cad120(again, SimulationConfig(**TINY), jobs=2)
    assert _files(again) == _files(tiny_corpus)
    other = tmp_path / "other"
    simulate_cad120(other, SimulationConfig(**{**TINY, "seed": 1}))
    a, b = _files(tiny_corpus), _files(other)
    assert a.keys() != b.keys() or any(a[k] != b[k] for k in a)


def test_a_video_does_not_depend_on_the_rest_of_the_corpus():
    small = simulate_video(SimulationConfig(subjects=(1,), videos_per_activity=1), 1, "stacking_objects", 0)
    big = simulate_video(SimulationConfig(), 1, "stacking_objects", 0)
    assert small.video_id == big.video_id
    assert np.array_equal(small.noisy_joints_mm, big.noisy_joints_mm)
    assert np.array_equal(small.tracked_boxes, big.tracked_boxes)


def test_video_ids_keep_ten_digits_and_can_start_with_zero():
    ids = [
        video_id_for(seed, s, a, i)
        for seed in range(3)
        for s in (1, 3, 4, 5)
        for a in ("making_cereal", "having_meal")
        for i in range(3)
    ]
    assert all(len(i) == 10 and i.isdigit() for i in ids)
    assert len(set(ids)) == len(ids)
    assert any(i.startswith("0") for i in ids)


def test_depth_images_show_the_scene_deterministically():
    config = SimulationConfig()
    v = simulate_video(config, 4, "making_cereal", 1)
    renderer = DepthRenderer(v, config)
    frames = [0, v.n_frames // 2, v.n_frames - 1]
    depth = [renderer.render(f) for f in frames]
    again = DepthRenderer(simulate_video(config, 4, "making_cereal", 1), config)
    for f, d in zip(frames, depth):
        assert d.dtype == np.uint16 and d.shape == (480, 640)
        assert np.array_equal(d, again.render(f))
        assert (d == 0).any() and 500 < np.median(d[d > 0]) < 4500
    # A pixel on the true head sees the head's surface, a few cm before its centre.
    f = frames[1]
    head = v.true_joints_mm[f, JOINT_INDEX["HEAD"]]
    u, w = openni_mm_to_pixel(head)
    values = depth[1][int(round(w)) - 2 : int(round(w)) + 3, int(round(u)) - 2 : int(round(u)) + 3]
    surface = np.median(values[values > 0])
    assert 0 < head[2] - surface < 150
    # Lifting the depth at the centre of an unoccluded object's box lands on that object.
    k = 0  # the bowl stays on the table
    box = v.true_boxes[f, k]
    cu, cv = (box[0] + box[2]) / 2, (box[1] + box[3]) / 2
    d = float(depth[1][int(cv), int(cu)])
    point = pixel_to_openni_mm(cu, cv, d)
    assert np.linalg.norm(point - v.true_object_centroids_mm[f, k]) < 0.7 * np.linalg.norm(v.object_sizes_mm[k])
    assert len(png_bytes(depth[0], 1)) < 100_000  # quantised depth compresses well even at zlib level 1


def test_png_values_are_millimetres_and_pillow_reads_them(tmp_path):
    from PIL import Image

    depth = np.random.default_rng(0).integers(0, 65536, (5, 7)).astype(np.uint16)
    depth[0, :3] = [0, 1234, 65535]
    path = tmp_path / "Depth_1.png"
    write_png_depth(path, depth, 1)
    with Image.open(path) as image:
        assert image.mode.startswith("I;16") and image.size == (7, 5)
        assert np.array_equal(np.asarray(image), depth)


def test_command_line_writes_a_labelled_simulated_corpus(tmp_path, capsys):
    out = tmp_path / "corpus"
    code = main(
        [
            "simulate",
            "cad120",
            str(out),
            "--subjects",
            "5",
            "--activities",
            "arranging,having_meal",
            "--videos-per-activity",
            "1",
            "--seed",
            "3",
            "--no-depth",
        ]
    )
    captured = capsys.readouterr()
    assert code == 0
    assert "SIMULATED" in captured.err and "simulated 2 videos" in captured.out
    assert (out / "Subject5_annotations" / "arranging_objects" / "labeling.txt").is_file()
    assert (out / MARKER_NAME).is_file()


@pytest.mark.parametrize(
    "argv",
    [
        ["--activities", "juggling"],
        ["--activities", "taking"],
        ["--subjects", "0"],
        ["--videos-per-activity", "0"],
        ["--seed", "x"],
    ],
)
def test_command_line_usage_errors(tmp_path, capsys, argv):
    with pytest.raises(SystemExit) as exc:
        code = main(["simulate", "cad120", str(tmp_path / "x"), *argv, "--no-depth"])
        raise SystemExit(code)
    assert exc.value.code == 2
    assert "atcrf" in capsys.readouterr().err
    assert not (tmp_path / "x").exists()


def test_same_seed_same_bytes_with_depth(tmp_path):
    from PIL import Image

    config = SimulationConfig(subjects=(1,), activities=("picking_objects",), videos_per_activity=1)
    (written,) = simulate_cad120(tmp_path, config)
    before = _files(tmp_path)
    assert sum(k.endswith(".png") for k in before) == written.n_frames
    # The same video simulated and written again, over the first: the same bytes, its depth
    # folder replaced whole (nothing left beside it).
    video = simulate_video(config, 1, "picking_objects", 0)
    write_video(tmp_path, video, config)
    assert _files(tmp_path) == before
    assert [p.name for p in written.depth_dir.parent.iterdir()] == [written.depth_dir.name]
    renderer = DepthRenderer(video, config)
    for f in (0, video.n_frames // 2, video.n_frames - 1):
        with Image.open(written.depth_dir / f"Depth_{f + 1}.png") as image:
            assert image.mode.startswith("I;16") and np.array_equal(np.asarray(image), renderer.render(f))
    other = simulate_video(SimulationConfig(seed=1), 1, "picking_objects", 0)
    assert not np.array_equal(DepthRenderer(other, config).render(0), renderer.render(0))


def test_depth_layer_changes_nothing_and_frames_render_in_any_order():
    """Objects at rest drawn once into the layer give the very images that drawing every object
    in every frame gives, whatever order the frames are rendered in."""
    config = SimulationConfig()
    v = simulate_video(config, 1, "microwaving_food", 0)  # a box carried, a door opened and shut
    layered = DepthRenderer(v, config)
    assert layered.body_resting.any() and not layered.body_resting.all()
    frames = list(range(0, v.n_frames, 8))
    images = {f: layered.render(f) for f in frames}
    everything = DepthRenderer(v, config)
    everything.body_resting[:] = False
    everything.layer_key[:] = 0
    for f in reversed(frames):
        assert np.array_equal(everything.render(f), images[f]), f
        assert np.array_equal(layered.render(f), images[f]), f
    # Only pixels on depth edges go missing, about the configured share of them.
    clean_renderer = DepthRenderer(v, replace(config, depth_edge_dropout=0.0))
    clean = clean_renderer.render(frames[-1])
    edges = clean_renderer._depth_edges(clean)
    assert np.array_equal(images[frames[-1]][~edges], clean[~edges])
    assert abs(np.mean(images[frames[-1]][edges & (clean > 0)] == 0) - config.depth_edge_dropout) < 0.05


def test_rewriting_replaces_an_earlier_corpus_and_refuses_foreign_folders(tmp_path, capsys):
    out = tmp_path / "corpus"
    simulate_cad120(
        out, SimulationConfig(subjects=(1,), activities=("picking_objects",), videos_per_activity=2, depth=False)
    )
    simulate_cad120(
        out, SimulationConfig(subjects=(1,), activities=("picking_objects",), videos_per_activity=1, depth=False)
    )
    folder = out / "Subject1_annotations" / "picking_objects"
    assert len(list(folder.glob("??????????.txt"))) == 1
    foreign = tmp_path / "foreign"
    foreign.mkdir()
    (foreign / "notes.txt").write_text("mine")
    assert main(["simulate", "cad120", str(foreign), "--subjects", "1", "--activities", "picking", "--no-depth"]) == 2
    assert "SIMULATED.txt" in capsys.readouterr().err and (foreign / "notes.txt").read_text() == "mine"
