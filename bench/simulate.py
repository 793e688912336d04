"""Frames per second of `atcrf simulate cad120`, with and without depth images (single process).

Prints: simulation alone (no files), writing the text files, and writing with depth PNGs (frames
per second of wall time and of this process's CPU time, i.e. per core), then where the CPU time
of a depth frame goes, measured as the writer spends it: the renderer's setup per video, rendering
into the PNG scanlines, PNG encoding (zlib) and writing the file. Run it with
OPENBLAS_NUM_THREADS=1 so that one core is what is measured.

Usage: python bench/simulate.py [VIDEOS_WITH_DEPTH]
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

from stages.geometry import IMAGE_HEIGHT, IMAGE_WIDTH
from stages.ingest.simulate import DepthRenderer, SimulationConfig, simulate_cad120, simulate_video
from stages.ingest.simulate.cad120_writer import PngScanlines


def main() -> None:
    n_depth = int(sys.argv[1]) if len(sys.argv) > 1 else 2
    config = SimulationConfig(subjects=(1, 3), videos_per_activity=1, depth=False)
    start = time.process_time()
    videos = [simulate_video(config, s, a, 0) for s in config.subjects for a in config.activities]
    seconds = time.process_time() - start
    frames = sum(v.n_frames for v in videos)
    print(f"simulate only: {len(videos)} videos, {frames} frames, {frames / seconds:.0f} frames/s (CPU time)")
    with tempfile.TemporaryDirectory() as tmp:
        start = time.perf_counter()
        written = simulate_cad120(Path(tmp) / "text", config)
        seconds = time.perf_counter() - start
        frames = sum(w.n_frames for w in written)
        print(f"simulate + text files (--no-depth): {frames} frames, {frames / seconds:.0f} frames/s")
        depth_config = SimulationConfig(subjects=(1,), activities=config.activities[:n_depth], videos_per_activity=1)
        start, cpu = time.perf_counter(), time.process_time()
        written = simulate_cad120(Path(tmp) / "depth", depth_config)
        seconds, cpu = time.perf_counter() - start, time.process_time() - cpu
        frames = sum(w.n_frames for w in written)
        size = sum(p.stat().st_size for p in (Path(tmp) / "depth").rglob("*.png"))
        print(
            f"simulate + text + depth PNGs: {frames} frames, {frames / seconds:.0f} frames/s "
            f"({frames / cpu:.0f} frames per CPU second), {size / frames / 1024:.0f} KiB per depth image"
        )
        breakdown(videos[:n_depth], depth_config, Path(tmp) / "breakdown")


def breakdown(videos, config: SimulationConfig, folder: Path) -> None:
    """CPU milliseconds per depth frame in each part of the writer's loop."""
    folder.mkdir()
    lines = PngScanlines(IMAGE_HEIGHT, IMAGE_WIDTH)
    setup = render = encode = write = 0.0
    frames = 0
    for video in videos:
        t0 = time.process_time()
        renderer = DepthRenderer(video, config)
        setup += time.process_time() - t0
        for f in range(video.n_frames):
            t0 = time.process_time()
            renderer.render_into(f, lines.pixels)
            t1 = time.process_time()
            data = lines.png(config.png_compress_level)
            t2 = time.process_time()
            with open(folder / f"Depth_{f + 1}.png", "wb") as file:
                file.write(data)
            t3 = time.process_time()
            render, encode, write = render + t1 - t0, encode + t2 - t1, write + t3 - t2
        frames += video.n_frames
    parts = {"renderer setup": setup, "render": render, "PNG encode": encode, "file write": write}
    total = sum(parts.values())
    print(
        "per depth frame (CPU): "
        + ", ".join(f"{name} {ms * 1000 / frames:.2f} ms" for name, ms in parts.items())
        + f"; total {total * 1000 / frames:.2f} ms = {frames / total:.0f} frames/s"
    )


if __name__ == "__main__":
    main()
