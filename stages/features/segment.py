"""Raw segment features: node features (object, sub-activity) and edge features (object-object,
skeleton-object, temporal object, temporal skeleton), paper section 6, laid out as in
schemas.feature_tables.FEATURE_COLUMNS.

A segment's "first", "middle" and "last" frames are its sampled frames of rank 0, (n - 1) // 2 and
n - 1 (stages.features.stride; one middle for nodes and edges, where the original used n // 2 for
nodes). Definitions, per kind (x = object centroid, p = joint, l = joint relative to the head):

- object: box, SIFT transform and x at the middle frame; displacement x(last) - x(first) (3);
  distance moved = summed step length over the sampled frames; |displacement|.
Hands, and the shoulders and feet on their sides, are named by role (active, other), not by side:
a segment whose active hand is the left (decided online at its last frame) is computed on the
mirror image of the scene (stages.features.frame), a temporal edge on its later segment's.

- skeleton, for each of the paper's joints (FEATURE_JOINTS): l at the middle frame (3),
  l(last) - l(first) (3), distance moved of l, |l(last) - l(first)|; then the Sung et al. body-pose
  and hand-position block at the middle frame: hands and feet relative to the torso (12) and the
  torso lean angle; and the 10th and 90th percentiles of each hand's height relative to the head
  over the segment (4). The original's hand-height percentiles are constant zeros (a disabled frame
  history, FEATURES_SPEC 3.2.1); here they are computed.
- object_object, ordered pair (i, j): g = [x_i - x_j, |x_i - x_j|] at the first, middle and last
  frames, and its component-wise min and max over the sampled frames (no FLT_MIN bug, 3.3).
- skeleton_object: |p_j - x_o| for each joint at the first, middle and last frames, min and max.
- temporal_object (t -> t + 1), between the middle frames m1, m2: dz = x_z(m2) - x_z(m1), dz / df,
  |x(m2) - x(m1)|, that / df, with df = the difference of the source frame numbers of m2 and m1;
  then the distance moved from m1 to m2 (summed step length over m1, m1 + stride, ..., m2).
- temporal_skeleton: |l_j(m2) - l_j(m1)| per joint, then each / df, then the distance moved of
  each l_j from m1 to m2 as for objects.
The additive columns (FEATURES_SPEC 3.7's integral sums) are the node displacements and distances
moved and, on temporal edges, dz and the distances moved; the ratios over df are not additive.

Where FEATURES_SPEC and the paper differ, this follows the paper: the paper's joint list and
head-relative skeleton features (the code used 7 world joints), plain Euclidean distances (the code
squared them; binning makes this moot for non-negative values), totals rather than per-frame values
for node distance and displacement ("total displacement and the total distance moved"), no division
of min/max by the segment length, the temporal normalisation by elapsed source frames (so it does
not depend on the stride), and temporal edges between every pair of consecutive segments (the
code dropped those into the last segments, 5.2).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING

import numpy as np

from schemas.feature_tables import (
    KINDS,
    OBJECT_KINDS,
    TEMPORAL_KINDS,
    column_names,
    feature_columns_of,
    feature_table_schema,
)
from stages.errors import AtcrfError
from stages.features.frame import FrameQuantities, frame_quantities, mirror_frames
from stages.features.stride import DEFAULT_STRIDE, SampledSegments, StridedPathLength, check_stride
from stages.session import Session

if TYPE_CHECKING:
    import pyarrow as pa


class SegmentationError(AtcrfError):
    """A segmentation does not fit its session."""


def segment_positions(
    frames: np.ndarray, segments: Sequence[tuple[int, int]], session_id: str
) -> tuple[np.ndarray, np.ndarray]:
    """0-based positions of 1-based inclusive (start_frame, end_frame) pairs, which must be frame
    numbers of the session, ordered and non-overlapping."""
    pairs = np.asarray(segments, dtype=np.int64).reshape(-1, 2)
    if pairs.shape[0] == 0:
        raise SegmentationError(f"session {session_id}: the segmentation has no segments")
    position = np.searchsorted(frames, pairs)
    inside = (position < frames.shape[0]) & (frames[np.minimum(position, frames.shape[0] - 1)] == pairs)
    bad = np.flatnonzero(~inside.all(axis=1) | (pairs[:, 1] < pairs[:, 0]))
    if bad.size:
        i = int(bad[0])
        raise SegmentationError(
            f"session {session_id}: segment {i} = frames {pairs[i, 0]}..{pairs[i, 1]} (expected start <= end, both "
            f"frame numbers of the session, {frames[0]}..{frames[-1]})"
        )
    overlap = np.flatnonzero(position[1:, 0] <= position[:-1, 1])
    if overlap.size:
        i = int(overlap[0]) + 1
        raise SegmentationError(
            f"session {session_id}: segment {i} starts at frame {pairs[i, 0]}, not after the end of segment {i - 1} "
            f"(frame {pairs[i - 1, 1]}; expected ordered, non-overlapping segments)"
        )
    return position[:, 0], position[:, 1]


@dataclass(frozen=True)
class RawBlocks:
    """Raw feature arrays of P segments (and P2 consecutive pairs), last axis = columns[kind]."""

    object: np.ndarray  # (P, K, Fo)
    skeleton: np.ndarray  # (P, Fs)
    object_object: np.ndarray  # (P, K, K, Foo); diagonal NaN (no self edge)
    skeleton_object: np.ndarray  # (P, K, Fso)
    temporal_object: np.ndarray  # (P2, K, Fot)
    temporal_skeleton: np.ndarray  # (P2, Fst)


class _SceneFeatures:
    """The feature computations over one orientation of a session's scene (as observed, or its
    mirror image), with the per-frame arrays they share precomputed."""

    def __init__(self, frames: FrameQuantities, stride: int):
        self.frames = frames
        self.object_path = StridedPathLength(frames.centroids, stride)
        self.joint_path = StridedPathLength(frames.joints_rel_head, stride)
        c = frames.centroids
        difference = c[:, :, None, :] - c[:, None, :, :]  # (N, K, K, 3): [t, i, j] = x_i - x_j
        self.pair_offsets = np.concatenate([difference, np.linalg.norm(difference, axis=-1)[..., None]], axis=-1)
        self.joint_object_distances = np.linalg.norm(
            frames.joints[:, None, :, :] - c[:, :, None, :], axis=-1
        )  # (N, K, J)

    def object_nodes(self, seg: SampledSegments, additive_only: bool) -> np.ndarray:
        q = self.frames
        a, b, m = seg.starts, seg.ends, seg.middles
        displacement = q.centroids[b] - q.centroids[a]
        blocks = [q.boxes[m], q.transforms[m], q.centroids[m], displacement, self.object_path(a, b)[..., None]]
        if not additive_only:
            blocks.append(np.linalg.norm(displacement, axis=-1)[..., None])
        return np.concatenate(blocks, axis=-1)

    def skeleton_nodes(self, seg: SampledSegments, additive_only: bool) -> np.ndarray:
        q = self.frames
        a, b, m = seg.starts, seg.ends, seg.middles
        p = len(a)
        rel = q.joints_rel_head
        displacement = rel[b] - rel[a]
        blocks = [rel[m].reshape(p, -1), displacement.reshape(p, -1), self.joint_path(a, b)]
        if not additive_only:
            blocks.append(np.linalg.norm(displacement, axis=-1))
        blocks += [q.limbs_rel_torso[m].reshape(p, -1), q.torso_lean[m][:, None]]
        if not additive_only:
            blocks.append(self._hand_height_percentiles(seg))
        return np.concatenate(blocks, axis=-1)

    def _hand_height_percentiles(self, seg: SampledSegments) -> np.ndarray:
        """(P, 4): 10th and 90th percentiles of the active, then the other hand's height over the
        sampled frames, one np.percentile per number of sampled frames (the same lanes, hence the
        same floats, as np.nanpercentile over a NaN-padded gather, in fewer calls)."""
        n = seg.n_sampled
        rank = np.arange(int(n.max()))
        frames = np.minimum(seg.starts[:, None] + rank * seg.stride, seg.ends[:, None])
        heights = self.frames.hand_height_rel_head[frames]  # (P, max n, 2 hands)
        pct = np.empty((2, len(n), heights.shape[2]))  # (2 percentiles, P, 2 hands)
        for count in np.unique(n):
            rows = np.flatnonzero(n == count)
            pct[:, rows] = np.percentile(heights[rows, :count], [10, 90], axis=1)
        return pct.transpose(1, 2, 0).reshape(len(n), 4)

    @staticmethod
    def _at_frames_and_extremes(series: np.ndarray, seg: SampledSegments, additive_only: bool) -> np.ndarray:
        """series (N, ..., V) -> (P, ..., 3V or 5V): values at the first, middle and last frames,
        then (unless additive_only) the min and max over the sampled frames."""
        blocks = [series[seg.starts], series[seg.middles], series[seg.ends]]
        if not additive_only:
            flat, offsets = seg.flat()
            sampled = series[flat]
            blocks += [np.minimum.reduceat(sampled, offsets, axis=0), np.maximum.reduceat(sampled, offsets, axis=0)]
        return np.concatenate(blocks, axis=-1)

    def object_object_edges(self, seg: SampledSegments, additive_only: bool) -> np.ndarray:
        out = self._at_frames_and_extremes(self.pair_offsets, seg, additive_only)
        k = self.frames.n_objects
        out[:, np.arange(k), np.arange(k)] = np.nan
        return out

    def skeleton_object_edges(self, seg: SampledSegments, additive_only: bool) -> np.ndarray:
        return self._at_frames_and_extremes(self.joint_object_distances, seg, additive_only)

    def temporal_object_edges(self, earlier: np.ndarray, later: np.ndarray, additive_only: bool) -> np.ndarray:
        """Edges between the middle frames `earlier` -> `later` ((P2,) positions, earlier <= later)."""
        earlier, later = self._ordered(earlier, later)
        c = self.frames.centroids
        dz = c[later, :, 2] - c[earlier, :, 2]
        blocks = [dz]
        if not additive_only:
            df = self._elapsed(earlier, later)[:, None]
            distance = np.linalg.norm(c[later] - c[earlier], axis=-1)
            blocks += [dz / df, distance, distance / df]
        blocks.append(self.object_path(earlier, later))
        return np.stack(blocks, axis=-1)

    def temporal_skeleton_edges(self, earlier: np.ndarray, later: np.ndarray, additive_only: bool) -> np.ndarray:
        """Edges between the middle frames `earlier` -> `later` ((P2,) positions, earlier <= later)."""
        earlier, later = self._ordered(earlier, later)
        blocks: list[np.ndarray] = []
        if not additive_only:
            rel = self.frames.joints_rel_head
            distance = np.linalg.norm(rel[later] - rel[earlier], axis=-1)
            blocks += [distance, distance / self._elapsed(earlier, later)[:, None]]
        blocks.append(self.joint_path(earlier, later))
        return np.concatenate(blocks, axis=-1)

    @staticmethod
    def _ordered(earlier: np.ndarray, later: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        earlier = np.asarray(earlier, dtype=np.int64).reshape(-1)
        later = np.asarray(later, dtype=np.int64).reshape(-1)
        if earlier.shape != later.shape:
            raise ValueError(
                f"temporal edges need as many later middle frames ({later.size}) as earlier ones ({earlier.size})"
            )
        backwards = np.flatnonzero(later < earlier)
        if backwards.size:
            i = int(backwards[0])
            raise ValueError(
                f"temporal edge {i}: its later middle frame {later[i]} precedes the earlier one {earlier[i]}"
            )
        return earlier, later

    def _elapsed(self, earlier: np.ndarray, later: np.ndarray) -> np.ndarray:
        numbers = self.frames.frame_numbers
        return np.maximum(numbers[later] - numbers[earlier], 1).astype(np.float64)


class SegmentFeatureBuilder:
    """Computes raw features for arbitrary segments of one session from its frame quantities.

    Hands by role (stages.features.frame): a segment whose active hand at its last frame is the
    left is described by the mirrored scene, a temporal edge by the orientation of its later
    segment (`decided_at`, default the later middle frame).

    With `additive_only=True` nothing needs a pass over a segment's frames (additive columns come
    from prefix sums, single-frame ones by lookup), so each segment costs O(features); this is what
    stages.features.prefix.AdditiveFeatures exposes for the segmentation DP.
    """

    def __init__(self, frames: FrameQuantities, stride: int = DEFAULT_STRIDE):
        self.frames = frames
        self.stride = check_stride(stride)
        self._plain = _SceneFeatures(frames, self.stride)
        self._mirror: _SceneFeatures | None = None  # the mirrored scene, built when a row first needs it

    def _mirrored(self) -> _SceneFeatures:
        if self._mirror is None:
            self._mirror = _SceneFeatures(mirror_frames(self.frames), self.stride)
        return self._mirror

    def sample(self, starts: np.ndarray, ends: np.ndarray) -> SampledSegments:
        return SampledSegments.of(starts, ends, self.stride)

    def _by_role(
        self, decided_at: np.ndarray, compute: Callable[[_SceneFeatures, np.ndarray], np.ndarray]
    ) -> np.ndarray:
        """compute(scene, rows) for the rows whose active hand at frame decided_at[row] is the
        right on the scene as observed, for the others on its mirror image, in row order."""
        mirrored = self.frames.left_active[np.asarray(decided_at, dtype=np.int64)]
        rows = np.arange(len(mirrored))
        if not mirrored.any():
            return compute(self._plain, rows)
        if mirrored.all():
            return compute(self._mirrored(), rows)
        plain = compute(self._plain, rows[~mirrored])
        out = np.empty((len(rows),) + plain.shape[1:])
        out[~mirrored] = plain
        out[mirrored] = compute(self._mirrored(), rows[mirrored])
        return out

    def object_nodes(self, seg: SampledSegments, additive_only: bool = False) -> np.ndarray:
        return self._by_role(seg.ends, lambda scene, rows: scene.object_nodes(seg.take(rows), additive_only))

    def skeleton_nodes(self, seg: SampledSegments, additive_only: bool = False) -> np.ndarray:
        return self._by_role(seg.ends, lambda scene, rows: scene.skeleton_nodes(seg.take(rows), additive_only))

    def object_object_edges(self, seg: SampledSegments, additive_only: bool = False) -> np.ndarray:
        return self._by_role(seg.ends, lambda scene, rows: scene.object_object_edges(seg.take(rows), additive_only))

    def skeleton_object_edges(self, seg: SampledSegments, additive_only: bool = False) -> np.ndarray:
        return self._by_role(seg.ends, lambda scene, rows: scene.skeleton_object_edges(seg.take(rows), additive_only))

    def temporal_object_edges(
        self,
        earlier: np.ndarray,
        later: np.ndarray,
        additive_only: bool = False,
        decided_at: np.ndarray | None = None,
    ) -> np.ndarray:
        """Edges between the middle frames `earlier` -> `later` ((P2,) positions), oriented by the
        active hand at `decided_at` (default `later`)."""
        return self._by_role(
            later if decided_at is None else decided_at,
            lambda scene, rows: scene.temporal_object_edges(earlier[rows], later[rows], additive_only),
        )

    def temporal_skeleton_edges(
        self,
        earlier: np.ndarray,
        later: np.ndarray,
        additive_only: bool = False,
        decided_at: np.ndarray | None = None,
    ) -> np.ndarray:
        return self._by_role(
            later if decided_at is None else decided_at,
            lambda scene, rows: scene.temporal_skeleton_edges(earlier[rows], later[rows], additive_only),
        )

    def blocks(self, starts: np.ndarray, ends: np.ndarray) -> tuple[SampledSegments, RawBlocks]:
        """All columns of all six kinds for the consecutive segments [starts, ends] (temporal
        edges between neighbours in the given order)."""
        seg = self.sample(starts, ends)
        middles, later_ends = seg.middles, seg.ends[1:]
        return seg, RawBlocks(
            object=self.object_nodes(seg),
            skeleton=self.skeleton_nodes(seg),
            object_object=self.object_object_edges(seg),
            skeleton_object=self.skeleton_object_edges(seg),
            temporal_object=self.temporal_object_edges(middles[:-1], middles[1:], decided_at=later_ends),
            temporal_skeleton=self.temporal_skeleton_edges(middles[:-1], middles[1:], decided_at=later_ends),
        )


@dataclass(frozen=True)
class FeatureSet:
    """Raw features of one session under one segmentation: the six arrays of `RawBlocks` with
    their column names (all columns, or fewer after `additive_only`), and the keys of the tables."""

    session_id: str
    subject: str
    object_ids: tuple[int, ...]
    object_types: tuple[str, ...]
    stride: int
    start_frames: np.ndarray  # (S,) 1-based source frame numbers
    end_frames: np.ndarray  # (S,)
    middle_frames: np.ndarray  # (S,)
    n_sampled: np.ndarray  # (S,)
    centroid_imputed_fraction: np.ndarray  # (S, K)
    arrays: RawBlocks
    columns: dict[str, tuple[str, ...]]

    @property
    def n_segments(self) -> int:
        return int(self.start_frames.shape[0])

    @property
    def n_objects(self) -> int:
        return len(self.object_ids)

    def array(self, kind: str) -> np.ndarray:
        return getattr(self.arrays, kind)

    def tables(self) -> dict[str, pa.Table]:
        """The six Arrow tables (schemas.feature_tables), rows by segment, then in the session's
        object order (pairs i-major); the stride is in the table metadata (`atcrf.stride`)."""
        return {kind: self._table(kind) for kind in KINDS}

    def _table(self, kind: str) -> pa.Table:
        import pyarrow as pa

        s, k = self.n_segments, self.n_objects
        values = self.array(kind)
        segment: np.ndarray = np.arange(s - 1 if kind in TEMPORAL_KINDS else s, dtype=np.int32)
        imputed = self.centroid_imputed_fraction
        if kind == "object_object":
            seg_i, obj_i, obj_j = np.nonzero(np.broadcast_to(~np.eye(k, dtype=bool), (s, k, k)))
            rows = values[seg_i, obj_i, obj_j]
            ids = np.asarray(self.object_ids, dtype=np.int64)
            keys = {"segment": seg_i, "object_id": ids[obj_i], "other_object_id": ids[obj_j]}
            imputed_rows = np.maximum(imputed[seg_i, obj_i], imputed[seg_i, obj_j])
        elif kind in OBJECT_KINDS:
            seg_i, obj_i = np.divmod(np.arange(len(segment) * k), max(k, 1))
            rows = values.reshape(-1, values.shape[-1])
            keys = {"segment": seg_i, "object_id": np.asarray(self.object_ids, dtype=np.int64)[obj_i]}
            imputed_rows = (np.maximum(imputed[:-1], imputed[1:]) if kind in TEMPORAL_KINDS else imputed)[seg_i, obj_i]
        else:
            seg_i = segment
            rows = values
            keys = {"segment": seg_i}
            imputed_rows = None
        columns: dict[str, object] = {
            "session_id": pa.array([self.session_id] * len(seg_i), pa.string()),
            "subject": pa.array([self.subject] * len(seg_i), pa.string()),
        }
        columns.update(keys)
        if kind in TEMPORAL_KINDS:
            columns["middle_frame"] = self.middle_frames[:-1][seg_i]
            columns["next_middle_frame"] = self.middle_frames[1:][seg_i]
        else:
            columns["start_frame"] = self.start_frames[seg_i]
            columns["middle_frame"] = self.middle_frames[seg_i]
            columns["end_frame"] = self.end_frames[seg_i]
            columns["n_sampled"] = self.n_sampled[seg_i].astype(np.int32)
        if imputed_rows is not None:
            columns["centroid_imputed_fraction"] = imputed_rows
        columns.update({name: rows[:, i] for i, name in enumerate(self.columns[kind])})
        schema = feature_table_schema(kind, self.columns[kind])
        schema = schema.with_metadata({**schema.metadata, b"atcrf.stride": str(self.stride).encode()})
        return pa.table({f.name: pa.array(columns[f.name], f.type) for f in schema}, schema=schema)

    @classmethod
    def from_tables(
        cls, tables: Mapping[str, pa.Table], object_ids: Sequence[int], object_types: Sequence[str]
    ) -> FeatureSet:
        """The inverse of `tables()` for one session (e.g. read back from Parquet), whatever the
        row order. The session's object order and types are not in the feature tables (they are in
        the sessions table), so the caller passes them."""
        ids = tuple(int(i) for i in object_ids)
        id_array = np.asarray(ids, dtype=np.int64)
        by_id = np.argsort(id_array)
        node = tables["skeleton"].sort_by("segment")
        s, k = node.num_rows, len(ids)
        columns = {kind: feature_columns_of(tables[kind].schema) for kind in KINDS}

        def column_index(table: pa.Table, name: str) -> np.ndarray:
            values = table.column(name).to_numpy()
            if name == "segment":
                return values
            found = by_id[np.minimum(np.searchsorted(id_array[by_id], values), len(ids) - 1)]
            if not np.array_equal(id_array[found], values):
                raise ValueError(
                    f"FeatureSet.from_tables: {name} values {sorted(set(values.tolist()) - set(ids))} "
                    f"are not objects {ids}"
                )
            return found

        def dense(kind: str, lead: tuple[int, ...], index_columns: tuple[str, ...], fill: float = 0.0) -> np.ndarray:
            """(*lead, F): each row of the table scattered to the place its key columns name."""
            table = tables[kind]
            out = np.full(lead + (len(columns[kind]),), fill)
            where = tuple(column_index(table, name) for name in index_columns)
            for i, name in enumerate(columns[kind]):
                out[where + (i,)] = table.column(name).to_numpy(zero_copy_only=False)
            return out

        imputed = np.zeros((s, k))
        obj = tables["object"]
        imputed[column_index(obj, "segment"), column_index(obj, "object_id")] = obj.column(
            "centroid_imputed_fraction"
        ).to_numpy()
        arrays = RawBlocks(
            object=dense("object", (s, k), ("segment", "object_id")),
            skeleton=dense("skeleton", (s,), ("segment",)),
            object_object=dense("object_object", (s, k, k), ("segment", "object_id", "other_object_id"), fill=np.nan),
            skeleton_object=dense("skeleton_object", (s, k), ("segment", "object_id")),
            temporal_object=dense("temporal_object", (s - 1, k), ("segment", "object_id")),
            temporal_skeleton=dense("temporal_skeleton", (s - 1,), ("segment",)),
        )
        return cls(
            session_id=node.column("session_id")[0].as_py(),
            subject=node.column("subject")[0].as_py(),
            object_ids=ids,
            object_types=tuple(object_types),
            stride=int(node.schema.metadata[b"atcrf.stride"]),
            start_frames=node.column("start_frame").to_numpy(),
            end_frames=node.column("end_frame").to_numpy(),
            middle_frames=node.column("middle_frame").to_numpy(),
            n_sampled=node.column("n_sampled").to_numpy().astype(np.int64),
            centroid_imputed_fraction=imputed,
            arrays=arrays,
            columns=columns,
        )


def raw_features(
    session: Session, segments: Sequence[tuple[int, int]] | None = None, stride: int = DEFAULT_STRIDE
) -> FeatureSet:
    """Raw features of `session` for `segments` ((start_frame, end_frame), 1-based inclusive source
    frame numbers; default the ground-truth segments), computed over every `stride`-th frame of
    each segment (and its last frame)."""
    if segments is None:
        if session.ground_truth is None:
            raise SegmentationError(f"session {session.info.session_id}: no segmentation given and no ground truth")
        segments = [(s.start_frame, s.end_frame) for s in session.ground_truth.segments]
    frames = frame_quantities(session)
    return features_for_segments(frames, segments, stride)


def shared_builder(
    frames: FrameQuantities, stride: int, builder: SegmentFeatureBuilder | None
) -> SegmentFeatureBuilder:
    """`builder` when it is of these `frames` and `stride` (refused when not), else a new one."""
    if builder is None:
        return SegmentFeatureBuilder(frames, stride)
    if builder.frames is not frames or builder.stride != stride:
        raise ValueError(f"session {frames.session_id}: the shared feature builder is of other frames or stride")
    return builder


def features_for_segments(
    frames: FrameQuantities,
    segments: Sequence[tuple[int, int]],
    stride: int = DEFAULT_STRIDE,
    builder: SegmentFeatureBuilder | None = None,
) -> FeatureSet:
    """`raw_features` from precomputed frame quantities (to score many segmentations of one session;
    `builder`: a SegmentFeatureBuilder of these `frames` and `stride` shared by the calls)."""
    starts, ends = segment_positions(frames.frame_numbers, segments, frames.session_id)
    builder = shared_builder(frames, stride, builder)
    seg, arrays = builder.blocks(starts, ends)
    flat, offsets = seg.flat()
    imputed = (
        np.add.reduceat(frames.centroid_imputed[flat].astype(np.float64), offsets, axis=0) / seg.n_sampled[:, None]
    )
    numbers = frames.frame_numbers
    return FeatureSet(
        session_id=frames.session_id,
        subject=frames.subject,
        object_ids=frames.object_ids,
        object_types=frames.object_types,
        stride=builder.stride,
        start_frames=numbers[starts],
        end_frames=numbers[ends],
        middle_frames=numbers[seg.middles],
        n_sampled=seg.n_sampled,
        centroid_imputed_fraction=imputed,
        arrays=arrays,
        columns={kind: column_names(kind) for kind in KINDS},
    )


def additive_only(features: FeatureSet) -> FeatureSet:
    """The features of the paper's additive model (Table 1): non-additive columns dropped,
    additive and single-frame ones kept (single-frame values cost O(1) per candidate segment, so
    the segmentation DP can use them too; FEATURES_SPEC 3.7). The temporal edges keep their
    summed terms: the vertical displacement and the distances moved between the middle frames."""
    arrays, columns = {}, {}
    for kind in KINDS:
        keep_names = set(column_names(kind, additive_only=True))
        keep = [i for i, name in enumerate(features.columns[kind]) if name in keep_names]
        arrays[kind] = features.array(kind)[..., keep]
        columns[kind] = tuple(features.columns[kind][i] for i in keep)
    return replace(features, arrays=RawBlocks(**arrays), columns=columns)
