"""CAD-120 on disk (the real dataset or the simulator's copy) to Sessions and session MCAPs.

Layout and file formats are those of /work/shared/CAD120.md; every variant named there is
accepted (short or full activity tokens, lower-case subjects, optional END and trailing commas,
an extra top folder, optional depth images). Numeric files are parsed in one vectorised pass
(pyarrow's CSV reader; a video's object files together); only when that fails are the lines
walked one by one, file by file, to name the line and the problem. Bad input raises InputError
(file, line, what was expected); findings that still allow a conversion are returned as one-line
messages, the serious ones also as problems.
"""

from __future__ import annotations

import re
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from schemas import messages as m
from schemas.vocab import (
    AFFORDANCE_INDEX,
    JOINT_INDEX,
    N_JOINTS,
    N_ORIENTED_JOINTS,
    OBJECT_TYPES,
    SUB_ACTIVITY_INDEX,
    TYPE_AFFORDANCES,
    normalise_activity,
    subject_folder,
)
from stages.errors import InputError
from stages.fileio import sha256_files
from stages.geometry import IMAGE_HEIGHT, IMAGE_WIDTH, openni_mm_to_canonical
from stages.ingest.depth_lift import (
    HELD_AFFORDANCES,
    ScaleCheck,
    check_depth_scale,
    lift_objects,
    png_depth,
    rawtext_depth,
)
from stages.recovery import DamagedInput, Recovery, recovery_notes
from stages.session import Labeling, SegmentLabel, Session, SessionInfo
from stages.session_mcap import write_session_mcap

DEFAULT_RATE_HZ = 14.0
DEFAULT_DEPTH_SCALE = 1.0
"""Millimetres per unit of Depth_<f>.png. Not settled for the real dataset (one public reader
divides by 12.5); `atcrf convert cad120 --depth-scale` sets it, and the hand-object check reports
a value that disagrees with the skeleton."""
DEPTH_SCALE_TOLERANCE = 1.5  # report when the skeleton suggests a scale this factor away
SIMULATED_MARKER = "SIMULATED.txt"  # written by the simulator at the root of its corpus

SKELETON_VALUES = 1 + N_ORIENTED_JOINTS * 14 + (N_JOINTS - N_ORIENTED_JOINTS) * 4  # 171
OBJECT_VALUES = 12
SKELETON_LAYOUT = (
    f"{SKELETON_VALUES} comma-separated numbers per line (frame, 11 joints x 14 values, "
    "4 joints x 4 values) and a last line END"
)
OBJECT_LAYOUT = (
    f"{OBJECT_VALUES} comma-separated numbers per line (frame, object id, x1, y1, x2, y2, "
    "6 transform values) and a last line END"
)
ACTIVITY_LABEL_LAYOUT = "lines video_id,activity,subjectN,1:type,2:type,...,"
LABELING_LAYOUT = "lines video_id,start,end,sub_activity,affordance of each object"

_ANNOTATIONS = re.compile(r"^Subject(\d+)_annotations$")
_VIDEO_FILE = re.compile(r"^(\d+)\.txt$")
_DEPTH_FILE = re.compile(r"^Depth_(\d+)\.png$")
_SEARCH_DEPTH = 3  # Subject*_annotations may lie in the root given or up to two folders below it

# Column indices of the skeleton line (column 0 is the frame number).
_ORIENTED = 1 + 14 * np.arange(N_ORIENTED_JOINTS)
ORIENTATION_COLS = _ORIENTED[:, None] + np.arange(9)  # (11, 9)
ORIENTATION_CONF_COLS = _ORIENTED + 9  # (11,)
_POS_ONLY = 1 + 14 * N_ORIENTED_JOINTS + 4 * np.arange(N_JOINTS - N_ORIENTED_JOINTS)
POSITION_COLS = np.concatenate([_ORIENTED[:, None] + 10 + np.arange(3), _POS_ONLY[:, None] + np.arange(3)])  # (15, 3)
POSITION_CONF_COLS = np.concatenate([_ORIENTED + 13, _POS_ONLY + 3])  # (15,)
HAND_JOINTS = [JOINT_INDEX["LEFT_HAND"], JOINT_INDEX["RIGHT_HAND"]]


class LayoutError(InputError):
    """The root given holds no CAD-120 annotations (a usage error at the command line)."""


