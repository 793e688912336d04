"""Every reader driven with mutated valid files (hypothesis): truncated at any offset, bytes
flipped, runs zeroed, ranges inserted or duplicated, length fields set huge.

The property, per example: the read either succeeds (and a converted session reads back with
its frame count) or raises one of atcrf's own error types (one line, what the command line
prints); never another exception type, never a hang (a per-example alarm), never a file left
behind in the output folder by a refused read. `make test` runs a few examples per reader,
derandomized so every run tries the same inputs; `make test-all` runs many more (the slow
variant).
"""

from __future__ import annotations

import shutil
import signal
import struct
import tempfile
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import pytest
from cad120_files import write_video
from conftest import THIRD_PARTY
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from rosbag_data import KINDS, make_log, recording

import pipeline.workspace as workspace
from stages.errors import AtcrfError
from stages.ingest.cad120 import convert_video, find_videos, output_path
from stages.ingest.robot_bag_writer import write_robot_bag
from stages.ingest.rosbag import convert_rosbag
from stages.ingest.rosbag_profile import RosbagProfile
from stages.inspect import inspect_file
from stages.salvage import MCAP_MAGIC, ROS1_MAGIC
from stages.session_mcap import read_session_mcap

QUICK_EXAMPLES = 20  # per reader in `make test`
SLOW_EXAMPLES = 500  # per reader in `make test-all`
EXAMPLE_SECONDS = 60  # a read taking longer than this on a loaded machine is a hang
HUGE = (0xFFFF_FFFF, 0x7FFF_FFFF, 0x8000_0000, 2**33, 2**40, 2**63 - 1, 2**64 - 1)


class Hang(BaseException):
    """An example ran out of time (a BaseException, so no reader's `except Exception` hides it)."""


@contextmanager
def time_limit(seconds: float) -> Iterator[None]:
    def expire(signum, frame):
        raise Hang(f"no answer after {seconds} s")

    previous = signal.signal(signal.SIGALRM, expire)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)


# ---------------------------------------------------------------------------------------------
# Mutations


def length_fields(data: bytes) -> list[tuple[int, int]]:
    """(offset, width) of the record length fields of an MCAP or ROS 1 bag's top-level records
    (and of an MCAP chunk's uncompressed and compressed sizes): where a huge claim bites."""
    found: list[tuple[int, int]] = []
    if data.startswith(MCAP_MAGIC):
        pos = len(MCAP_MAGIC)
        while pos + 9 <= len(data):
            (length,) = struct.unpack_from("<Q", data, pos + 1)
            found.append((pos + 1, 8))
            if data[pos] == 0x06 and pos + 9 + 40 <= len(data):
                (name,) = struct.unpack_from("<I", data, pos + 9 + 28)
                found += [(pos + 9 + 16, 8), (pos + 9 + 32 + name, 8)]
            pos += 9 + length
    elif data.startswith(ROS1_MAGIC):
        pos = len(ROS1_MAGIC)
        while pos + 4 <= len(data):
            (hlen,) = struct.unpack_from("<I", data, pos)
            found.append((pos, 4))
            if pos + 8 + hlen > len(data):
                break
            found.append((pos + 4 + hlen, 4))
            (dlen,) = struct.unpack_from("<I", data, pos + 4 + hlen)
            pos += 8 + hlen + dlen
    return found


@st.composite
def mutated(draw, data: bytes) -> bytes:
    """`data` after one to three mutations."""
    out = bytearray(data)
    fields = length_fields(data)
    for _ in range(draw(st.integers(1, 3))):
        kinds = ["truncate", "flip", "zero", "insert", "duplicate", "huge"] + ["length"] * bool(fields)
        kind = draw(st.sampled_from(kinds))
        at = draw(st.integers(0, max(len(out) - 1, 0)))
        if kind == "truncate":
            del out[at:]
        elif kind == "flip" and out:
            out[at] ^= draw(st.integers(1, 255))
        elif kind == "zero":
            n = draw(st.integers(1, 64))
            out[at : at + n] = bytes(len(out[at : at + n]))
        elif kind == "insert":
            out[at:at] = draw(st.binary(min_size=1, max_size=32))
        elif kind == "duplicate":
            n = draw(st.integers(1, 256))
            out[draw(st.integers(0, len(out))) : 0] = out[at : at + n]
        else:
            value = draw(st.sampled_from(HUGE + (len(data), 2 * len(data))))
            where, width = draw(st.sampled_from(fields)) if kind == "length" else (at, draw(st.sampled_from((4, 8))))
            if where + width <= len(out):
                out[where : where + width] = (value % 2 ** (8 * width)).to_bytes(width, "little")
    return bytes(out)


# ---------------------------------------------------------------------------------------------
# Seeds and readers


@dataclass(frozen=True)
class Seed:
    """A valid input folder, the files in it a mutation may hit, and how to read it."""

    folder: Path
    targets: tuple[str, ...]  # paths relative to folder
    read: Callable[[Path, Path], None]  # (the copied folder, an empty output folder)


def read_log(name: str) -> Callable[[Path, Path], None]:
    """Convert the robot log `name` and read the session back; inspect it too."""

    def read(folder: Path, out: Path) -> None:
        try:
            inspect_file(folder / name)
        except AtcrfError:
            pass
        written, session, _ = convert_rosbag(folder / name, out)
        assert read_session_mcap(written).n_frames == session.n_frames

    return read


