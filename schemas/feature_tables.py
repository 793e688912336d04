"""Arrow schemas of the segment feature tables, and the catalogue of their feature columns.

Six tables, one per node or edge kind of the ATCRF graph (paper section 6, FEATURES_SPEC.md 3):

| kind               | one row per                                   | raw | additive-only |
|--------------------|-----------------------------------------------|-----|---------------|
| object             | (segment, object)                             | 18  | 17            |
| skeleton           | segment (the sub-activity node)               | 65  | 55            |
| object_object      | (segment, ordered object pair i != j)         | 20  | 12            |
| skeleton_object    | (segment, object)                             | 30  | 18            |
| temporal_object    | (segment t -> t + 1, object)                  | 5   | 2             |
| temporal_skeleton  | segment t -> t + 1                            | 18  | 6             |

Binned sizes are 10 x raw (`N_BINS`). Each feature column carries field metadata
`atcrf.feature_class` = `additive` | `non_additive` | `single_frame` (see `FeatureClass`) and
`atcrf.unit`; each schema carries `atcrf.kind`, `atcrf.raw_size`, `atcrf.binned_size` and
`atcrf.additive_only_size`. Quantities are canonical metres (z up), pixels, degrees or frames.

The skeleton joints are the paper's list (section 6: neck, torso, both shoulders, both hands),
taken relative to the head; the original code used other lists (FEATURES_SPEC 1.2 and 10.9).
Columns name the hands (and the shoulder and foot on each side) by role, not by side:
`active_*` is the hand that acts or holds and the limbs on its side, `other_*` the rest
(stages.features.frame decides the active hand online and mirrors the scene where it is the left).
The definitions of every column are in stages/features/segment.py.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    import pyarrow as pa

N_BINS = 10

ADDITIVE = "additive"
NON_ADDITIVE = "non_additive"
SINGLE_FRAME = "single_frame"
FEATURE_CLASSES = (ADDITIVE, NON_ADDITIVE, SINGLE_FRAME)
"""`FeatureClass` values:
- additive: a sum over the segment's sampled frames (or steps between them) of a per-frame term
  (for a temporal edge, over the steps between the two middle frames), so its value over two
  adjacent spans is the sum of its values over each; prefix sums give it for any segment in O(1)
  (stages.features.prefix). These are the integral-sum features of FEATURES_SPEC 3.7;
- single_frame: a per-frame value at one frame fixed by the segment's bounds (first, middle, last),
  or a linear combination of two such values; O(1) by lookup;
- non_additive: any other function of several frames (a norm of a displacement, min, max,
  percentile, a ratio of two sums such as a displacement per elapsed frame); needs a pass over
  the segment or is not a sum. The additive-only model drops them.
