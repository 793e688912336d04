"""Objects lifted to 3D from Depth_<f>.png, and the depth-scale check against the hand."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from cad120_files import CUBE_MM, N_FRAMES, VIDEO_ID, write_rawtext, write_video

from pipeline.cli import main
from schemas import messages as m
from stages.errors import InputError
from stages.geometry import canonical_to_openni_mm, openni_mm_to_pixel
from stages.ingest.cad120 import find_videos, read_video, source_files
from stages.ingest.depth_lift import (
    TYPICAL_FOOTPRINT_MM,
    check_depth_scale,
    clip_box,
    flat_objects,
    footprint_depth,
    lift_box,
    lift_frame,
)


def test_centroids_and_extents_of_cubes_before_a_wall(tmp_path: Path) -> None:
    written = write_video(tmp_path, depth=True)
    session, warnings = read_video(find_videos(tmp_path)[0])
    assert session.info.has_depth
    assert (session.object_flags == m.FLAG_BOX_VALID | m.FLAG_CENTROID | m.FLAG_EXTENT).all()
    error = np.linalg.norm(canonical_to_openni_mm(session.object_centroids) - written.object_centres_mm, axis=-1)
    assert error.max() < 12.0  # mm, for 8 cm cubes whose boxes hold a margin of wall
    assert np.allclose(session.object_extents, CUBE_MM / 1000, atol=0.012)
    assert any("depth scale 1 checked" in w for w in warnings)


def test_the_surface_in_the_middle_of_the_box_is_the_object() -> None:
    depth = np.full((480, 640), 6000, dtype=np.uint16)  # raw units of 0.5 mm
    depth[200:240, 300:340] = 3000  # the object's front face
    depth[200:204, 300:306] = 1800  # a few pixels of something nearer (a finger)
    depth[190:250, 290:296] = 2000  # an occluder at the side of the box (a door)
    depth[230:240, 330:340] = 0  # no reading
    lifted = lift_box(depth, clip_box(np.array([290.0, 190.0, 350.0, 250.0]), depth.shape), scale=0.5)
    u, v = openni_mm_to_pixel(lifted.centroid_mm)
    assert abs(u - 319.5) < 1.5 and abs(v - 219.5) < 1.5
    width = 40 * 1500 / (640 / 1.1147)
    assert lifted.centroid_mm[2] == pytest.approx(1500 + width / 2, abs=5)  # as deep as wide
    assert lifted.extent_mm[:2] == pytest.approx([width, width], rel=0.05)


def test_suggested_scale_recovers_a_known_factor() -> None:
    rng = np.random.default_rng(3)
    hands = rng.uniform([-400, -300, 1800], [400, 300, 2600], size=(60, 2, 3))
    held = hands[:, 1] + rng.normal(scale=20, size=(60, 3))
    check = check_depth_scale(held[:, None] / 12.5, hands, np.ones((60, 1), bool), 1.0)
    assert (check.suggested, check.basis) == (pytest.approx(12.5, rel=0.05), "held")
    assert check.distance_mm > 1000


def test_held_boxes_that_slid_off_the_object_do_not_blame_the_scale() -> None:
    """Found at 1000 simulated sessions: a tracker drift over most of a held segment put the box
    on the floor, and the check called a right scale wrong. No scale brings those to the hand, so
    the check falls back to the frames whose viewing rays pass closest to a hand."""
    rng = np.random.default_rng(3)
    hands = rng.uniform([-400, -300, 1800], [400, 300, 2600], size=(60, 2, 3))
    centroids = hands[:, 1] + rng.normal(scale=20, size=(60, 3))
    centroids[:40] = rng.uniform([-400, -1100, 3000], [400, -1000, 4000], size=(40, 3))  # the floor behind
    check = check_depth_scale(centroids[:, None], hands, np.ones((60, 1), bool), 1.0)
    assert (check.suggested, check.basis) == (pytest.approx(1.0, rel=0.05), "closest")
    scaled = check_depth_scale(centroids[40:, None] / 12.5, hands[40:], np.ones((20, 1), bool), 1.0)
    assert scaled.suggested == pytest.approx(12.5, rel=0.05)  # frames on the object still find a wrong scale


def test_missing_depth_frames_leave_those_objects_unknown(tmp_path: Path) -> None:
    write_video(tmp_path, depth=True)
    (ref,) = find_videos(tmp_path)
    for f in (3, 4):
        (ref.depth_dir / f"Depth_{f}.png").unlink()
    session, warnings = read_video(ref)
    assert np.isnan(session.object_centroids[2:4]).all() and np.isfinite(session.object_centroids[4:]).all()
    assert not (session.object_flags[2:4] & m.FLAG_CENTROID).any()
    assert any(f"no Depth_<f>.png for 2 of {N_FRAMES} frames" in w for w in warnings)


def test_wrong_depth_scale_is_reported(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    write_video(tmp_path / "in", depth=True, depth_scale=1 / 12.5)  # PNG units of 0.08 mm
    out = tmp_path / "out"
    assert main(["convert", "cad120", str(tmp_path / "in"), "--out", str(out)]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1
    assert err.startswith(
        f"{tmp_path / 'in'}/Subject1_rgbd_images/making_cereal/{VIDEO_ID}: depth scale 1 looks wrong:"
    )
    assert "suggests about 0.08" in err
    assert main(["convert", "cad120", str(tmp_path / "in"), "--out", str(out), "--depth-scale", "0.08"]) == 0


def test_wrong_depth_scale_is_found_without_labels(tmp_path: Path) -> None:
    """Without labeling.txt the check uses the frames whose viewing rays pass closest to a hand."""
    written = write_video(tmp_path, depth=True)
    written.labeling.unlink()
    (ref,) = find_videos(tmp_path)
    session, warnings = read_video(ref, depth_scale=4.0)
    (problem,) = session.extra["problems"]
    assert "depth scale 4 looks wrong: objects in the frames they come closest to a hand" in problem
    assert float(problem.split("suggests about ")[1].split()[0]) == pytest.approx(1.0, rel=0.1)
    _, warnings = read_video(ref)
    assert any("depth scale 1 checked" in w for w in warnings)


def test_raw_text_depth_gives_the_png_result(tmp_path: Path) -> None:
    with_png = write_video(tmp_path / "png", depth=True)
    from_png, _ = read_video(find_videos(tmp_path / "png")[0])
    written = write_video(tmp_path / "raw")
    path = write_rawtext(tmp_path / "raw", written, frames=3)
    (ref,) = find_videos(tmp_path / "raw")
    assert ref.depth_rawtext == path and source_files(ref)[-1] == path
    session, warnings = read_video(ref, depth_scale=12.5)  # the raw text is millimetres: no scale
    assert np.array_equal(session.object_centroids[:3], from_png.object_centroids[:3])
    assert np.isnan(session.object_centroids[3:]).all() and session.info.has_depth
    assert any("depth in millimetres from the raw text" in w for w in warnings)
    assert with_png.video_id == written.video_id


def test_bad_raw_text_line_is_reported(tmp_path: Path) -> None:
    written = write_video(tmp_path)
    path = write_rawtext(tmp_path, written, frames=2)
    lines = path.read_text().splitlines()
    lines[1] = lines[1][: len(lines[1]) // 2]
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(
        InputError, match=r"_rgbd.txt:2: \d+ values \(expected per line the frame number, then 640 x 480 x 4"
    ):
        read_video(find_videos(tmp_path)[0])


def test_a_flat_object_held_level_is_centred_on_its_top_face() -> None:
    """A plate seen obliquely: its top face runs 25 cm back from the front edge (up the image)
    and the hand hides its middle; the centroid lies halfway back, not at the front edge."""
    depth = np.full((480, 640), 3500, dtype=np.uint16)
    rows = np.arange(200, 240)
    depth[200:240, 280:360] = np.linspace(2050, 1800, rows.size).round().astype(np.uint16)[:, None]
    depth[210:230, 305:335] = 1890  # the hand on top of it
    lifted = lift_box(depth, clip_box(np.array([280.0, 200.0, 359.0, 239.0]), depth.shape), scale=1.0, flat=True)
    assert lifted.centroid_mm[2] == pytest.approx(1925, abs=25)


def test_a_flat_object_seen_edge_on_is_as_deep_as_it_is_wide() -> None:
    """A plate at eye height shows only its rim, a thin bar 22 cm wide and 1 cm deep in the
    image; its centre lies half its width behind the rim (an upright object's would not)."""
    depth = np.full((480, 640), 3500, dtype=np.uint16)
    depth[220:228, 260:327] = 1900  # 67 px at 1.9 m: 22 cm wide
    depth[205:220, 285:300] = 1960  # the hand above it
    bounds = clip_box(np.array([258.0, 218.0, 328.0, 229.0]), depth.shape)
    width = 67 * 1900 / (640 / 1.1147)
    assert lift_box(depth, bounds, scale=1.0, flat=True).centroid_mm[2] == pytest.approx(1900 + width / 2, abs=10)
    assert lift_box(depth, bounds, scale=1.0).centroid_mm[2] < 1900 + 20  # as deep as its visible height


def test_a_remote_held_broadside_is_as_deep_as_it_is_thick() -> None:
    """A remote at eye height shows only its long front face, which looks like a plate's rim;
    its type's footprint (18 x 5 cm) says it is 5 cm deep, where a plate of that width is 18."""
    depth = np.full((480, 640), 3500, dtype=np.uint16)
    depth[220:228, 260:315] = 1900  # 55 px at 1.9 m: 18 cm wide
    bounds = clip_box(np.array([258.0, 218.0, 316.0, 229.0]), depth.shape)
    remote = lift_box(depth, bounds, scale=1.0, flat=True, footprint_mm=TYPICAL_FOOTPRINT_MM["remote"])
    plate = lift_box(depth, bounds, scale=1.0, flat=True)
    assert remote.centroid_mm[2] == pytest.approx(1900 + 50 / 2, abs=8)
    assert plate.centroid_mm[2] == pytest.approx(1900 + 180 / 2, abs=15)


def test_a_flat_objects_depth_is_the_other_side_of_its_footprint() -> None:
    remote = TYPICAL_FOOTPRINT_MM["remote"]  # 18 x 5 cm
    assert footprint_depth(remote, 180.0) == pytest.approx(50.0)  # seen broadside
    assert footprint_depth(remote, 50.0) == pytest.approx(180.0)  # seen end-on
    assert footprint_depth(remote, 90.0) == pytest.approx(100.0)  # seen obliquely: between the two
    assert footprint_depth(remote, 400.0) == pytest.approx(
        50.0
    )  # a box widened by the hand: never thinner than the short side
    assert footprint_depth(remote, 20.0) == pytest.approx(180.0)  # half hidden: never deeper than the long side


def test_objects_wider_than_tall_in_most_frames_are_flat() -> None:
    boxes = np.array(
        [[[0, 0, 40, 10], [0, 0, 10, 40]], [[0, 0, 40, 12], [0, 0, 40, 12]], [[0, 0, 40, 8], [0, 0, 12, 40]]], float
    )
    usable = np.ones((3, 2), bool)
    assert flat_objects(boxes, usable).tolist() == [True, False]
    usable[[0, 2], 1] = False  # only the frame in which the upright object lay tilted
    assert flat_objects(boxes, usable).tolist() == [True, True]


def test_a_tilted_upright_object_is_not_stretched_by_the_arm_behind_it() -> None:
    """A carton tilted while pouring, its box also holding the forearm that slopes away behind
    it without a gap in depth: its depth is its smaller visible side, not that depth span."""
    depth = np.full((480, 640), 3500, dtype=np.uint16)
    depth[180:200, 300:340] = np.linspace(1760, 2000, 40).round().astype(np.uint16)[None, :]  # the forearm
    depth[200:240, 300:340] = 1750  # the carton's face, 40 x 40 px
    lifted = lift_box(depth, clip_box(np.array([300.0, 180.0, 339.0, 239.0]), depth.shape), scale=1.0)
    side = 40 * 1750 / (640 / 1.1147)
    assert lifted.centroid_mm[2] == pytest.approx(1750 + side / 2, abs=15)


def test_a_wall_in_front_of_the_object_gives_no_centroid() -> None:
    """A cloth wiping inside a microwave: its box shows only the microwave's front wall, which
    continues beyond the box on every side (or on three, at the wall's edge)."""
    depth = np.full((480, 640), 3500, dtype=np.uint16)
    depth[100:400, 150:450] = (
        np.linspace(1680, 1700, 300).round().astype(np.uint16)[None, :]
    )  # the wall, a little oblique
    boxes = np.array([[250.0, 230.0, 320.0, 250.0], [380.0, 230.0, 449.0, 250.0], [250.0, 230.0, 320.0, 250.0]])
    depth[200:280, 470:560] = 1500  # an object standing free of the wall: lifted
    boxes[2] = [465.0, 195.0, 565.0, 285.0]
    centroids, extents = lift_frame(depth, boxes, np.ones(3, bool), 1.0, np.zeros(3, bool))
    assert np.isnan(centroids[:2]).all() and np.isnan(extents[:2]).all()
    assert np.isfinite(centroids[2]).all()


def test_an_object_in_front_of_a_face_is_lifted() -> None:
    """A cup at the mouth: what surrounds its box (the head) lies behind it, so it is no occluder."""
    depth = np.full((480, 640), 3500, dtype=np.uint16)
    yy, xx = np.mgrid[0:480, 0:640]
    head = (yy - 200) ** 2 + (xx - 320) ** 2 < 60**2
    depth[head] = (1950 + 0.02 * ((yy - 200) ** 2 + (xx - 320) ** 2))[head].astype(np.uint16)
    depth[215:245, 305:335] = 1880  # the cup, 7 cm in front of the face
    lifted = lift_box(depth, clip_box(np.array([303.0, 213.0, 337.0, 247.0]), depth.shape), scale=1.0)
    assert lifted is not None and lifted.centroid_mm[2] == pytest.approx(1880 + 30 * 1880 / (640 / 1.1147) / 2, abs=5)
