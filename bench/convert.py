"""Benchmark of `atcrf convert cad120` on a simulated corpus (one process, one core).

Prints frames per second of the conversion without and with depth images, and the two floors of
DESIGN.md: without depth, writing the same already-serialized messages with the mcap Writer alone
(goal: convert within 2x; also shown against ChunkedMcapWriter alone, the lean writer convert
uses, which writes the same bytes); with depth, decoding the same Depth_<f>.png files alone (goal: 1.5x).
The rosbag rows (`atcrf convert rosbag` on a simulated robot log, ROS1 and ROS 2): messages per
second read, against rosbags iterating and decoding the same messages alone, and frames per
second of the session MCAP written.

Every timed run of convert and of the writer alone writes into a new, empty folder, as a
conversion does: on ext4, convert's atomic rename over an existing file flushes the new one
(measured: a median 3 ms per file, up to 120 ms, against 0.04 ms into a new folder), far more
than the writer paid for truncating its files in place (0.3-1 ms). The files of both writers
alone are checked to equal convert's byte for byte: the same messages written with the same
settings.

    .venv/bin/python bench/convert.py [--activities making_cereal,...] [--videos-per-activity N] [--corpus DIR]
"""

from __future__ import annotations

import argparse
import itertools
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from mcap.writer import CompressionType, Writer  # noqa: E402

from schemas import messages as m  # noqa: E402
from stages.ingest.cad120 import convert_video, depth_images, find_videos, read_video  # noqa: E402
from stages.ingest.depth_lift import read_depth_png  # noqa: E402
from stages.mcap_chunk_writer import ChunkedMcapWriter  # noqa: E402
from stages.session_mcap import (  # noqa: E402
    CHUNK_SIZE,
    METADATA_NAME,
    atcrf_version,
    session_metadata,
    write_session_frames,
    write_session_header,
)

CHEAP_ROWS_REPEATS = 10
"""The depth-less rows take some 60 ms a run, where a shared machine's disturbances are of the same
size: they run ten times as often as the others, so that their minimum is an undisturbed run."""


class RecordingSink:
    """Serializes messages the way McapSink does, and keeps the bytes instead of writing them."""

    def __init__(self) -> None:
        self.records: list[tuple[str, str, int, bytes]] = []

    def write(self, topic: str, typename: str, stamp_ns: int, message) -> None:
        self.write_raw(topic, typename, stamp_ns, m.serialize(message, typename))

    def write_raw(self, topic: str, typename: str, stamp_ns: int, data: bytes) -> None:
        self.records.append((topic, typename, stamp_ns, data))

    def write_raw_frames(self, topics, stamps_ns, columns) -> None:
        for i, stamp in enumerate(stamps_ns):
            for (topic, typename), column in zip(topics, columns):
                self.write_raw(topic, typename, stamp, column[i])


def serialized_session(ref) -> list[tuple[str, tuple]]:
    """The writer calls of the session MCAP that convert writes for `ref`: its messages
    serialized, its metadata record."""
    session, _ = read_video(ref)
    sink = RecordingSink()
    write_session_header(sink, session)
    write_session_frames(sink, session)
    return writer_calls(sink.records, session_metadata(session))


def best_times(repeats: int, tasks: dict) -> dict[str, float]:
    """The shortest of `repeats` runs of each task, in seconds. The runs are interleaved and the
    minimum kept because the machine is shared: the least disturbed run is the figure."""
    best = dict.fromkeys(tasks, float("inf"))
    for _ in range(repeats):
        for name, task in tasks.items():
            started = time.perf_counter()
            task()
            best[name] = min(best[name], time.perf_counter() - started)
    return best


def writer_calls(records: list[tuple[str, str, int, bytes]], metadata: dict[str, str]) -> list[tuple[str, tuple]]:
    """The writer method calls McapSink makes for `records`: each schema and channel registered
    before its first message, sequence numbers per topic, the metadata record, finish."""
    calls: list[tuple[str, tuple]] = []
    schemas: dict[str, int] = {}
    topics: dict[str, list[int]] = {}
    for topic, typename, stamp, data in records:
        if topic not in topics:
            if typename not in schemas:
                schemas[typename] = len(schemas) + 1
                calls.append(("register_schema", (typename, "ros2msg", m.schema_text(typename).encode())))
            topics[topic] = [len(topics) + 1, 0]
            calls.append(("register_channel", (topic, "cdr", schemas[typename])))
        topics[topic][1] += 1
        calls.append(("add_message", (topics[topic][0], stamp, data, stamp, topics[topic][1])))
    return [*calls, ("add_metadata", (METADATA_NAME, metadata)), ("finish", ())]