@dataclass(frozen=True)
class VideoRef:
    """Where one video's files are. `root` is the folder holding the Subject*_annotations."""

    root: Path
    subject: int
    activity_folder: str
    video_id: str
    annotation_dir: Path
    depth_dir: Path | None
    depth_rawtext: Path | None = None  # <video_id>_rgbd.txt, used when there are no depth PNGs

    @property
    def skeleton_path(self) -> Path:
        return self.annotation_dir / f"{self.video_id}.txt"

    @property
    def activity_label_path(self) -> Path:
        return self.annotation_dir / "activityLabel.txt"

    @property
    def labeling_path(self) -> Path:
        return self.annotation_dir / "labeling.txt"

    def object_path(self, object_id: int) -> Path:
        return self.annotation_dir / f"{self.video_id}_obj{object_id}.txt"

    @property
    def subject_name(self) -> str:
        return subject_folder(self.subject)

    @property
    def simulated(self) -> bool:
        return (self.root / SIMULATED_MARKER).is_file()


@dataclass(frozen=True)
class ConversionResult:
    session_id: str
    out_path: Path
    frames: int
    warnings: tuple[str, ...]  # every finding, one line each (kept as the session's notes)
    problems: tuple[str, ...]  # the findings that mean the input is not valid (exit 1)
    seconds: float
    unplaced_objects: tuple[int, ...] = ()  # objects without a 3D centroid in any frame (Session.unplaced_objects)
    recoveries: tuple[str, ...] = ()  # the Recovery lines of files cut short (read as far as valid)


@dataclass
class Findings:
    """One-line messages about a video that still converts; problems are also in `messages`."""

    messages: list[str] = field(default_factory=list)
    problems: list[str] = field(default_factory=list)
    recoveries: list[Recovery] = field(default_factory=list)

    def note(self, text: str) -> None:
        self.messages.append(text)

    def recovered(self, recovery: Recovery) -> None:
        self.messages.append(recovery.line())
        self.recoveries.append(recovery)

    def problem(self, text: str) -> None:
        self.messages.append(text)
        self.problems.append(text)


# ---------------------------------------------------------------------------------------------
# Layout


def _levels(root: Path) -> Iterator[list[Path]]:
    """The folders one, two, ... _SEARCH_DEPTH levels below root, a level at a time, sorted."""
    level = [root]
    for _ in range(_SEARCH_DEPTH):
        level = sorted(child for folder in level for child in folder.iterdir() if child.is_dir())
        yield level


def _annotation_dirs(root: Path) -> list[tuple[Path, int]]:
    """The Subject<N>_annotations folders of the shallowest level that has any, with their N."""
    for level in _levels(root):
        found = [(p, int(match.group(1))) for p in level if (match := _ANNOTATIONS.match(p.name))]
        if found:
            return found
    return []


def _video_ids(activity_dir: Path) -> list[str]:
    """Skeleton files and the ids activityLabel.txt names (so a missing skeleton is reported)."""
    ids = {match.group(1) for p in activity_dir.iterdir() if (match := _VIDEO_FILE.match(p.name))}
    label_file = activity_dir / "activityLabel.txt"
    if label_file.is_file():
        for line in label_file.read_text(errors="replace").splitlines():
            token = line.split(",", 1)[0].strip()
            if token.isdigit():
                ids.add(token)
    return sorted(ids)


def find_videos(root: Path) -> list[VideoRef]:
    """Every video below `root`, sorted by subject, activity folder and video id."""
    root = Path(root)
    if not root.is_dir():
        raise LayoutError(root, None, "not a directory", "a CAD-120 root holding Subject<N>_annotations folders")
    annotation_dirs = _annotation_dirs(root)
    if not annotation_dirs:
        raise LayoutError(
            root,
            None,
            "no Subject<N>_annotations folder here or up to two folders below",
            "a CAD-120 root holding e.g. Subject1_annotations/<activity>/activityLabel.txt",
        )
    refs: list[VideoRef] = []
    for annotations_dir, subject in annotation_dirs:
        images = _sibling_dir(root, annotations_dir, f"Subject{subject}_rgbd_images")
        rawtext = _sibling_dir(root, annotations_dir, f"Subject{subject}_rgbd_rawtext")
        for activity_dir in sorted(p for p in annotations_dir.iterdir() if p.is_dir()):
            for video_id in _video_ids(activity_dir):
                depth = images / activity_dir.name / video_id if images is not None else None
                text = rawtext / activity_dir.name / f"{video_id}_rgbd.txt" if rawtext is not None else None
                refs.append(
                    VideoRef(
                        root=annotations_dir.parent,
                        subject=subject,
                        activity_folder=activity_dir.name,
                        video_id=video_id,
                        annotation_dir=activity_dir,
                        depth_dir=depth if depth is not None and depth.is_dir() else None,
                        depth_rawtext=text if text is not None and text.is_file() else None,
                    )
                )
    return sorted(refs, key=lambda r: (r.subject, r.activity_folder, r.video_id))


