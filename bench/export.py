"""Frames per second of `annotate` (annotated MCAP) and `replay` (Rerun .rrd) on the longest
video of the default simulated corpus (SimulationConfig(): 4 subjects x 10 activities x 3).

The video is simulated with depth, written in the CAD-120 layout and read back by the CAD-120
reader, as `atcrf convert` does; replay is measured without depth and with its Depth_<f>.png
files (logged still encoded). No model is fitted here, so the two "detected" labelings are
copies of the ground truth under bench names: the writers' cost depends on the number of
labelings and segments, not on whether the labels are right. The last two figures are the
pipeline's own paths: the annotate step's function (session MCAP + a predictions table with
full and additive rows of the session -> annotated MCAP) and the `atcrf replay` command on that
annotated MCAP with the depth images, as for a simulated session of a workspace.

    .venv/bin/python bench/export.py [WORKDIR]   # WORKDIR keeps the simulated video between runs
"""

from __future__ import annotations

import contextlib
import dataclasses
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
sys.path.insert(0, str(REPO / "tests"))  # predictions_data: predictions rows without a model

from predictions_data import prediction_rows_of, predictions_table  # noqa: E402

from pipeline.cli import main as atcrf  # noqa: E402
from pipeline.engine.step import StepContext  # noqa: E402
from pipeline.steps import annotate  # noqa: E402
from stages.export.annotate import write_annotated_mcap  # noqa: E402
from stages.export.rerun_replay import cad120_depth_frames, write_rrd  # noqa: E402
from stages.ingest.cad120 import find_videos, read_video  # noqa: E402
from stages.ingest.simulate import SimulationConfig, simulate_video, write_video  # noqa: E402
from stages.session import Labeling, Session  # noqa: E402
from stages.session_mcap import read_session_mcap, write_session_mcap  # noqa: E402

REPEATS = 3


def longest_video(config: SimulationConfig) -> tuple[int, str, int, int]:
    """(subject, activity, index, frames) of the corpus's longest video."""
    lengths = [
        (simulate_video(config, s, a, i).n_frames, s, a, i)
        for s in config.subjects
        for a in config.activities
        for i in range(config.videos_per_activity)
    ]
    n, s, a, i = max(lengths)
    return s, a, i, n


def simulated_session(workdir: Path) -> tuple[Session, Path]:
    """The longest simulated video as a Session, and its depth image folder."""
    config = SimulationConfig()
    if not list(workdir.glob("Subject*_annotations")):
        subject, activity, index, n = longest_video(config)
        print(f"simulating Subject{subject} {activity} #{index} ({n} frames, with depth) in {workdir}")
        written = write_video(workdir, simulate_video(config, subject, activity, index), config)
        (written.annotation_dir / "activityLabel.txt").write_text(written.activity_label_line + "\n")
        (written.annotation_dir / "labeling.txt").write_text("".join(line + "\n" for line in written.labeling_lines))
    ref = find_videos(workdir)[0]
    session, _ = read_video(ref)
    return session, ref.depth_dir


def timed(fn) -> tuple[float, float]:
    """(best, first) wall seconds of REPEATS calls; the first includes one-off start-up costs."""
    times = []
    for _ in range(REPEATS):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return min(times), times[0]


def annotate_step_context(session: Session, out: Path) -> StepContext:
    """The annotate step's inputs as the engine lays them out (the convert entry's session MCAP,
    the label entry's predictions), with the ground truth as the full and additive labels."""
    import pyarrow.parquet as pq

    sid = session.info.session_id
    write_session_mcap(out / "convert" / "session.mcap", session)
    rows = [
        r
        for m in ("full", "additive")
        for r in prediction_rows_of(sid, dataclasses.replace(session.ground_truth, method=m))
    ]
    (out / "label").mkdir(exist_ok=True)
    pq.write_table(predictions_table(rows), out / "label" / "predictions.parquet")
    inputs = {"session": out / "convert", "predictions": out / "label"}
    return StepContext("annotate", sid, dict(annotate.STEP.params), inputs, out / "annotate")


def replay_command(annotated: Path, depth_dir: Path, out: Path) -> None:
    with open("/dev/null", "w") as quiet, contextlib.redirect_stdout(quiet):
        assert atcrf(["replay", str(annotated), "--depth", str(depth_dir), "--out", str(out)]) == 0


def bench(session: Session, depth_dir: Path, out: Path) -> None:
    truth = session.ground_truth
    detections = [dataclasses.replace(truth, method="bench", segmentation=name) for name in ("copy-a", "copy-b")]
    assert isinstance(truth, Labeling)
    depth = cad120_depth_frames(depth_dir)
    n = session.n_frames
    write_session_mcap(out / "s.mcap", session)
    figures = {
        "session MCAP write (reference floor)": timed(lambda: write_session_mcap(out / "s.mcap", session)),
        "annotate (annotated MCAP, 2 detections)": timed(
            lambda: write_annotated_mcap(out / "a.mcap", session, detections)
        ),
        "replay, no depth (write_rrd)": timed(lambda: write_rrd(out / "r.rrd", session, detections)),
        "replay from the annotated MCAP (read + write_rrd)": timed(
            lambda: write_rrd(out / "r.rrd", read_session_mcap(out / "a.mcap"), detections)
        ),
        "replay with the Depth_<f>.png files": timed(
            lambda: write_rrd(out / "d.rrd", session, detections, depth_frames=depth)
        ),
    }
    ctx = annotate_step_context(session, out)
    annotated = ctx.out_dir / annotate.ANNOTATED_MCAP
    figures["annotate step (session MCAP + predictions)"] = timed(lambda: annotate.run(ctx))
    figures["atcrf replay ANNOTATED.mcap --depth DIR"] = timed(
        lambda: replay_command(annotated, depth_dir, out / "c.rrd")
    )
    sizes = {name: (out / name).stat().st_size for name in ("s.mcap", "a.mcap", "r.rrd", "d.rrd")}
    depth_mb = sum(p.stat().st_size for p in depth_dir.glob("Depth_*.png")) / 1e6
    print(
        f"export bench: session {session.info.session_id} ({session.info.activity}, simulated), {n} frames, "
        f"{session.n_objects} objects, {len(truth.segments)} segments, best of {REPEATS}"
    )
    for name, (best, first) in figures.items():
        print(f"  {name:52s} {n / best:8.0f} frames/s  ({best:.3f} s; first call {first:.3f} s)")
    for name, size in sizes.items():
        print(f"  size of {name:44s} {size / 1e6:8.2f} MB")
    print(f"  size of the depth PNGs {depth_mb:37.2f} MB")


def main() -> None:
    if len(sys.argv) > 1:
        workdir = Path(sys.argv[1])
        workdir.mkdir(parents=True, exist_ok=True)
        session, depth_dir = simulated_session(workdir)
        with tempfile.TemporaryDirectory() as out:
            bench(session, depth_dir, Path(out))
    else:
        with tempfile.TemporaryDirectory() as tmp:
            session, depth_dir = simulated_session(Path(tmp) / "corpus")
            (Path(tmp) / "out").mkdir()
            bench(session, depth_dir, Path(tmp) / "out")


if __name__ == "__main__":
    main()