def mcap_writer(stream) -> Writer:
    """mcap's own Writer with the settings of session files (McapSink's)."""
    return Writer(
        stream, chunk_size=CHUNK_SIZE, compression=CompressionType.ZSTD, enable_crcs=True, enable_data_crcs=True
    )


def own_writer(stream) -> ChunkedMcapWriter:
    return ChunkedMcapWriter(stream, chunk_size=CHUNK_SIZE, compression=CompressionType.ZSTD)


def write_alone(sessions: dict[str, list[tuple[str, tuple]]], out_dir: Path, make_writer: Callable) -> None:
    """One MCAP per session (named by video id) into a new folder, as convert writes them: the
    writer's calls alone, on already-serialized messages."""
    out_dir.mkdir()
    library = f"atcrf {atcrf_version()}"
    for video_id, calls in sessions.items():
        with open(out_dir / f"{video_id}.mcap", "wb") as stream:
            writer = make_writer(stream)
            writer.start(profile="ros2", library=library)
            for name, args in calls:
                getattr(writer, name)(*args)


def check_same_bytes(converted: Path, alone: Path) -> None:
    """A writer-alone folder's files equal convert's: the floor does the same writing, no more, no less."""
    for path in sorted(converted.glob("*.mcap")):
        if path.read_bytes() != (alone / path.name).read_bytes():
            raise SystemExit(
                f"{alone / path.name} differs from {path}: the writer-alone floor does not write what convert writes"
            )


def convert_all(refs, out_dir: Path) -> int:
    return sum(convert_video(ref, out_dir / f"{ref.video_id}.mcap").frames for ref in refs)


def read_all(refs) -> None:
    for ref in refs:
        read_video(ref)


def decode_all(refs) -> None:
    for ref in refs:
        for path in depth_images(ref).values():
            read_depth_png(path)