def _sibling_dir(root: Path, annotations: Path, name: str) -> Path | None:
    """The folder `name` beside the annotations, else the shallowest one below root (archives
    unpacked apart, each with its own top folder)."""
    beside = annotations.parent / name
    if beside.is_dir():
        return beside
    return next((p for level in _levels(root) for p in level if p.name == name), None)


def depth_images(ref: VideoRef) -> dict[int, Path]:
    """Frame number -> Depth_<frame>.png of a video (empty without depth images)."""
    if ref.depth_dir is None:
        return {}
    return {int(match.group(1)): p for p in ref.depth_dir.iterdir() if (match := _DEPTH_FILE.match(p.name))}


def depth_files(ref: VideoRef) -> list[Path]:
    """The depth source of a video: its Depth_<f>.png in frame order, else its raw text, else none."""
    images = depth_images(ref)
    if images:
        return [images[f] for f in sorted(images)]
    return [ref.depth_rawtext] if ref.depth_rawtext is not None else []


def source_files(ref: VideoRef) -> list[Path]:
    """The files the conversion of `ref` reads, in a fixed order (for digests and cache keys)."""
    files = [ref.activity_label_path, ref.labeling_path, ref.skeleton_path]
    files += sorted(ref.annotation_dir.glob(f"{ref.video_id}_obj*.txt"))
    return [p for p in files if p.is_file()] + depth_files(ref)


# ---------------------------------------------------------------------------------------------
# Text files


def _read_bytes(path: Path) -> bytes:
    try:
        return path.read_bytes()
    except FileNotFoundError:
        raise InputError(path, None, "file is missing") from None
    except OSError as exc:
        raise InputError(path, None, f"cannot read: {exc}", "a CAD-120 text file") from None


def _read_lines(path: Path) -> list[str]:
    """The lines of a small text file, without trailing blank lines."""
    lines = _read_bytes(path).decode("utf-8", errors="replace").splitlines()
    while lines and not lines[-1].strip():
        lines.pop()
    return lines


def _value_count(line: bytes) -> int:
    tokens = line.split(b",")
    return len(tokens) - (tokens[-1].strip() == b"")


def _parse_slowly(path: Path, body: bytes, n_values: int, layout: str) -> np.ndarray:
    """Parse line by line, raising InputError at the first bad line (the authoritative path)."""
    lines = body.decode("utf-8", errors="replace").splitlines()
    rows = []
    for number, line in enumerate(lines, start=1):
        tokens = line.rstrip().split(",")
        if tokens[-1].strip() == "":
            tokens.pop()
        if len(tokens) != n_values:
            raise InputError(path, number, f"{len(tokens)} values", layout)
        try:
            rows.append([float(t) for t in tokens])
        except ValueError:
            column = next(i for i, t in enumerate(tokens, start=1) if not _is_number(t))
            raise InputError(
                path, number, f"value {column} is {tokens[column - 1].strip()!r}, not a number", layout
            ) from None
    return np.array(rows, dtype=np.float64).reshape(len(lines), n_values)


def _is_number(token: str) -> bool:
    try:
        float(token)
    except ValueError:
        return False
    return True


_MAX_BLOCK = 1 << 30  # pyarrow's block size is an int32


def _parse_fast(data: bytes, stop: int, n_values: int) -> np.ndarray | None:
    """All lines of data[:stop] at once with pyarrow's CSV reader; None when anything looks off.

    A trailing comma (judged from the first line) makes one more, empty, column. The bytes are
    handed over without a copy, parsed as one block and turned into one row-major array by
    pyarrow (stacking the columns in numpy cost five times more).
    """
    import pyarrow as pa
    import pyarrow.compute as pc
    import pyarrow.csv as pacsv

    newline = data.find(b"\n", 0, stop)
    trailing = data[: stop if newline < 0 else newline].rstrip().endswith(b",")
    names = [f"c{i}" for i in range(n_values + trailing)]
    types = {name: pa.float64() for name in names[:n_values]}
    if trailing:
        types[names[-1]] = pa.string()
    try:
        table = pacsv.read_csv(
            pa.BufferReader(pa.py_buffer(memoryview(data)[:stop])),
            read_options=pacsv.ReadOptions(column_names=names, use_threads=False, block_size=min(stop + 1, _MAX_BLOCK)),
            parse_options=pacsv.ParseOptions(ignore_empty_lines=False, quote_char=False),
            convert_options=pacsv.ConvertOptions(column_types=types, strings_can_be_null=False),
        )
    except (pa.ArrowInvalid, pa.ArrowTypeError):
        return None
    if table.num_rows != data.count(b"\n", 0, stop) + 1:
        return None
    if trailing and (pc.max(pc.utf8_length(table.columns[-1])).as_py() or 0) > 0:
        return None
    (batch,) = table.select(range(n_values)).combine_chunks().to_batches()
    try:
        return np.asarray(batch.to_tensor(row_major=True))
    except pa.ArrowTypeError:  # a null: an empty field
        return None


