"""Frames per second of `atcrf simulate cad120`, with and without depth images (single process).

Prints: simulation alone (no files), writing the text files, and writing with depth PNGs, the
last split into rendering and PNG encoding. Usage: python bench/simulate.py [VIDEOS_WITH_DEPTH]
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

from stages.ingest.simulate import DepthRenderer, SimulationConfig, simulate_cad120, simulate_video
from stages.ingest.simulate.cad120_writer import png_bytes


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
        start = time.perf_counter()
        written = simulate_cad120(Path(tmp) / "depth", depth_config)
        seconds = time.perf_counter() - start
        frames = sum(w.n_frames for w in written)
        size = sum(p.stat().st_size for p in (Path(tmp) / "depth").rglob("*.png"))
        print(
            f"simulate + text + depth PNGs: {frames} frames, {frames / seconds:.0f} frames/s, "
            f"{size / frames / 1024:.0f} KiB per depth image"
        )
    video = videos[0]
    renderer = DepthRenderer(video, config)
    n = min(video.n_frames, 150)
    start = time.process_time()
    images = [renderer.render(f) for f in range(n)]
    render = (time.process_time() - start) / n
    start = time.process_time()
    for image in images:
        png_bytes(image, config.png_compress_level)
    encode = (time.process_time() - start) / n
    print(f"per depth frame (CPU): render {render * 1000:.1f} ms, PNG encode {encode * 1000:.1f} ms")


if __name__ == "__main__":
    main()
