"""The in-memory form of one session: what a session MCAP holds, as numpy arrays over frames.

Every reader (CAD-120 text, ROS bags, session MCAP) produces a `Session`; every writer consumes
one. Arrays are indexed by frame position (0..N-1); `frames` holds the source's 1-based frame
numbers. Positions are canonical metres (stages.geometry); NaN marks a value that is unknown.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass, field

import numpy as np

from schemas.vocab import N_JOINTS, N_ORIENTED_JOINTS


@dataclass(frozen=True)
class SegmentLabel:
    """Frames start_frame..end_frame (1-based, inclusive) with one sub-activity and one
    affordance per object (in the session's object order)."""

    start_frame: int
    end_frame: int
    sub_activity: str
    affordances: tuple[str, ...]
    score: float = math.nan

    @property
    def length(self) -> int:
        return self.end_frame - self.start_frame + 1


@dataclass(frozen=True)
class Labeling:
    """A temporal segmentation with labels: the ground truth, or what a method detected."""

    method: str
    segmentation: str
    activity: str
    object_ids: tuple[int, ...]
    segments: tuple[SegmentLabel, ...]


INSTRUCTION_KINDS = ("pour", "door")


@dataclass(frozen=True)
class Instruction:
    """What the robot is asked at `stamp_ns` (schemas/msg/Instruction.msg): a robot log's
    /instructions, kept in its session."""

    stamp_ns: int
    kind: str  # "pour" | "door"
    object_id: int = 0  # the object it is about; 0: none known


def in_stamp_order(instructions: Iterable[Instruction]) -> tuple[Instruction, ...]:
    """Instructions sorted by stamp (then kind and object: one order whatever the source's)."""
    return tuple(sorted(instructions, key=lambda i: (i.stamp_ns, i.kind, i.object_id)))


@dataclass(frozen=True)
class SessionInfo:
    session_id: str
    subject: str
    activity: str
    object_ids: tuple[int, ...]
    object_types: tuple[str, ...]
    source: str
    source_digest: str
    rate_hz: float
    simulated: bool = False
    has_depth: bool = False
    notes: tuple[str, ...] = ()
    # a damaged recording read as far as valid (stages.recovery): what was lost, None if unknown
    recovered: bool = False
    dropped_messages: int | None = None
    lost_seconds: float | None = None
    # what a robot was asked during the session (/instructions), in stamp order; none for most
    instructions: tuple[Instruction, ...] = ()


# the per-frame arrays of a Session besides its frame numbers and stamps
FRAME_ARRAYS = (
    "tracked",
    "joint_positions",
    "joint_confidence",
    "joint_orientations",
    "orientation_confidence",
    "object_boxes",
    "object_transforms",
    "object_centroids",
    "object_extents",
    "object_flags",
)


@dataclass
class Session:
    """One recording. Shapes: N frames, K objects, 15 joints (11 with orientation)."""

    info: SessionInfo
    frames: np.ndarray  # (N,) int64, 1-based source frame numbers, increasing
    stamps_ns: np.ndarray  # (N,) int64
    tracked: np.ndarray  # (N,) bool: the tracker had the person
    joint_positions: np.ndarray  # (N, 15, 3) float64 metres, canonical
    joint_confidence: np.ndarray  # (N, 15) float64
    joint_orientations: np.ndarray  # (N, 11, 9) float64, verbatim from the source (NaN if none)
    orientation_confidence: np.ndarray  # (N, 11) float64
    object_boxes: np.ndarray  # (N, K, 4) float64 pixels x1, y1, x2, y2
    object_transforms: np.ndarray  # (N, K, 6) float64, verbatim
    object_centroids: np.ndarray  # (N, K, 3) float64 metres, canonical; NaN unknown
    object_extents: np.ndarray  # (N, K, 3) float64 metres; NaN unknown
    object_flags: np.ndarray  # (N, K) uint8, schemas.messages.FLAG_* bits
    ground_truth: Labeling | None = None
    extra: dict = field(default_factory=dict)  # reader-specific details, never written

    @property
    def n_frames(self) -> int:
        return int(self.frames.shape[0])

    @property
    def instructions(self) -> tuple[Instruction, ...]:
        return self.info.instructions

    @property
    def n_objects(self) -> int:
        return len(self.info.object_ids)

    def frame_arrays(self, index: np.ndarray) -> dict[str, np.ndarray]:
        """The per-frame arrays (FRAME_ARRAYS) at the frames `index` picks, as new arrays."""
        return {name: getattr(self, name)[index] for name in FRAME_ARRAYS}

    def unplaced_objects(self) -> list[int]:
        """Ids of the objects without a 3D centroid in any frame (no depth image covered them)."""
        placed = np.isfinite(self.object_centroids).all(axis=2).any(axis=0)
        return [oid for oid, known in zip(self.info.object_ids, placed.tolist()) if not known]

    def validate(self) -> None:
        """Raise ValueError when array shapes disagree (a programming error, not bad input)."""
        n, k = self.n_frames, self.n_objects
        expected = {
            "stamps_ns": (n,),
            "tracked": (n,),
            "joint_positions": (n, N_JOINTS, 3),
            "joint_confidence": (n, N_JOINTS),
            "joint_orientations": (n, N_ORIENTED_JOINTS, 9),
            "orientation_confidence": (n, N_ORIENTED_JOINTS),
            "object_boxes": (n, k, 4),
            "object_transforms": (n, k, 6),
            "object_centroids": (n, k, 3),
            "object_extents": (n, k, 3),
            "object_flags": (n, k),
        }
        for name, shape in expected.items():
            got = getattr(self, name).shape
            if got != shape:
                raise ValueError(f"Session {self.info.session_id}: {name} has shape {got}, expected {shape}")
        if len(self.info.object_types) != k:
            raise ValueError(f"Session {self.info.session_id}: {k} object ids but {len(self.info.object_types)} types")


def empty_object_arrays(n: int, k: int) -> dict[str, np.ndarray]:
    """Object arrays for n frames and k objects with every value unknown."""
    return {
        "object_boxes": np.full((n, k, 4), np.nan),
        "object_transforms": np.full((n, k, 6), np.nan),
        "object_centroids": np.full((n, k, 3), np.nan),
        "object_extents": np.full((n, k, 3), np.nan),
        "object_flags": np.zeros((n, k), dtype=np.uint8),
    }