def _stripped_stop(data: bytes, stop: int, chars: bytes | None = None) -> int:
    """len(data[:stop].rstrip(chars)) without copying data (a skeleton file is megabytes)."""
    while stop > 0:
        tail = data[max(0, stop - 4096) : stop]
        kept = len(tail.rstrip(chars))
        if kept:
            return stop - len(tail) + kept
        stop -= len(tail)
    return 0


def _last_line(data: bytes) -> tuple[int, int]:
    """(end, start): data[:end] is data without trailing whitespace, data[start:end] its last line."""
    end = _stripped_stop(data, len(data))
    return end, data.rfind(b"\n", 0, end) + 1


def _parse_complete_files(paths: list[Path], n_values: int, read: dict[Path, bytes]) -> list[np.ndarray] | None:
    """The values of several numeric files of one layout, parsed together in one pyarrow call
    (one call per file was markedly slower for 600-line object files: a call's fixed cost;
    bench/RESULTS.md, "bench/convert.py").

    None unless every file is readable, has data lines and a last line END, and all parse: then
    read_numeric_file of each would give the same values and no finding. Otherwise that is the
    way, file by file, to name the file and line of the first problem. The files' bytes are
    kept in `read` (for the source digest).
    """
    contents: list[bytes] = []
    parts: list[memoryview] = []
    rows: list[int] = []
    for path in paths:
        try:
            data = path.read_bytes()
        except OSError:
            return None
        end, last_start = _last_line(data)
        stop = _stripped_stop(data, last_start, b"\r\n")
        if data[last_start:end].rstrip() != b"END" or stop == 0:
            return None
        contents.append(data)
        parts.append(memoryview(data)[:stop])
        rows.append(data.count(b"\n", 0, stop) + 1)
    if not parts:
        return []
    joined = b"\n".join(parts)
    values = _parse_fast(joined, len(joined), n_values)
    if values is None:
        return None
    read.update(zip(paths, contents))
    return np.split(values, np.cumsum(rows)[:-1])


def read_numeric_file(
    path: Path, n_values: int, layout: str, findings: Findings, read: dict[Path, bytes] | None = None
) -> np.ndarray:
    """(N, n_values) float64 of a CAD-120 numeric file: one line per frame and a last line END.

    Without END the file is taken to be cut: complete lines are kept, a cut last line is
    dropped, and a Recovery says so (what comes after the cut is not known). The file's bytes
    are kept in `read` when given (for the source digest).
    """
    data = _read_bytes(path)
    if read is not None:
        read[path] = data
    end, last_start = _last_line(data)
    if end == 0:
        raise InputError(path, 1, "empty file", layout)
    last = data[last_start:end].rstrip()
    body_end = last_start  # the data lines are data[:body_end]
    if last != b"END":
        first = data[: data.find(b"\n")] if last_start else last
        if _value_count(last) == n_values and last.endswith(b",") == first.rstrip().endswith(b","):
            body_end = end
        lines = data.count(b"\n", 0, end) + 1
        kept = data.count(b"\n", 0, body_end) + (body_end == 0 or data[body_end - 1] != ord("\n"))
        findings.recovered(
            Recovery(
                str(path), f"line {lines} is cut and no END follows", kept, lines - kept, len(data) - body_end, None
            )
        )
    stop = _stripped_stop(data, body_end, b"\r\n")
    if stop == 0:
        raise InputError(path, 1, "no data lines", layout)
    values = _parse_fast(data, stop, n_values)
    if values is None:
        values = _parse_slowly(path, data[:stop], n_values, layout)
    return values


