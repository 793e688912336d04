"""Scoring anticipations against the ground truth (ANTICIPATION.md, Protocol), and the later
literature's next-segment protocol.

Tables (schemas.anticipation_tables): each of the top-k hypotheses of an anticipation is cut into
runs of future frames over which its label and the truth stay the same, so that every per-frame
metric is a sum over runs weighted by their length.

Metrics per method, segmentation and horizon, counted over future frames (for affordances, frame
x object) that have a truth: frames past the session's end and frames no ground-truth segment
covers are not scored.
- micro_pr: the best hypothesis (rank 0) right; one label per frame, so micro P = R.
- macro_precision, macro_recall, macro_f1: of rank 0's frame-weighted confusion matrix, with
  stages.evaluation.metrics' convention: averaged over the classes present in the truth or the
  prediction of the scored frames (a class in neither does not count), a class never predicted
  having precision 0, one absent from the truth recall 0.
- top3: the truth among the labels of ranks 0..2 at that frame (a frame counts once however many
  of them hold it).
The model never anticipates null, so ground-truth null frames are misses and the null class
enters the macro averages with precision, recall and F1 0. The '_non_null' rows leave out the
frames whose true sub-activity is null (the person pauses), for the affordance target too: the
affordance vocabulary has no null of its own, and an object's affordance while nobody acts on it
is what these rows are meant to leave out. A variant without any scored frame gets no row.

Next-segment protocol (S-RNN, CVPR 2016): over the ground-truth segmentation, at the end of each
segment but the last, the labels of the next one, each segment (and each object in it) counting
once, scored like detection (stages.detection.evaluate) with task 'next_segment'; ground-truth
null segments count, as misses.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc

from schemas.anticipation_tables import (
    ANTICIPATION_METRICS,
    ANTICIPATIONS_SCHEMA,
    NEXT_SEGMENT_SCHEMA,
    NON_NULL_SUFFIX,
    OBJECT_ANTICIPATIONS_SCHEMA,
)
from schemas.detection_tables import METRICS_SCHEMA
from schemas.vocab import AFFORDANCES, SUB_ACTIVITIES, SUB_ACTIVITY_INDEX
from stages.anticipation.hypotheses import Anticipation
from stages.detection.evaluate import detection_metrics
from stages.evaluation.metrics import scores_from_confusion
from stages.segments import UNLABELLED
from stages.session import Labeling

TOP_K = 3
GROUND_TRUTH = "ground_truth"
_MISSING = -2  # label of a rank an anticipation does not have (fewer hypotheses than k)
_NULL = "null"
_STRING = pa.string()
_DENSE_BELOW = 2**31  # row codes past this are renumbered densely, so that code x frame fits in int64


def _runs(labels: np.ndarray, truth: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The runs of (R, H) label and truth rows: (row, first column, last column) of each maximal
    stretch of a row over which both stay the same."""
    r, h = labels.shape
    change = np.ones((r, h), dtype=bool)
    change[:, 1:] = (labels[:, 1:] != labels[:, :-1]) | (truth[:, 1:] != truth[:, :-1])
    start = np.flatnonzero(change)
    end = np.append(start[1:], r * h) - 1  # every row opens a run, so a run ends in its own row
    return start // h, start % h, end % h


def _take(values: Sequence, index: np.ndarray, type_: pa.DataType = _STRING) -> pa.Array:
    """values[index] as an Arrow array; null where index < 0."""
    return pc.take(pa.array(list(values), type_), pa.array(index, mask=index < 0))


