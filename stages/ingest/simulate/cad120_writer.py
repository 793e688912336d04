"""Writing a simulated corpus in the exact CAD-120 layout of CAD120.md.

<out>/Subject<N>_annotations/<activity>/activityLabel.txt, labeling.txt, <vid>.txt,
<vid>_obj<k>.txt, <vid>_globalTransform.txt, and <out>/Subject<N>_rgbd_images/<activity>/<vid>/
Depth_<f>.png (16-bit greyscale, value = depth in millimetres, i.e. depth scale 1.0). Every file is written
atomically. <out>/SIMULATED.txt marks the corpus as simulated and records its config.
"""

from __future__ import annotations

import os
import shutil
import struct
import tempfile
import zlib
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from schemas.vocab import ACTIVITIES
from stages.fileio import atomic_output
from stages.geometry import IMAGE_HEIGHT, IMAGE_WIDTH

from .config import SimulationConfig
from .video import SimulatedVideo, simulate_video

MARKER_NAME = "SIMULATED.txt"
_SKELETON_FORMAT = "%d," + ("%.6f," * 9 + "%d," + "%.3f," * 3 + "%d,") * 11 + ("%.3f," * 3 + "%d,") * 4
_OBJECT_FORMAT = "%d,%d," + "%d," * 4 + "%.6f," * 6


@dataclass(frozen=True)
class WrittenVideo:
    """What simulate_cad120 wrote for one video."""

    video_id: str
    subject: int
    activity: str
    n_frames: int
    annotation_dir: Path
    depth_dir: Path | None
    activity_label_line: str
    labeling_lines: tuple[str, ...]


def activity_token(activity: str) -> str:
    """The short token of activityLabel.txt (e.g. "stacking"), or the folder name when the short
    token would be ambiguous (taking_food, taking_medicine)."""
    short = activity.split("_")[0]
    return short if sum(a.split("_")[0] == short for a in ACTIVITIES) == 1 else activity


def activity_label_line(video: SimulatedVideo) -> str:
    objects = "".join(f"{i}:{t}," for i, t in zip(video.object_ids, video.object_types))
    return f"{video.video_id},{activity_token(video.activity)},subject{video.subject},{objects}"


def labeling_lines(video: SimulatedVideo) -> tuple[str, ...]:
    return tuple(
        f"{video.video_id},{s.start_frame},{s.end_frame},{s.sub_activity}," + ",".join(s.affordances)
        for s in video.segments
    )


def skeleton_text(video: SimulatedVideo) -> str:
    """The skeleton file: per frame 171 values and a trailing comma, then END."""
    n = video.n_frames
    cols = [np.arange(1, n + 1, dtype=float)[:, None]]
    for j in range(11):
        cols += [
            video.orientations[:, j],
            video.orientation_confidence[:, j, None],
            video.noisy_joints_mm[:, j],
            video.joint_confidence[:, j, None],
        ]
    for j in range(11, 15):
        cols += [video.noisy_joints_mm[:, j], video.joint_confidence[:, j, None]]
    rows = np.concatenate(cols, axis=1)
    return "".join(_SKELETON_FORMAT % tuple(r) + "\n" for r in rows.tolist()) + "END\n"


def object_text(video: SimulatedVideo, k: int) -> str:
    n = video.n_frames
    rows = np.concatenate(
        [
            np.arange(1, n + 1)[:, None],
            np.full((n, 1), video.object_ids[k]),
            video.tracked_boxes[:, k],
            video.transforms[:, k],
        ],
        axis=1,
    )
    return "".join(_OBJECT_FORMAT % tuple(r) + "\n" for r in rows.tolist()) + "END\n"


def global_transform_text(video: SimulatedVideo) -> str:
    return "".join(",".join(f"{x:.6f}" for x in row) + "\n" for row in video.global_transform)