def read_cad120(folder: Path, out: Path) -> None:
    for ref in find_videos(folder):
        result = convert_video(ref, output_path(out, ref))
        assert read_session_mcap(result.out_path).n_frames == result.frames


def read_session(folder: Path, out: Path) -> None:
    session = read_session_mcap(folder / "session.mcap")
    assert session.n_frames == len(session.frames)


def read_profile(folder: Path, out: Path) -> None:
    RosbagProfile.load(folder / "profile.toml")


def read_workspace(folder: Path, out: Path) -> None:
    loaded = workspace.load(folder)
    loaded.check_step_params()
    loaded.step_params()


PROFILE = """\
[session]
subject = "robot"
activity = "making_cereal"

[skeleton]
topics = ["/tf"]
parent_frames = ["openni_depth_frame", "camera_link"]
joint_frame = '^(?P<joint>[a-z_]+)_(?P<user>\\d+)$'

[objects]
topic = "/objects"
class_map = { "1" = "cup", "2" = "bowl" }

[timing]
gap_factor = 1.5
"""

WORKSPACE = """\
[[source]]
kind = "simulated"
subjects = 2
activities = 2

[steps.fit]
C_grid = [0.1, 1.0]

[folds]
scheme = "leave-one-subject-out"
"""


def _log_seed(root: Path, kind: str) -> Seed:
    log, storage = make_log(root, kind)
    targets = [str(storage.relative_to(root))] + (["robot/metadata.yaml"] if log.is_dir() else [])
    return Seed(root, tuple(targets), read_log(log.name))


def _seed(root: Path, name: str) -> Seed:
    root.mkdir(parents=True)
    if name in KINDS:
        return _log_seed(root, name)
    if name == "cad120":
        video = write_video(root)
        files = (video.skeleton, *video.objects, video.activity_label, video.labeling)
        return Seed(root, tuple(str(p.relative_to(root)) for p in files), read_cad120)
    if name == "session":
        log = root / "robot.bag"
        write_robot_bag(log, recording(30), "ros1")
        written, _, _ = convert_rosbag(log, root)
        written.rename(root / "session.mcap")
        log.unlink()
        return Seed(root, ("session.mcap",), read_session)
    if name == "profile":
        (root / "profile.toml").write_text(PROFILE)
        return Seed(root, ("profile.toml",), read_profile)
    if name == "atcrf.toml":
        (root / workspace.CONFIG_FILE).write_text(WORKSPACE)
        return Seed(root, (workspace.CONFIG_FILE,), read_workspace)
    third = THIRD_PARTY / name
    if not third.exists():
        pytest.skip(f"{third} is missing (CI lays ../shared beside the checkout)")
    if third.is_dir():
        shutil.copytree(third, root / name)
        storage = next(p for p in (root / name).iterdir() if p.suffix in (".mcap", ".db3"))
        return Seed(root, (str(storage.relative_to(root)), f"{name}/metadata.yaml"), read_log(name))
    shutil.copyfile(third, root / name)
    return Seed(root, (name,), read_log(name))


OWN = (*KINDS, "cad120", "session", "profile", "atcrf.toml")  # seeds made here; they read without error
READERS = (*OWN, "example-lz4.bag", "rosbag2_talker_mcap")  # and from ../shared (no skeleton: refused whole)


@pytest.fixture(scope="module")
def seeds(tmp_path_factory) -> Callable[[str], Seed]:
    made: dict[str, Seed] = {}
    base = tmp_path_factory.mktemp("seeds")

    def get(name: str) -> Seed:
        if name not in made:
            made[name] = _seed(base / name.replace("/", "_"), name)
        return made[name]

    return get


def check(seed: Seed, target: str, data: bytes) -> None:
    """Read `seed` with `target` replaced by `data`: success or one atcrf error, nothing left
    behind on refusal, within the time limit."""
    with tempfile.TemporaryDirectory(prefix="atcrf-fuzz-") as tmp:
        folder, out = Path(tmp) / "in", Path(tmp) / "out"
        shutil.copytree(seed.folder, folder)
        out.mkdir()
        (folder / target).write_bytes(data)
        try:
            with time_limit(EXAMPLE_SECONDS):
                seed.read(folder, out)
        except AtcrfError as exc:
            assert "\n" not in str(exc), f"a message of several lines: {exc}"
            left = sorted(p.relative_to(out) for p in out.rglob("*") if p.is_file())
            assert not left, f"refused ({exc}) but left {left}"


def fuzz(seeds, name: str, examples: int) -> None:
    seed = seeds(name)
    originals = {t: (seed.folder / t).read_bytes() for t in seed.targets}

    @settings(
        max_examples=examples,
        derandomize=True,
        database=None,
        deadline=None,
        suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
    )
    @given(st.data())
    def run(data) -> None:
        target = data.draw(st.sampled_from(seed.targets), label="file")
        check(seed, target, data.draw(mutated(originals[target]), label="bytes"))

    run()


@pytest.mark.parametrize("name", OWN)
def test_every_seed_reads(seeds, name: str, tmp_path: Path) -> None:
    seed = seeds(name)
    with time_limit(EXAMPLE_SECONDS):
        seed.read(seed.folder, tmp_path)


@pytest.mark.parametrize("name", READERS)
def test_fuzz(seeds, name: str) -> None:
    fuzz(seeds, name, QUICK_EXAMPLES)


@pytest.mark.slow
@pytest.mark.parametrize("name", READERS)
def test_fuzz_long(seeds, name: str) -> None:
    fuzz(seeds, name, SLOW_EXAMPLES)