def _tables_of_length(
    group: list[Anticipation],
    truth_sub: np.ndarray,
    truth_aff: np.ndarray,
    fold: str,
    subject: str,
    object_ids: Sequence[int],
    k: int,
) -> tuple[pa.Table, pa.Table]:
    """anticipation_tables for anticipations of one future length."""
    n, n_objects = truth_aff.shape
    a_count, h = len(group), group[0].n_future
    sub = np.full((a_count, k, h), _MISSING, dtype=np.int64)
    aff = np.full((a_count, k, h, n_objects), _MISSING, dtype=np.int64)
    weight = np.full((a_count, k), np.nan)
    for i, a in enumerate(group):
        for rank, hyp in enumerate(a.top(k)):
            if hyp.affordance.shape != (h, n_objects):
                raise ValueError(
                    f"{a.method} anticipation of {a.session_id} at frame {a.observed_until}: hypothesis {rank} has "
                    f"affordances of shape {hyp.affordance.shape}, expected ({h}, {n_objects}): one per session object"
                )
            sub[i, rank], aff[i, rank], weight[i, rank] = hyp.sub_activity, hyp.affordance, hyp.weight
    observed = np.array([a.observed_until for a in group], dtype=np.int64)
    positions = observed[:, None] + 1 + np.arange(h)
    at = np.minimum(positions, n)  # past the session's end: position n, the unlabelled row appended
    t_sub = np.append(truth_sub, UNLABELLED)[at]
    t_aff = np.concatenate([truth_aff, np.full((1, n_objects), UNLABELLED)])[at]

    def keys(a_index: np.ndarray, rank: np.ndarray, first: np.ndarray, last: np.ndarray) -> dict[str, pa.Array]:
        count = len(a_index)
        zeros = np.zeros(count, dtype=np.int64)
        return {
            "method": _take([a.method for a in group], a_index),
            "segmentation": _take([a.segmentation for a in group], a_index),
            "fold": _take([fold], zeros),
            "subject": _take([subject], zeros),
            "session_id": _take([a.session_id for a in group], a_index),
            "observed_until_frame": pa.array(observed[a_index]),
            "horizon_s": _take([a.horizon_s for a in group], a_index, pa.float64()),
            "rank": pa.array(rank.astype(np.int32)),
            "weight": pa.array(weight[a_index, rank]),
            "first_frame": pa.array(observed[a_index] + 1 + first),
            "last_frame": pa.array(observed[a_index] + 1 + last),
        }

    labels = sub.reshape(a_count * k, h)
    truth = np.broadcast_to(t_sub[:, None, :], (a_count, k, h)).reshape(a_count * k, h)
    row, first, last = _runs(labels, truth)
    keep = labels[row, first] != _MISSING
    row, first, last = row[keep], first[keep], last[keep]
    sub_table = pa.table(
        {
            **keys(row // k, row % k, first, last),
            "sub_activity": _take(SUB_ACTIVITIES, labels[row, first]),
            "truth": _take(SUB_ACTIVITIES, truth[row, first]),
        },
        schema=ANTICIPATIONS_SCHEMA,
    )
    labels = aff.transpose(0, 1, 3, 2).reshape(a_count * k * n_objects, h)
    truth = np.broadcast_to(t_aff.transpose(0, 2, 1)[:, None], (a_count, k, n_objects, h)).reshape(-1, h)
    row, first, last = _runs(labels, truth)
    keep = labels[row, first] != _MISSING
    row, first, last = row[keep], first[keep], last[keep]
    obj = row % n_objects
    obj_table = pa.table(
        {
            **keys(row // (k * n_objects), (row // n_objects) % k, first, last),
            "object_index": pa.array(obj.astype(np.int32)),
            "object_id": pa.array(np.asarray(object_ids, dtype=np.int64)[obj]),
            "affordance": _take(AFFORDANCES, labels[row, first]),
            "truth": _take(AFFORDANCES, truth[row, first]),
        },
        schema=OBJECT_ANTICIPATIONS_SCHEMA,
    )
    return sub_table, obj_table


def anticipation_tables(
    anticipations: Sequence[Anticipation],
    truth_sub: np.ndarray,
    truth_aff: np.ndarray,
    fold: str,
    subject: str,
    object_ids: Sequence[int],
    k: int = TOP_K,
) -> tuple[pa.Table, pa.Table]:
    """The anticipations and object_anticipations rows of one session's anticipations (any
    methods, segmentations, points, horizons): the top-k hypotheses of each cut into runs.
    truth_sub (N,) and truth_aff (N, K) are stages.anticipation.truth.frame_truth's, N the
    session's length in positions; object_ids the session's objects in order."""
    truth_sub = np.asarray(truth_sub, dtype=np.int64)
    truth_aff = np.asarray(truth_aff, dtype=np.int64)
    n = truth_sub.shape[0]
    if truth_sub.ndim != 1 or truth_aff.shape != (n, len(object_ids)):
        raise ValueError(
            f"truth of shapes {truth_sub.shape} and {truth_aff.shape}, expected (N,) and (N, {len(object_ids)}) "
            f"for objects {list(object_ids)}"
        )
    by_length: dict[int, list[Anticipation]] = {}
    for a in anticipations:
        by_length.setdefault(a.n_future, []).append(a)
    parts = [
        _tables_of_length(group, truth_sub, truth_aff, fold, subject, object_ids, k)
        for _, group in sorted(by_length.items())
    ]
    if not parts:
        return ANTICIPATIONS_SCHEMA.empty_table(), OBJECT_ANTICIPATIONS_SCHEMA.empty_table()
    return pa.concat_tables([p[0] for p in parts]), pa.concat_tables([p[1] for p in parts])


def _codes(table: pa.Table, names: Sequence[str]) -> np.ndarray:
    """An integer per row, equal for rows with equal values in the named columns and different
    otherwise (each column hash-encoded, the codes combined; not dense)."""
    code = np.zeros(table.num_rows, dtype=np.int64)
    for name in names:
        encoded = pc.dictionary_encode(table.column(name).combine_chunks())
        size = len(encoded.dictionary)
        if (int(code.max(initial=0)) + 1) * size > _DENSE_BELOW:
            code = np.unique(code, return_inverse=True)[1].ravel()
        code = code * size + encoded.indices.to_numpy()
    return code


def _column(table: pa.Table, name: str) -> np.ndarray:
    return table.column(name).to_numpy(zero_copy_only=False)


def _indices(table: pa.Table, name: str, vocabulary: Sequence[str]) -> np.ndarray:
    """Vocabulary indices of a label column, UNLABELLED where null."""
    column = table.column(name)
    found = pc.index_in(column, value_set=pa.array(list(vocabulary), pa.string()))
    unknown = pc.and_(column.is_valid(), found.is_null())
    if pc.any(unknown).as_py():
        raise ValueError(f"column {name}: unknown label {column.filter(unknown)[0].as_py()!r}")
    return found.fill_null(UNLABELLED).to_numpy().astype(np.int64)


class _Covered:
    """How many frames of intervals on a line fall inside a set of disjoint intervals (here: the
    ground-truth null frames, each anticipation's future on its own stretch of the line)."""

    def __init__(self, first: np.ndarray, last: np.ndarray):
        order = np.argsort(first, kind="stable")
        self.first, self.last = first[order], last[order]
        lengths = self.last - self.first + 1
        self.before = np.cumsum(lengths) - lengths

    def upto(self, x: np.ndarray) -> np.ndarray:
        """Covered frames <= x."""
        if not len(self.first):
            return np.zeros_like(x)
        j = np.searchsorted(self.first, x, side="right") - 1
        safe = np.maximum(j, 0)
        return np.where(j >= 0, self.before[safe] + np.minimum(x, self.last[safe]) - self.first[safe] + 1, 0)

    def within(self, first: np.ndarray, last: np.ndarray) -> np.ndarray:
        return self.upto(last) - self.upto(first - 1)


def _union(line_first: np.ndarray, line_last: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The union of intervals as disjoint pieces: (index of the interval each piece comes from,
    piece first, piece last)."""
    order = np.argsort(line_first, kind="stable")
    first, last = line_first[order], line_last[order]
    reach = np.maximum.accumulate(last)
    before = np.concatenate([[np.iinfo(np.int64).min + 1], reach[:-1]])
    start = np.maximum(first, before + 1)
    new = start <= last
    return order[new], start[new], last[new]


def anticipation_metrics(
    anticipations: pa.Table, object_anticipations: pa.Table, fold: str, subject: str
) -> dict[str, list]:
    """Metric columns (schemas.detection_tables.METRICS_SCHEMA) of one fold's anticipation
    tables: task 'anticipation', per method x segmentation x horizon and target, the five
    metrics and their '_non_null' variants (module docstring)."""
    tables = {"sub_activity": anticipations, "affordance": object_anticipations}
    keys = ("method", "segmentation", "session_id", "observed_until_frame", "horizon_s")
    # one id per anticipation, shared by both tables, and a stretch of a line for each
    anticipation = _codes(pa.concat_tables([t.select(keys) for t in tables.values()]), keys)
    frames = np.concatenate([_column(t, c) for t in tables.values() for c in ("first_frame", "last_frame")])
    stride = int(frames.max(initial=0)) + 2
    offset = dict(zip(tables, np.split(anticipation * stride, [len(anticipations)])))
    sub_truth = _indices(anticipations, "truth", SUB_ACTIVITIES)
    null_runs = (sub_truth == SUB_ACTIVITY_INDEX[_NULL]) & (_column(anticipations, "rank") == 0)
    null = _Covered(
        (offset["sub_activity"] + _column(anticipations, "first_frame"))[null_runs],
        (offset["sub_activity"] + _column(anticipations, "last_frame"))[null_runs],
    )
    cols: dict[str, list] = {name: [] for name in METRICS_SCHEMA.names}
    for target, table in tables.items():
        vocabulary = SUB_ACTIVITIES if target == "sub_activity" else AFFORDANCES
        label_column = "sub_activity" if target == "sub_activity" else "affordance"
        truth = sub_truth if target == "sub_activity" else _indices(table, "truth", vocabulary)
        scored = truth >= 0
        table = table.filter(pa.array(scored))
        if table.num_rows == 0:
            continue
        truth = truth[scored]
        label = _indices(table, label_column, vocabulary)
        rank = _column(table, "rank")
        first, last = _column(table, "first_frame"), _column(table, "last_frame")
        line_offset = offset[target][scored]
        obj = _column(table, "object_index").astype(np.int64) if target == "affordance" else np.zeros_like(first)
        _, first_row, group = np.unique(
            _codes(table, ("method", "segmentation", "horizon_s")), return_index=True, return_inverse=True
        )
        group = group.ravel()
        n_groups = len(first_row)
        length = last - first + 1
        weights = {"": length, NON_NULL_SUFFIX: length - null.within(line_offset + first, line_offset + last)}
        # top-k: the union of the hit runs of ranks 0..k-1, per anticipation and object
        hit = np.flatnonzero((rank < TOP_K) & (label == truth))
        per_object = (line_offset[hit] // stride * (int(obj.max()) + 1) + obj[hit]) * stride
        piece, piece_first, piece_last = _union(per_object + first[hit], per_object + last[hit])
        piece_group = group[hit][piece]
        back = line_offset[hit][piece] - per_object[piece]  # from the per-object line to the null frames' line
        piece_length = piece_last - piece_first + 1
        hits = {
            "": np.bincount(piece_group, piece_length, n_groups),
            NON_NULL_SUFFIX: np.bincount(
                piece_group, piece_length - null.within(piece_first + back, piece_last + back), n_groups
            ),
        }
        best = np.flatnonzero(rank == 0)
        best = best[np.argsort(group[best], kind="stable")]
        best_of = np.split(best, np.cumsum(np.bincount(group[best], minlength=n_groups))[:-1])
        c = len(vocabulary)
        named = table.select(["method", "segmentation", "horizon_s"]).take(first_row).to_pylist()
        for g in sorted(range(n_groups), key=lambda g: tuple(named[g].values())):
            method, segmentation, horizon = named[g].values()
            where = best_of[g]
            for suffix, weight in weights.items():
                confusion = np.bincount(truth[where] * c + label[where], weight[where], c * c).reshape(c, c)
                scores = scores_from_confusion(np.rint(confusion).astype(np.int64))
                if scores.n == 0:
                    continue
                values = {**scores.as_dict(), "top3": hits[suffix][g] / scores.n}
                for metric in ANTICIPATION_METRICS:
                    row = (method, "anticipation", target, segmentation, fold, subject, float(horizon))
                    for name, v in zip(cols, (*row, metric + suffix, float(values[metric]), scores.n)):
                        cols[name].append(v)
    return cols


def next_segment_rows(
    truth: Labeling,
    predicted_sub: np.ndarray,
    predicted_aff: np.ndarray,
    *,
    method: str,
    session_id: str,
    fold: str,
    subject: str,
) -> pa.Table:
    """NEXT_SEGMENT_SCHEMA rows of one method on one session: predicted_sub (S-1,) and
    predicted_aff (S-1, K) hold, as vocabulary indices, what was anticipated at the end of ground-
    truth segment s for segment s + 1 (S segments, K objects in `truth`); a segment predicted -1
    (not anticipated) gets no rows."""
    segments = truth.segments
    n_objects = len(truth.object_ids)
    predicted_sub = np.asarray(predicted_sub, dtype=np.int64)
    predicted_aff = np.asarray(predicted_aff, dtype=np.int64)
    expected = max(len(segments) - 1, 0)
    if predicted_sub.shape != (expected,) or predicted_aff.shape != (expected, n_objects):
        raise ValueError(
            f"{method} next-segment labels of {session_id}: shapes {predicted_sub.shape} and {predicted_aff.shape}, "
            f"expected ({expected},) and ({expected}, {n_objects}) for {len(segments)} ground-truth segments"
        )
    predicted = predicted_sub >= 0  # -1: not predicted (stages.anticipation.online.next_segment_methods)
    later = [s for s, kept in zip(segments[1:], predicted) if kept]
    predicted_sub, predicted_aff = predicted_sub[predicted], predicted_aff[predicted]
    true_sub = [s.sub_activity for s in later]
    true_aff = [a for s in later for a in s.affordances]
    segment = np.arange(1, len(segments), dtype=np.int32)[predicted]
    expected = len(later)
    count = expected * (1 + n_objects)
    return pa.table(
        {
            "method": [method] * count,
            "fold": [fold] * count,
            "subject": [subject] * count,
            "session_id": [session_id] * count,
            "segment": np.concatenate([segment, np.repeat(segment, n_objects)]),
            "target": ["sub_activity"] * expected + ["affordance"] * (expected * n_objects),
            "object_index": np.concatenate(
                [np.full(expected, -1, dtype=np.int32), np.tile(np.arange(n_objects, dtype=np.int32), expected)]
            ),
            "predicted": [SUB_ACTIVITIES[p] for p in predicted_sub] + [AFFORDANCES[p] for p in predicted_aff.ravel()],
            "truth": true_sub + true_aff,
        },
        schema=NEXT_SEGMENT_SCHEMA,
    )


def next_segment_metrics(table: pa.Table, fold: str, subject: str) -> dict[str, list]:
    """Metric columns of one fold's next-segment rows: task 'next_segment', segmentation
    'ground_truth', horizon_s null; micro P/R and macro precision, recall, F1 per method and
    target, each segment (and object) counting once."""
    with_segmentation = table.append_column("segmentation", pa.array([GROUND_TRUTH] * table.num_rows, pa.string()))
    return detection_metrics(with_segmentation, fold, subject, task="next_segment")