FILE_MODE = 0o644  # atomic_output's temporary files are private; the corpus is not
DIR_MODE = 0o755
# zlib's memory level for the PNG stream: a smaller hash table than the default (8) compresses
# depth images faster at the same size (bench/RESULTS.md, "bench/simulate.py").
PNG_ZLIB_MEMLEVEL = 6


def _write_text(path: Path, text: str) -> None:
    with atomic_output(path) as tmp:
        tmp.write_text(text)
        tmp.chmod(FILE_MODE)


def _png_chunk(tag: bytes, data: bytes) -> bytes:
    return b"".join((struct.pack(">I", len(data)), tag, data, struct.pack(">I", zlib.crc32(data, zlib.crc32(tag)))))


class PngScanlines:
    """The scanlines of a 16-bit greyscale PNG (each row: filter byte 0, then big-endian pixels).

    `pixels` is a (height, width) view into them: write an image there (a DepthRenderer renders
    straight into it) and `png` encodes it with a single zlib call, no conversion in between.
    Encoded here rather than by Pillow: for quantised depth images it is several times faster at
    the same size (bench/RESULTS.md, "bench/simulate.py"), and Pillow reads it back bit for bit
    (tested)."""

    def __init__(self, height: int, width: int):
        self.rows = np.zeros((height, 1 + 2 * width), dtype=np.uint8)  # filter type None
        self.pixels = np.ndarray((height, width), dtype=">u2", buffer=self.rows, offset=1, strides=(1 + 2 * width, 2))
        self._header = _png_chunk(b"IHDR", struct.pack(">IIBBBBB", width, height, 16, 0, 0, 0, 0))

    def png(self, compress_level: int) -> bytes:
        """The PNG file's bytes (16-bit greyscale, no interlace, zlib at `compress_level`)."""
        z = zlib.compressobj(compress_level, zlib.DEFLATED, 15, PNG_ZLIB_MEMLEVEL)
        idat = _png_chunk(b"IDAT", z.compress(self.rows.data) + z.flush())
        return b"".join((b"\x89PNG\r\n\x1a\n", self._header, idat, _PNG_END))


_PNG_END = _png_chunk(b"IEND", b"")


def png_bytes(depth: np.ndarray, compress_level: int) -> bytes:
    """A standard 16-bit greyscale PNG of `depth` (unfiltered rows, zlib at `compress_level`)."""
    lines = PngScanlines(*depth.shape)
    lines.pixels[...] = depth
    return lines.png(compress_level)


def write_png_depth(path: Path, depth: np.ndarray, compress_level: int) -> None:
    """A 16-bit greyscale PNG whose values are millimetres."""
    with atomic_output(path) as tmp:
        tmp.write_bytes(png_bytes(depth, compress_level))
        tmp.chmod(FILE_MODE)


def write_depth_images(depth_dir: Path, video: SimulatedVideo, config: SimulationConfig) -> None:
    """Depth_<f>.png of every frame, written into a temporary folder beside `depth_dir` that
    replaces it once complete: one rename instead of one per image, and never half a video."""
    from .depth import DepthRenderer

    renderer = DepthRenderer(video, config)
    lines = PngScanlines(IMAGE_HEIGHT, IMAGE_WIDTH)
    depth_dir.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{depth_dir.name}.", suffix=".tmp", dir=depth_dir.parent))
    old = tmp.with_name(tmp.name[: -len(".tmp")] + ".old")
    try:
        for f in range(video.n_frames):
            renderer.render_into(f, lines.pixels)
            with open(tmp / f"Depth_{f + 1}.png", "wb") as file:
                os.fchmod(file.fileno(), FILE_MODE)
                file.write(lines.png(config.png_compress_level))
        tmp.chmod(DIR_MODE)
        if depth_dir.exists():
            depth_dir.rename(old)
        tmp.rename(depth_dir)
    finally:
        for leftover in (tmp, old):
            if leftover.exists():
                shutil.rmtree(leftover)


def annotation_folder(out: Path, subject: int, activity: str) -> Path:
    return Path(out) / f"Subject{subject}_annotations" / activity