"""

FEATURE_JOINTS: tuple[str, ...] = ("NECK", "TORSO", "RIGHT_SHOULDER", "LEFT_SHOULDER", "RIGHT_HAND", "LEFT_HAND")
"""The paper's skeleton joints (section 6), in feature order; schemas.vocab.JOINTS names. The
right-side joints play the active role once a scene is mirrored where the left hand is active."""

FEATURE_JOINT_ROLES: tuple[str, ...] = (
    "neck",
    "torso",
    "active_shoulder",
    "other_shoulder",
    "active_hand",
    "other_hand",
)
"""The column name of each of FEATURE_JOINTS (by role: see the module docstring)."""

LIMB_ROLES: tuple[str, ...] = ("active_hand", "other_hand", "active_foot", "other_foot")
"""The body-pose limbs relative to the torso, in feature order (the foot on each hand's side)."""

HAND_ROLES: tuple[str, ...] = ("active_hand", "other_hand")

KINDS: tuple[str, ...] = (
    "object",
    "skeleton",
    "object_object",
    "skeleton_object",
    "temporal_object",
    "temporal_skeleton",
)
"""Table kinds, in the order of stages.crf.graph.FeatureSizes."""

OBJECT_KINDS = frozenset({"object", "skeleton_object", "temporal_object"})
"""Kinds with one row per object (key column `object_id`)."""

TEMPORAL_KINDS = frozenset({"temporal_object", "temporal_skeleton"})
"""Kinds with one row per consecutive segment pair (`segment` is the earlier one)."""


@dataclass(frozen=True)
class FeatureColumn:
    name: str
    feature_class: str  # one of FEATURE_CLASSES
    unit: str


def _columns(spec: list[tuple[str, str, str]]) -> tuple[FeatureColumn, ...]:
    return tuple(FeatureColumn(n, c, u) for n, c, u in spec)


def _object_columns() -> tuple[FeatureColumn, ...]:
    spec = [(f"box_{c}", SINGLE_FRAME, "px") for c in ("x1", "y1", "x2", "y2")]
    spec += [(f"transform_t{i}", SINGLE_FRAME, "verbatim") for i in range(1, 7)]
    spec += [(f"centroid_{a}", SINGLE_FRAME, "m") for a in "xyz"]
    spec += [(f"displacement_{a}", ADDITIVE, "m") for a in "xyz"]
    spec += [("distance_moved", ADDITIVE, "m"), ("displacement_norm", NON_ADDITIVE, "m")]
    return _columns(spec)


def _skeleton_columns() -> tuple[FeatureColumn, ...]:
    joints = FEATURE_JOINT_ROLES
    spec = [(f"{j}_rel_head_{a}", SINGLE_FRAME, "m") for j in joints for a in "xyz"]
    spec += [(f"{j}_displacement_{a}", ADDITIVE, "m") for j in joints for a in "xyz"]
    spec += [(f"{j}_distance_moved", ADDITIVE, "m") for j in joints]
    spec += [(f"{j}_displacement_norm", NON_ADDITIVE, "m") for j in joints]
    spec += [(f"{j}_rel_torso_{a}", SINGLE_FRAME, "m") for j in LIMB_ROLES for a in "xyz"]
    spec += [("torso_lean", SINGLE_FRAME, "deg")]
    spec += [(f"{h}_height_rel_head_p{p}", NON_ADDITIVE, "m") for h in HAND_ROLES for p in (10, 90)]
    return _columns(spec)


_AT_FRAMES = ("first", "middle", "last")
_EXTREMES = ("min", "max")


def _object_object_columns() -> tuple[FeatureColumn, ...]:
    values = [("dx", "m"), ("dy", "m"), ("dz", "m"), ("distance", "m")]
    spec = [(f"{at}_{v}", SINGLE_FRAME, u) for at in _AT_FRAMES for v, u in values]
    spec += [(f"{ex}_{v}", NON_ADDITIVE, u) for ex in _EXTREMES for v, u in values]
    return _columns(spec)


def _skeleton_object_columns() -> tuple[FeatureColumn, ...]:
    joints = FEATURE_JOINT_ROLES
    spec = [(f"{at}_{j}_distance", SINGLE_FRAME, "m") for at in _AT_FRAMES for j in joints]
    spec += [(f"{ex}_{j}_distance", NON_ADDITIVE, "m") for ex in _EXTREMES for j in joints]
    return _columns(spec)


def _temporal_object_columns() -> tuple[FeatureColumn, ...]:
    return _columns(
        [
            ("vertical_displacement", ADDITIVE, "m"),
            ("vertical_displacement_per_frame", NON_ADDITIVE, "m/frame"),
            ("distance", NON_ADDITIVE, "m"),
            ("distance_per_frame", NON_ADDITIVE, "m/frame"),
            ("distance_moved", ADDITIVE, "m"),
        ]
    )


def _temporal_skeleton_columns() -> tuple[FeatureColumn, ...]:
    joints = FEATURE_JOINT_ROLES
    spec = [(f"{j}_distance", NON_ADDITIVE, "m") for j in joints]
    spec += [(f"{j}_distance_per_frame", NON_ADDITIVE, "m/frame") for j in joints]
    spec += [(f"{j}_distance_moved", ADDITIVE, "m") for j in joints]
    return _columns(spec)


FEATURE_COLUMNS: dict[str, tuple[FeatureColumn, ...]] = {
    "object": _object_columns(),
    "skeleton": _skeleton_columns(),
    "object_object": _object_object_columns(),
    "skeleton_object": _skeleton_object_columns(),
    "temporal_object": _temporal_object_columns(),
    "temporal_skeleton": _temporal_skeleton_columns(),
}


def column_names(kind: str, additive_only: bool = False) -> tuple[str, ...]:
    """Feature column names of one kind, in array order; `additive_only` drops non-additive ones."""
    return tuple(c.name for c in FEATURE_COLUMNS[kind] if not (additive_only and c.feature_class == NON_ADDITIVE))


def raw_sizes(additive_only: bool = False) -> dict[str, int]:
    return {kind: len(column_names(kind, additive_only)) for kind in KINDS}


def key_columns(kind: str) -> tuple[str, ...]:
    """The columns that identify a row, in sort order."""
    keys = ["session_id", "segment"]
    if kind in OBJECT_KINDS:
        keys.append("object_id")
    if kind == "object_object":
        keys += ["object_id", "other_object_id"]
    return tuple(keys)


def feature_table_schema(kind: str, columns: tuple[str, ...] | None = None) -> pa.Schema:
    """Schema of one feature table: key and information columns, then the feature columns
    (`columns`, default all of the kind, e.g. `column_names(kind, additive_only=True)`)."""
    import pyarrow as pa

    catalogue = {c.name: c for c in FEATURE_COLUMNS[kind]}
    names = column_names(kind) if columns is None else tuple(columns)
    unknown = [n for n in names if n not in catalogue]
    if unknown:
        raise ValueError(f"feature_table_schema({kind!r}): unknown columns {unknown}")
    fields = [
        pa.field("session_id", pa.string(), nullable=False),
        pa.field("subject", pa.string(), nullable=False),
        pa.field(
            "segment",
            pa.int32(),
            nullable=False,
            metadata={"atcrf.doc": "0-based; the earlier segment for temporal kinds"},
        ),
    ]
    if kind in OBJECT_KINDS or kind == "object_object":
        fields.append(pa.field("object_id", pa.int32(), nullable=False))
    if kind == "object_object":
        fields.append(pa.field("other_object_id", pa.int32(), nullable=False))
    if kind in TEMPORAL_KINDS:
        fields += [
            pa.field("middle_frame", pa.int64(), nullable=False),
            pa.field("next_middle_frame", pa.int64(), nullable=False),
        ]
    else:
        fields += [
            pa.field("start_frame", pa.int64(), nullable=False),
            pa.field("middle_frame", pa.int64(), nullable=False),
            pa.field("end_frame", pa.int64(), nullable=False),
            pa.field("n_sampled", pa.int32(), nullable=False),
        ]
    if kind in ("object", "skeleton_object", "object_object", "temporal_object"):
        fields.append(
            pa.field(
                "centroid_imputed_fraction",
                pa.float64(),
                nullable=False,
                metadata={
                    "atcrf.doc": "share of the segment's sampled frames whose centroid was carried from another frame "
                    "(edges: the larger over the two objects or the two segments)"
                },
            )
        )
    for name in names:
        column = catalogue[name]
        fields.append(
            pa.field(
                name, pa.float64(), metadata={"atcrf.feature_class": column.feature_class, "atcrf.unit": column.unit}
            )
        )
    n_additive_only = sum(1 for n in names if catalogue[n].feature_class != NON_ADDITIVE)
    metadata = {
        "atcrf.kind": kind,
        "atcrf.raw_size": str(len(names)),
        "atcrf.binned_size": str(N_BINS * len(names)),
        "atcrf.additive_only_size": str(n_additive_only),
        "atcrf.keys": ",".join(key_columns(kind)),
    }
    return pa.schema(fields, metadata=metadata)


def feature_columns_of(schema: pa.Schema) -> tuple[str, ...]:
    """The feature columns of a feature table schema (fields carrying `atcrf.feature_class`)."""
    return tuple(f.name for f in schema if f.metadata and b"atcrf.feature_class" in f.metadata)