def _frame_numbers(path: Path, column: np.ndarray) -> np.ndarray:
    """The frame column as int64, checked to be whole numbers counting up by one."""
    with np.errstate(invalid="ignore"):
        frames = column.astype(np.int64)
    bad = np.flatnonzero(frames != column)
    if bad.size:
        raise InputError(
            path,
            int(bad[0]) + 1,
            f"frame number {column[bad[0]]:g} is not a whole number",
            "a whole frame number first",
        )
    jumps = np.flatnonzero(np.diff(frames) != 1)
    if jumps.size:
        i = int(jumps[0])
        raise InputError(
            path, i + 2, f"frame {frames[i + 1]} follows frame {frames[i]}", "consecutive frame numbers without gaps"
        )
    if frames[0] < 1:
        raise InputError(path, 1, f"first frame is {frames[0]}", "1-based frame numbers")
    return frames


@dataclass(frozen=True)
class VideoLabel:
    """The video's line of activityLabel.txt."""

    activity: str
    subject: str
    object_ids: tuple[int, ...]
    object_types: tuple[str, ...]


def read_activity_label(ref: VideoRef, findings: Findings) -> VideoLabel:
    path = ref.activity_label_path
    lines = _read_lines(path)
    if not lines:
        raise InputError(path, 1, "empty file", ACTIVITY_LABEL_LAYOUT)
    hits = [(n, line) for n, line in enumerate(lines, start=1) if line.split(",", 1)[0].strip() == ref.video_id]
    if not hits:
        raise InputError(
            path,
            None,
            f"no line for video {ref.video_id} among its {len(lines)} lines",
            f"{ACTIVITY_LABEL_LAYOUT} for every video",
        )
    if len(hits) > 1:
        raise InputError(
            path, hits[1][0], f"second line for video {ref.video_id} (first at line {hits[0][0]})", "one line per video"
        )
    number, line = hits[0]
    tokens = [t.strip() for t in line.strip().split(",")]
    if tokens[-1] == "":
        tokens.pop()
    if len(tokens) < 3:
        raise InputError(path, number, f"{len(tokens)} fields", ACTIVITY_LABEL_LAYOUT)
    ids: list[int] = []
    types: list[str] = []
    for token in tokens[3:]:
        key, _, kind = token.partition(":")
        if not key.isdigit() or kind not in OBJECT_TYPES:
            raise InputError(
                path, number, f"object field {token!r}", f"id:type with a type among {', '.join(OBJECT_TYPES)}"
            )
        if int(key) in ids:
            raise InputError(path, number, f"object id {key} given twice", "distinct object ids")
        ids.append(int(key))
        types.append(kind)
    activity = _activity(ref, tokens[1], path, number, findings)
    subject = tokens[2]
    if subject.lower() != ref.subject_name.lower():
        findings.note(f"{path}:{number}: subject {subject!r} in a {ref.subject_name} folder; using {ref.subject_name}")
    return VideoLabel(activity=activity, subject=ref.subject_name, object_ids=tuple(ids), object_types=tuple(types))


def _activity(ref: VideoRef, token: str, path: Path, number: int, findings: Findings) -> str:
    """The activity folder name; the folder decides when the file's (short) token disagrees."""
    from_folder = normalise_activity(ref.activity_folder)
    from_file = normalise_activity(token)
    if from_folder is not None:
        if from_file not in (None, from_folder):
            findings.note(f"{path}:{number}: activity {token!r} in folder {ref.activity_folder}; using the folder")
        return from_folder
    if from_file is None:
        findings.note(
            f"{path}:{number}: unknown activity {token!r} in folder {ref.activity_folder}; "
            f"kept as {ref.activity_folder!r}"
        )
        return ref.activity_folder
    return from_file