def depth_folder(out: Path, subject: int, activity: str, video_id: str) -> Path:
    return Path(out) / f"Subject{subject}_rgbd_images" / activity / video_id


def write_video(out: Path, video: SimulatedVideo, config: SimulationConfig) -> WrittenVideo:
    """The per-video files (skeleton, objects, transform, depth images)."""
    folder = annotation_folder(out, video.subject, video.activity)
    vid = video.video_id
    _write_text(folder / f"{vid}.txt", skeleton_text(video))
    for k, oid in enumerate(video.object_ids):
        _write_text(folder / f"{vid}_obj{oid}.txt", object_text(video, k))
    _write_text(folder / f"{vid}_globalTransform.txt", global_transform_text(video))
    depth_dir = None
    if config.depth:
        depth_dir = depth_folder(out, video.subject, video.activity, vid)
        write_depth_images(depth_dir, video, config)
    return WrittenVideo(
        vid,
        video.subject,
        video.activity,
        video.n_frames,
        folder,
        depth_dir,
        activity_label_line(video),
        labeling_lines(video),
    )


def _simulate_and_write(out: Path, config: SimulationConfig, subject: int, activity: str, index: int) -> WrittenVideo:
    return write_video(out, simulate_video(config, subject, activity, index), config)


def marker_text(config: SimulationConfig) -> str:
    return (
        "SIMULATED DATA written by `atcrf simulate cad120`: a scripted world in the CAD-120 layout,\n"
        "not recordings of people. Results on it are simulated results, never CAD-120 results.\n\n"
        + config.describe()
        + "\n"
    )


def _clear_previous_corpus(out: Path) -> None:
    """Remove an earlier simulated corpus in `out` (its marker proves it is ours), so that no video
    of another configuration lingers beside the new labels; refuse any other non-empty folder."""
    if not out.exists():
        return
    if not out.is_dir():
        raise FileExistsError(f"{out} exists and is not a folder")
    entries = list(out.iterdir())
    if not entries:
        return
    if not (out / MARKER_NAME).is_file():
        raise FileExistsError(
            f"{out} is not empty and holds no {MARKER_NAME} (expected a new folder or an earlier simulated corpus)"
        )
    for entry in entries:
        if (
            entry.is_dir()
            and entry.name.startswith("Subject")
            and entry.name.endswith(("_annotations", "_rgbd_images"))
        ):
            shutil.rmtree(entry)


def simulate_cad120(out: Path, config: SimulationConfig, jobs: int = 1, progress=None) -> list[WrittenVideo]:
    """Simulate and write the corpus of `config` under `out`; returns one record per video.

    `out` must be new, empty or an earlier simulated corpus (which is replaced).
    Videos are independent, so `jobs` > 1 writes them in parallel processes with the same bytes.
    `progress(done, total)` is called after each video when given."""
    out = Path(out)
    _clear_previous_corpus(out)
    out.mkdir(parents=True, exist_ok=True)
    _write_text(out / MARKER_NAME, marker_text(config))
    tasks = [(s, a, i) for s in config.subjects for a in config.activities for i in range(config.videos_per_activity)]
    written: list[WrittenVideo] = []
    if jobs > 1 and len(tasks) > 1:
        with ProcessPoolExecutor(max_workers=jobs) as pool:
            futures = [pool.submit(_simulate_and_write, out, config, *t) for t in tasks]
            for fut in futures:
                written.append(fut.result())
                if progress:
                    progress(len(written), len(tasks))
    else:
        for t in tasks:
            written.append(_simulate_and_write(out, config, *t))
            if progress:
                progress(len(written), len(tasks))
    for subject in config.subjects:
        for activity in config.activities:
            group = [w for w in written if w.subject == subject and w.activity == activity]
            folder = annotation_folder(out, subject, activity)
            _write_text(folder / "activityLabel.txt", "".join(w.activity_label_line + "\n" for w in group))
            _write_text(folder / "labeling.txt", "".join(line + "\n" for w in group for line in w.labeling_lines))
    return written