def annotations_only(root: Path, into: Path) -> Path:
    """A view of the corpus without its depth images (links to the annotation folders)."""
    into.mkdir(parents=True, exist_ok=True)
    for folder in sorted(root.glob("Subject*_annotations")):
        (into / folder.name).symlink_to(folder.resolve(), target_is_directory=True)
    return into


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument(
        "--corpus", type=Path, help="an existing CAD-120 root with depth images (default: simulate one)"
    )
    parser.add_argument("--subjects", default="1")
    parser.add_argument("--activities", default="making_cereal,stacking_objects,taking_medicine")
    parser.add_argument("--videos-per-activity", type=int, default=1)
    parser.add_argument("--seed", type=int, default=7)
    parser.add_argument(
        "--repeats",
        type=int,
        default=3,
        help="runs of each measurement (x10 for the cheap depth-less rows); the best is reported",
    )
    args = parser.parse_args()

    with tempfile.TemporaryDirectory(prefix="atcrf-bench-convert-") as tmp:
        tmp = Path(tmp)
        root = args.corpus
        if root is None:
            from stages.ingest.simulate import SimulationConfig, simulate_cad120

            root = tmp / "corpus"
            config = SimulationConfig(
                subjects=tuple(int(s) for s in args.subjects.split(",")),
                activities=tuple(args.activities.split(",")),
                videos_per_activity=args.videos_per_activity,
                seed=args.seed,
                depth=True,
            )
            started = time.perf_counter()
            simulate_cad120(root, config)
            print(f"simulated the corpus in {time.perf_counter() - started:.1f} s")
        with_depth = find_videos(root)
        without_depth = find_videos(annotations_only(root, tmp / "no-depth"))
        m.typestore()
        convert_video(without_depth[0], tmp / "warm-up.mcap")  # imports and schema texts, not timed

        runs = itertools.count()

        def new_folder(name: str) -> Path:
            return tmp / f"{name}-{next(runs)}"

        frames = convert_all(without_depth, tmp / "out-no-depth")
        sessions = {ref.video_id: serialized_session(ref) for ref in without_depth}
        write_alone(sessions, tmp / "mcap-writer-alone", mcap_writer)
        write_alone(sessions, tmp / "own-writer-alone", own_writer)
        check_same_bytes(tmp / "out-no-depth", tmp / "mcap-writer-alone")
        check_same_bytes(tmp / "out-no-depth", tmp / "own-writer-alone")
        cheap_repeats = CHEAP_ROWS_REPEATS * args.repeats
        best = best_times(
            cheap_repeats,
            {
                "convert": lambda: convert_all(without_depth, new_folder("convert")),
                "read": lambda: read_all(without_depth),
                "writer": lambda: write_alone(sessions, new_folder("writer"), mcap_writer),
                "own writer": lambda: write_alone(sessions, new_folder("own-writer"), own_writer),
            },
        )
        messages = sum(name == "add_message" for calls in sessions.values() for name, _ in calls)
        print(
            f"videos {len(without_depth)}, frames {frames}, messages {messages}; best of {cheap_repeats} runs each, "
            "each into a new folder"
        )
        print(
            f"without depth: convert {frames / best['convert']:,.0f} frames/s ({best['convert']:.3f} s; "
            f"reading and parsing alone {best['read']:.3f} s)"
        )
        print(
            f"  mcap Writer alone on the same serialized messages: {best['writer']:.3f} s "
            f"({frames / best['writer']:,.0f} frames/s)"
        )
        print(f"  ratio convert / mcap Writer alone: {best['convert'] / best['writer']:.2f} (goal <= 2)")
        print(
            f"  ChunkedMcapWriter alone (convert's writer, the same bytes): {best['own writer']:.3f} s "
            f"({frames / best['own writer']:,.0f} frames/s); ratio convert / it: "
            f"{best['convert'] / best['own writer']:.2f}"
        )

        depth_frames = sum(len(depth_images(ref)) for ref in with_depth)
        best = best_times(
            args.repeats,
            {
                "convert": lambda: convert_all(with_depth, new_folder("convert-depth")),
                "decode": lambda: decode_all(with_depth),
            },
        )
        print(
            f"with depth ({depth_frames} depth images): convert {frames / best['convert']:,.0f} frames/s "
            f"({best['convert']:.3f} s)"
        )
        print(
            f"  decoding the same Depth PNGs alone: {best['decode']:.3f} s "
            f"({depth_frames / best['decode']:,.0f} images/s)"
        )
        print(f"  ratio convert / decode alone: {best['convert'] / best['decode']:.2f} (goal <= 1.5)")

        rosbag_rows(tmp, args.seed, args.repeats)


def rosbag_rows(tmp: Path, seed: int, repeats: int) -> None:
    """A simulated robot log (untidy at 1%) per bag format: messages per second read against
    rosbags decoding the same messages alone, frames per second of the session MCAP written."""
    from rosbags.highlevel import AnyReader

    from stages.ingest import ros_types
    from stages.ingest.robot_simulation import simulate_robot_logs
    from stages.ingest.rosbag import convert_rosbag, read_rosbag
    from stages.session_mcap import write_session_mcap

    def decode_alone(path: Path) -> int:
        with AnyReader([path], default_typestore=ros_types.ros2_typestore()) as reader:
            conns = [c for c in reader.connections if c.topic in ("/tf", "/objects", "/atcrf/simulated_ground_truth")]
            return sum(
                1 for conn, _, raw in reader.messages(connections=conns) if reader.deserialize(raw, conn.msgtype)
            )

    for fmt in ("ros1", "ros2"):
        log = simulate_robot_logs(tmp / f"robot-{fmt}", fmt, sessions=2, seed=seed)[-1]  # cleaning_objects, the longer
        messages = decode_alone(log.path)
        session, report = read_rosbag(log.path)
        best = best_times(
            repeats,
            {
                "decode": lambda: decode_alone(log.path),
                "read": lambda: read_rosbag(log.path),
                "write": lambda: write_session_mcap(tmp / f"robot-{fmt}.mcap", session),
                "convert": lambda: convert_rosbag(log.path, tmp / f"robot-{fmt}-out"),
            },
        )
        print(
            f"rosbag {fmt}: {messages} messages, {session.n_frames} frames: read "
            f"{report.messages_read / best['read']:,.0f} messages/s ({best['read']:.3f} s; rosbags decoding alone "
            f"{messages / best['decode']:,.0f} messages/s), session MCAP written "
            f"{session.n_frames / best['write']:,.0f} frames/s; "
            f"convert {session.n_frames / best['convert']:,.0f} frames/s"
        )


if __name__ == "__main__":
    main()