def read_labeling(ref: VideoRef, label: VideoLabel, frames: np.ndarray, findings: Findings) -> Labeling | None:
    """The video's ground-truth segments from labeling.txt, clipped to the frames read."""
    path = ref.labeling_path
    if not path.is_file():
        findings.note(f"{path}: missing; no ground-truth labels for video {ref.video_id}")
        return None
    lines = _read_lines(path)
    if not lines:
        raise InputError(path, 1, "empty file", LABELING_LAYOUT)
    k = len(label.object_ids)
    first, last = int(frames[0]), int(frames[-1])
    segments: list[SegmentLabel] = []
    previous_end = None
    for number, line in enumerate(lines, start=1):
        tokens = [t.strip() for t in line.strip().split(",")]
        if tokens[0] != ref.video_id:
            continue
        if tokens[-1] == "":
            tokens.pop()
        if len(tokens) != 4 + k:
            raise InputError(
                path, number, f"{len(tokens) - 4} affordances for {k} objects", f"{LABELING_LAYOUT} ({4 + k} fields)"
            )
        if not (tokens[1].isdigit() and tokens[2].isdigit()):
            raise InputError(path, number, f"frames {tokens[1]!r}, {tokens[2]!r}", "whole start and end frames")
        start, end = int(tokens[1]), int(tokens[2])
        if end < start:
            raise InputError(path, number, f"segment ends at frame {end} before its start {start}", "start <= end")
        if previous_end is not None and start <= previous_end:
            raise InputError(
                path,
                number,
                f"segment starts at frame {start}, inside the previous one (ends at {previous_end})",
                "segments in frame order",
            )
        if previous_end is not None and start > previous_end + 1:
            findings.note(f"{path}:{number}: frames {previous_end + 1}-{start - 1} have no label")
        previous_end = end
        sub_activity = tokens[3]
        if sub_activity not in SUB_ACTIVITY_INDEX:
            raise InputError(
                path, number, f"unknown sub-activity {sub_activity!r}", f"one of {', '.join(SUB_ACTIVITY_INDEX)}"
            )
        affordances = tuple(tokens[4:])
        for kind, affordance in zip(label.object_types, affordances):
            if affordance not in AFFORDANCE_INDEX:
                raise InputError(
                    path, number, f"unknown affordance {affordance!r}", f"one of {', '.join(AFFORDANCE_INDEX)}"
                )
            if affordance not in TYPE_AFFORDANCES[kind]:
                findings.note(
                    f"{path}:{number}: affordance {affordance!r} for a {kind}, which takes "
                    f"{', '.join(sorted(TYPE_AFFORDANCES[kind]))}"
                )
        if start > last or end < first:
            findings.note(
                f"{path}:{number}: segment {start}-{end} lies outside the frames read ({first}-{last}); dropped"
            )
            continue
        if start < first or end > last:
            findings.note(f"{path}:{number}: segment {start}-{end} clipped to the frames read ({first}-{last})")
        segments.append(SegmentLabel(max(start, first), min(end, last), sub_activity, affordances))
    if not segments:
        findings.note(f"{path}: no segments for video {ref.video_id}; no ground-truth labels")
        return None
    return Labeling("ground_truth", "ground_truth", label.activity, label.object_ids, tuple(segments))


def read_objects(
    ref: VideoRef, label: VideoLabel, frames: np.ndarray, findings: Findings, read: dict[Path, bytes]
) -> np.ndarray:
    """(N, K, 12) object file values aligned with the skeleton's frames (the files' bytes kept in `read`)."""
    n = len(frames)
    out = np.empty((n, len(label.object_ids), OBJECT_VALUES))
    paths = [ref.object_path(object_id) for object_id in label.object_ids]
    parsed = _parse_complete_files(paths, OBJECT_VALUES, read)
    for j, (object_id, path) in enumerate(zip(label.object_ids, paths)):
        values = (
            parsed[j] if parsed is not None else read_numeric_file(path, OBJECT_VALUES, OBJECT_LAYOUT, findings, read)
        )
        if len(values) < n:
            raise InputError(
                path,
                len(values) + 1,
                f"object file ends after {len(values)} frames, the skeleton has {n}",
                "one line per skeleton frame",
            )
        if len(values) > n:
            findings.note(f"{path}: {len(values)} lines for {n} skeleton frames; extra lines ignored")
            values = values[:n]
        object_frames = _frame_numbers(path, values[:, 0])
        if object_frames[0] != frames[0]:
            raise InputError(
                path,
                1,
                f"first frame is {object_frames[0]}, the skeleton's is {frames[0]}",
                "the skeleton's frame numbers",
            )
        wrong_id = np.flatnonzero(values[:, 1] != object_id)
        if wrong_id.size:
            findings.note(
                f"{path}:{int(wrong_id[0]) + 1}: object id {values[wrong_id[0], 1]:g} in the file of object "
                f"{object_id}; using {object_id}"
            )
        out[:, j] = values
    return out


# ---------------------------------------------------------------------------------------------
# Session


def box_flags(boxes: np.ndarray) -> np.ndarray:
    """FLAG_BOX_VALID for non-degenerate boxes inside the image, FLAG_LOST for boxes that are
    degenerate, non-finite or entirely off the image (the tracker lost the object)."""
    x1, y1, x2, y2 = np.moveaxis(boxes, -1, 0)
    finite = np.isfinite(boxes).all(axis=-1)
    with np.errstate(invalid="ignore"):
        proper = finite & (x2 > x1) & (y2 > y1)
        on_image = (x2 > 0) & (y2 > 0) & (x1 < IMAGE_WIDTH) & (y1 < IMAGE_HEIGHT)
        inside = (x1 >= 0) & (y1 >= 0) & (x2 <= IMAGE_WIDTH) & (y2 <= IMAGE_HEIGHT)
    flags = np.where(proper & inside, m.FLAG_BOX_VALID, 0) | np.where(proper & on_image, 0, m.FLAG_LOST)
    return flags.astype(np.uint8)


def held_mask(labeling: Labeling | None, frames: np.ndarray, k: int) -> np.ndarray:
    """(N, K) True where the ground truth has the object in a hand (moving, pouring, ...)."""
    held = np.zeros((len(frames), k), dtype=bool)
    if labeling is None:
        return held
    first = int(frames[0])
    for s in labeling.segments:
        held[s.start_frame - first : s.end_frame - first + 1] |= np.array(
            [a in HELD_AFFORDANCES for a in s.affordances]
        )
    return held


def report_depth_scale(ref: VideoRef, check: ScaleCheck | None, depth_scale: float, findings: Findings) -> None:
    """A problem when the skeleton suggests a depth scale far from the one used."""
    if check is None:
        findings.note(f"{ref.depth_dir}: too few lifted objects near a hand to check the depth scale")
        return
    objects = "held objects" if check.basis == "held" else "objects in the frames they come closest to a hand"
    ratio = max(check.suggested / depth_scale, depth_scale / check.suggested)
    if ratio > DEPTH_SCALE_TOLERANCE:
        findings.problem(
            f"{ref.depth_dir}: depth scale {depth_scale:g} looks wrong: {objects} lie a median "
            f"{check.distance_mm / 10:.0f} cm from the nearer hand; the skeleton suggests about {check.suggested:.3g} "
            f"(expected --depth-scale near {check.suggested:.3g})"
        )
    else:
        findings.note(
            f"depth scale {depth_scale:g} checked: {objects} lie a median {check.distance_mm / 10:.1f} cm "
            "from the nearer hand"
        )


def lift_video_objects(
    ref: VideoRef,
    frames: np.ndarray,
    boxes: np.ndarray,
    usable: np.ndarray,
    hands_mm: np.ndarray,
    labeling: Labeling | None,
    object_types: tuple[str, ...],
    depth_scale: float,
    findings: Findings,
) -> tuple[np.ndarray, np.ndarray]:
    """Object centroids and extents (N, K, 3), OpenNI mm, from the video's depth PNGs (checking
    their scale against the hands) or its raw text; NaN without a depth source. The objects'
    types (activityLabel.txt) give the flat ones their footprints (depth_lift.TYPICAL_FOOTPRINT_MM)."""
    n, k = boxes.shape[:2]
    images = depth_images(ref)
    if k and images:
        paths = [images.get(int(f)) for f in frames]
        missing = sum(p is None for p in paths)
        if missing:
            findings.note(
                f"{ref.depth_dir}: no Depth_<f>.png for {missing} of {n} frames; their objects have no 3D position"
            )
        centroids, extents = lift_objects(png_depth(paths, usable), boxes, usable, depth_scale, object_types)
        report_depth_scale(
            ref,
            check_depth_scale(centroids, hands_mm, held_mask(labeling, frames, k), depth_scale),
            depth_scale,
            findings,
        )
        return centroids, extents
    if k and ref.depth_rawtext is not None:
        findings.note(
            f"{ref.depth_rawtext}: depth in millimetres from the raw text (--depth-scale applies to PNGs only)"
        )
        positions = {int(f): i for i, f in enumerate(frames)}
        return lift_objects(rawtext_depth(ref.depth_rawtext, positions), boxes, usable, 1.0, object_types)
    if k:
        findings.note(f"no depth images for video {ref.video_id}: object centroids and extents are unknown")
    return np.full((n, k, 3), np.nan), np.full((n, k, 3), np.nan)


def read_video(
    ref: VideoRef, rate_hz: float = DEFAULT_RATE_HZ, depth_scale: float = DEFAULT_DEPTH_SCALE, strict: bool = False
) -> tuple[Session, list[str]]:
    """One video as a Session, with one-line findings; InputError when its input is invalid.

    The findings that mean invalid input (a wrong depth scale) are also listed in
    session.extra["problems"]. A file cut short is read as far as valid (session.info.recovered),
    or refused with DamagedInput when strict.
    """
    findings = Findings()
    read: dict[Path, bytes] = {}  # the numeric files' bytes: the source digest hashes them without reading them again
    skeleton = read_numeric_file(ref.skeleton_path, SKELETON_VALUES, SKELETON_LAYOUT, findings, read)
    frames = _frame_numbers(ref.skeleton_path, skeleton[:, 0])
    label = read_activity_label(ref, findings)
    n = len(frames)
    objects = read_objects(ref, label, frames, findings, read)
    labeling = read_labeling(ref, label, frames, findings)
    if strict and findings.recoveries:
        raise DamagedInput(findings.recoveries[0].path, findings.recoveries[0].damage)

    joints_mm = np.ascontiguousarray(skeleton[:, POSITION_COLS])  # (N, 15, 3)
    tracked = np.any(joints_mm != 0, axis=(1, 2))
    joints_mm[~tracked] = np.nan
    if not tracked.all():
        findings.note(
            f"{ref.skeleton_path}: no person tracked in {int((~tracked).sum())} of {n} frames (all joints zero)"
        )
    boxes = objects[:, :, 2:6]
    flags = box_flags(boxes)
    centroids_mm, extents_mm = lift_video_objects(
        ref,
        frames,
        boxes,
        (flags & m.FLAG_LOST) == 0,
        joints_mm[:, HAND_JOINTS],
        labeling,
        label.object_types,
        depth_scale,
        findings,
    )
    lifted = np.isfinite(centroids_mm).all(axis=-1)
    flags = flags | np.where(lifted, m.FLAG_CENTROID | m.FLAG_EXTENT, 0).astype(np.uint8)

    info = SessionInfo(
        session_id=ref.video_id,
        subject=label.subject,
        activity=label.activity,
        object_ids=label.object_ids,
        object_types=label.object_types,
        source="simulated-cad120" if ref.simulated else "cad120",
        source_digest=sha256_files(source_files(ref), read),
        rate_hz=float(rate_hz),
        simulated=ref.simulated,
        has_depth=bool(lifted.any()),
        notes=tuple(findings.messages),
        recovered=bool(findings.recoveries),
        dropped_messages=sum(r.dropped_messages or 0 for r in findings.recoveries) if findings.recoveries else None,
    )
    session = Session(
        info=info,
        frames=frames,
        stamps_ns=np.rint((frames - 1) * 1e9 / rate_hz).astype(np.int64),
        tracked=tracked,
        joint_positions=openni_mm_to_canonical(joints_mm),
        joint_confidence=np.ascontiguousarray(skeleton[:, POSITION_CONF_COLS]),
        joint_orientations=np.ascontiguousarray(skeleton[:, ORIENTATION_COLS]),
        orientation_confidence=np.ascontiguousarray(skeleton[:, ORIENTATION_CONF_COLS]),
        object_boxes=np.ascontiguousarray(boxes),
        object_transforms=np.ascontiguousarray(objects[:, :, 6:12]),
        object_centroids=openni_mm_to_canonical(centroids_mm),
        object_extents=np.abs(openni_mm_to_canonical(extents_mm)),
        object_flags=flags,
        ground_truth=labeling,
        extra={"problems": list(findings.problems)},
    )
    return session, list(findings.messages)


def convert_video(
    ref: VideoRef,
    out_path: Path,
    rate_hz: float = DEFAULT_RATE_HZ,
    depth_scale: float = DEFAULT_DEPTH_SCALE,
    strict: bool = False,
) -> ConversionResult:
    """Read one video and write its session MCAP (atomically) at out_path."""
    started = time.perf_counter()
    session, warnings = read_video(ref, rate_hz=rate_hz, depth_scale=depth_scale, strict=strict)
    write_session_mcap(Path(out_path), session)
    return ConversionResult(
        session_id=session.info.session_id,
        out_path=Path(out_path),
        frames=session.n_frames,
        warnings=tuple(warnings),
        problems=tuple(session.extra["problems"]),
        seconds=time.perf_counter() - started,
        unplaced_objects=tuple(session.unplaced_objects()),
        recoveries=tuple(recovery_notes(warnings)),
    )


def output_path(out_dir: Path, ref: VideoRef) -> Path:
    """DIR/<SubjectN>/<activity_folder>/<video_id>.mcap"""
    return Path(out_dir) / ref.subject_name / ref.activity_folder / f"{ref.video_id}.mcap"
