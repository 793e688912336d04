"""The `/anticipation` topic: anticipation tables to atcrf_msgs/Anticipation messages and back.

One message per (method, segmentation, fold, anticipation point, horizon) of a session, stamped
with the observed-until frame's stamp (log time = header stamp). Several methods share the topic,
each message naming its method and segmentation; messages come in order of (observed-until
position, method, segmentation, fold, horizon), their hypotheses in order of rank.

The tables (schemas.anticipation_tables) cut a hypothesis' frames into runs over which both its
label and the truth stay the same, separately for the sub-activity and for each object. A
message carries no truth: its runs are the longest stretches over which the sub-activity and
every object's affordance all stay the same (a hypothesis' truth-split runs merged back).
The inverse, `anticipations_from_messages`, gives the tables back with each row the longest
run of its own label and the truth null.

Positions are 0-based over the session's frames at the nominal rate; the stamp of a future
position past the session's end is extrapolated at `rate_hz` from the last frame's stamp.
Trajectories (the anticipated_trajectories table, the particle methods'): a hypothesis with one
gives each run its mover (moved_object: the object's index, -2 / -3 for the right / left hand)
and its positions over the run's frames, and the hypothesis its target; the others have runs
with moved_object -1 and no positions, and no target. `trajectories_from_messages` gives the
table back.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc

from schemas import messages as m
from schemas.anticipation_tables import (
    ANTICIPATED_TRAJECTORIES_SCHEMA,
    ANTICIPATIONS_SCHEMA,
    OBJECT_ANTICIPATIONS_SCHEMA,
)

HYPOTHESIS_KEYS = ("observed_until_frame", "method", "segmentation", "fold", "horizon_s", "rank")
"""What names one hypothesis of a session, in the order messages and hypotheses are sorted by."""
NO_MOVED_OBJECT = -1
TARGET_COLUMNS = ("target_x", "target_y", "target_z")


def moved_object_code(mover: int) -> int:
    """AnticipatedRun.moved_object of a mover (object index, -1 / -2 the right / left hand)."""
    return mover if mover >= 0 else mover - 1


def mover_of_code(code: int) -> int:
    return code if code >= 0 else code + 1


def trajectory_positions(table: pa.Table) -> list[np.ndarray]:
    """Each row's positions as (last_frame - first_frame + 1, 3); ValueError naming the row where
    their count disagrees."""
    frames = (table.column("last_frame").to_numpy() - table.column("first_frame").to_numpy() + 1).tolist()
    out = []
    for i, (flat, n) in enumerate(zip(table.column("positions").to_pylist(), frames)):
        if flat is None or len(flat) != 3 * n:
            raise ValueError(
                f"anticipated_trajectories row {i}: {0 if flat is None else len(flat)} position values for "
                f"{n} frames (expected 3 per frame)"
            )
        out.append(np.asarray(flat, dtype=np.float64).reshape(n, 3))
    return out


def _trajectories_by_key(trajectories: pa.Table | None) -> dict[tuple, tuple[int, np.ndarray, np.ndarray]]:
    """Per hypothesis (HYPOTHESIS_KEYS as Python values): its mover, positions (n, 3) and target (3,) or (0,)."""
    if trajectories is None or not trajectories.num_rows:
        return {}
    _check_table(trajectories, "anticipated_trajectories", [*HYPOTHESIS_KEYS, "mover", "positions"])
    keys = zip(*(trajectories.column(k).to_pylist() for k in HYPOTHESIS_KEYS))
    targets = np.column_stack([trajectories.column(c).to_numpy(zero_copy_only=False) for c in TARGET_COLUMNS])
    out = {}
    for key, mover, positions, target in zip(
        keys, trajectories.column("mover").to_pylist(), trajectory_positions(trajectories), targets.astype(np.float64)
    ):
        out[key] = (int(mover), positions, target if np.isfinite(target).all() else np.zeros(0))
    return out


def _check_table(table: pa.Table, name: str, columns: Sequence[str]) -> None:
    missing = [c for c in columns if c not in table.column_names]
    if missing:
        raise ValueError(
            f"the {name} table lacks columns {missing} (expected the columns of schemas.anticipation_tables)"
        )
    with_nulls = [c for c in columns if table.column(c).null_count]
    if with_nulls:
        raise ValueError(f"the {name} table has nulls in {with_nulls}: only truth may be null")


def _python(value: Any) -> Any:
    """A numpy scalar as the Python value pyarrow's to_pylist gives."""
    return value.item() if isinstance(value, np.generic) else value


def _numpy(table: pa.Table, column: str) -> np.ndarray:
    return table.column(column).to_numpy()


def _codes(columns: Sequence[pa.ChunkedArray]) -> tuple[np.ndarray, np.ndarray]:
    """(codes, values): the values of `columns`, one after the other, as indices into their
    distinct values in ascending order."""
    whole = pa.chunked_array([c for col in columns for c in col.chunks], columns[0].type).combine_chunks()
    encoded = pc.dictionary_encode(whole)
    values = encoded.dictionary.to_numpy(zero_copy_only=False)
    order = np.argsort(values, kind="stable")
    rank = np.empty(len(order), dtype=np.int64)
    rank[order] = np.arange(len(order))
    return rank[encoded.indices.to_numpy().astype(np.int64)], values[order]


def _describe(keys: dict[str, np.ndarray], h: int) -> str:
    return ", ".join(f"{k} {keys[k][h]}" for k in HYPOTHESIS_KEYS)


def _expand(first: np.ndarray, last: np.ndarray, what: str) -> tuple[np.ndarray, np.ndarray]:
    """(row, position) of every frame of runs first..last (inclusive)."""
    lengths = last - first + 1
    if (lengths < 1).any():
        bad = int(np.flatnonzero(lengths < 1)[0])
        raise ValueError(f"{what} row {bad}: last_frame {last[bad]} before first_frame {first[bad]}")
    row = np.repeat(np.arange(len(first)), lengths)
    start_of_row = np.repeat(np.cumsum(lengths) - lengths, lengths)
    return row, first[row] + np.arange(int(lengths.sum())) - start_of_row


def _run_starts(group: np.ndarray, values: Sequence[np.ndarray]) -> np.ndarray:
    """Indices where a run starts: the group or any value (a column of a 2-D array) changes."""
    change = np.ones(len(group), dtype=bool)
    change[1:] = group[1:] != group[:-1]
    for v in values:
        differs = v[1:] != v[:-1]
        change[1:] |= differs.any(axis=1) if differs.ndim == 2 else differs
    return np.flatnonzero(change)


def _run_ends(starts: np.ndarray, n: int) -> np.ndarray:
    """The last index of each run that starts at `starts`, of n indices."""
    return np.append(starts[1:], n)[: len(starts)] - 1


class _Hypotheses:
    """Every hypothesis of the tables with its labels per future frame, sorted by HYPOTHESIS_KEYS
    then position; checks that the tables describe whole, consistent hypotheses. Labels are
    codes into `sub_activities` and `affordances`."""

    def __init__(self, anticipations: pa.Table, object_anticipations: pa.Table, object_ids: Sequence[int]):
        keys = [*HYPOTHESIS_KEYS, "session_id", "weight", "first_frame", "last_frame"]
        _check_table(anticipations, "anticipations", [*keys, "sub_activity"])
        _check_table(object_anticipations, "object_anticipations", [*keys, "object_index", "object_id", "affordance"])
        tables = (anticipations, object_anticipations)
        sessions = {s for t in tables for s in t.column("session_id").unique().to_pylist()}
        if len(sessions) > 1:
            raise ValueError(
                f"the anticipation tables hold several sessions {sorted(sessions)}: give one session's rows"
            )
        key = np.zeros(sum(t.num_rows for t in tables), dtype=np.int64)
        distinct: dict[str, np.ndarray] = {}
        for k in HYPOTHESIS_KEYS:  # one integer per key combination, ordered as the keys are
            codes, distinct[k] = _codes([t.column(k) for t in tables])
            key = key * len(distinct[k]) + codes
        unique, first_row, hypothesis = np.unique(key, return_index=True, return_inverse=True)
        hypothesis = hypothesis.ravel()
        self.message_key = unique // len(distinct["rank"])
        self.keys: dict[str, np.ndarray] = {}
        rest = unique
        for k in reversed(HYPOTHESIS_KEYS):
            self.keys[k] = distinct[k][rest % len(distinct[k])]
            rest = rest // len(distinct[k])
        weights = np.concatenate([_numpy(t, "weight") for t in tables])
        self.keys["weight"] = weights[first_row]
        differs = ~np.isclose(weights, self.keys["weight"][hypothesis], rtol=1e-12, atol=0.0)
        if differs.any():
            h = int(hypothesis[differs][0])
            raise ValueError(f"hypothesis ({_describe(self.keys, h)}) has rows with different weights")
        n_sub = anticipations.num_rows
        self._sub_frames(anticipations, hypothesis[:n_sub])
        self._object_frames(object_anticipations, hypothesis[n_sub:], np.asarray(object_ids, dtype=np.int64))

    def _sub_frames(self, table: pa.Table, hypothesis: np.ndarray) -> None:
        row, position = _expand(_numpy(table, "first_frame"), _numpy(table, "last_frame"), "anticipations")
        of = hypothesis[row]
        order = np.lexsort((position, of))
        self.hypothesis, self.position = of[order], position[order]
        codes, self.sub_activities = _codes([table.column("sub_activity")])
        self.sub_activity = codes[row[order]]
        n = len(self.keys["weight"])
        self.n_frames = np.bincount(self.hypothesis, minlength=n)
        self.offset = np.cumsum(self.n_frames) - self.n_frames
        self.start = self.keys["observed_until_frame"].astype(np.int64) + 1
        if (self.n_frames == 0).any():
            h = int(np.flatnonzero(self.n_frames == 0)[0])
            raise ValueError(f"hypothesis ({_describe(self.keys, h)}) has object rows but no sub-activity rows")
        expected = self.start[self.hypothesis] + np.arange(len(self.hypothesis)) - self.offset[self.hypothesis]
        if (self.position != expected).any():
            h = int(self.hypothesis[self.position != expected][0])
            raise ValueError(
                f"hypothesis ({_describe(self.keys, h)}): its sub-activity runs do not cover the frames from "
                f"observed_until_frame + 1 on, each once"
            )

    def _object_frames(self, table: pa.Table, hypothesis: np.ndarray, object_ids: np.ndarray) -> None:
        n, k = len(self.hypothesis), len(object_ids)
        self.affordance = np.zeros((n, k), dtype=np.int64)
        self.affordances = np.zeros(0, dtype=object)
        if not k:
            if table.num_rows:
                raise ValueError("object_anticipations has rows but the session has no objects")
            return
        index, ident = _numpy(table, "object_index").astype(np.int64), _numpy(table, "object_id").astype(np.int64)
        bad = (index < 0) | (index >= k)
        bad[~bad] = ident[~bad] != object_ids[index[~bad]]
        if bad.any():
            r = int(np.flatnonzero(bad)[0])
            raise ValueError(
                f"object_anticipations row {r}: object_index {index[r]}, object_id {ident[r]} is not an object "
                f"of the session (ids {object_ids.tolist()} by index)"
            )
        row, position = _expand(_numpy(table, "first_frame"), _numpy(table, "last_frame"), "object_anticipations")
        of = hypothesis[row]
        step = position - self.start[of]
        outside = (step < 0) | (step >= self.n_frames[of])
        cell = (self.offset[of] + step) * k + index[row]
        counts = np.bincount(cell[~outside], minlength=n * k)
        if outside.any() or (counts != 1).any():
            h = int(of[outside][0]) if outside.any() else int(self.hypothesis[np.flatnonzero(counts != 1)[0] // k])
            raise ValueError(
                f"hypothesis ({_describe(self.keys, h)}): its object rows do not give each object's affordance "
                f"once per frame of its sub-activity runs"
            )
        codes, self.affordances = _codes([table.column("affordance")])
        self.affordance.reshape(-1)[cell] = codes[row]


def future_stamps(positions: np.ndarray, stamps_ns: np.ndarray, rate_hz: float) -> np.ndarray:
    """The stamps of session positions; those past the last frame extrapolated at `rate_hz`."""
    positions = np.asarray(positions, dtype=np.int64)
    last = len(stamps_ns) - 1
    beyond = np.maximum(positions - last, 0)
    known = np.asarray(stamps_ns, dtype=np.int64)[np.minimum(positions, last)]
    return known + np.rint(beyond * (1e9 / rate_hz)).astype(np.int64)


def anticipation_messages(
    anticipations: pa.Table,
    object_anticipations: pa.Table,
    stamps_ns: np.ndarray,
    object_ids: Sequence[int],
    *,
    rate_hz: float,
    trajectories: pa.Table | None = None,
) -> list[tuple[int, Any]]:
    """(log time, atcrf_msgs/Anticipation) of every anticipation of one session's table rows.

    `stamps_ns` are the stamps of the session's frames at `rate_hz` (the positions the tables
    count), `object_ids` its objects in order, `trajectories` the session's
    anticipated_trajectories rows (module docstring). ValueError when the rows do not describe
    whole hypotheses of this session (the message names the hypothesis)."""
    if rate_hz <= 0:
        raise ValueError(f"rate_hz must be positive, got {rate_hz}")
    if anticipations.num_rows == 0 and object_anticipations.num_rows == 0:
        return []
    h = _Hypotheses(anticipations, object_anticipations, object_ids)
    stamps_ns = np.asarray(stamps_ns, dtype=np.int64)
    observed = h.keys["observed_until_frame"].astype(np.int64)
    if len(stamps_ns) == 0 or observed.max() >= len(stamps_ns) or observed.min() < 0:
        raise ValueError(
            f"anticipations observed until positions {observed.min()}..{observed.max()}, "
            f"the session has {len(stamps_ns)} frames"
        )
    starts = _run_starts(h.hypothesis, [h.sub_activity, h.affordance])
    ends = _run_ends(starts, len(h.hypothesis))
    first_stamps = future_stamps(h.position[starts], stamps_ns, rate_hz)
    last_stamps = future_stamps(h.position[ends], stamps_ns, rate_hz)
    run_bounds = np.searchsorted(h.hypothesis[starts], np.arange(len(observed) + 1))

    Message, Hypothesis, Run = (m.msg_class(t) for t in (m.ANTICIPATION, m.ANTICIPATION_HYPOTHESIS, m.ANTICIPATED_RUN))
    no_positions = np.zeros(0, dtype=np.float64)
    object_ids_msg = np.asarray(object_ids, dtype=np.uint32)

    sub_activities = h.sub_activities[h.sub_activity[starts]].tolist()
    affordances = h.affordances[h.affordance[starts]].tolist()
    hypothesis_key = [tuple(_python(h.keys[k][g]) for k in HYPOTHESIS_KEYS) for g in range(len(observed))]
    moved = _trajectories_by_key(trajectories)
    unknown = set(moved) - set(hypothesis_key)
    if unknown:
        raise ValueError(
            f"anticipated_trajectories names a hypothesis the anticipations do not have: "
            f"{dict(zip(HYPOTHESIS_KEYS, min(unknown)))}"
        )

    def moved_over(g: int, first: int, last: int) -> tuple[int, np.ndarray]:
        """The run's moved_object and positions, of hypothesis g's trajectory."""
        if hypothesis_key[g] not in moved:
            return NO_MOVED_OBJECT, no_positions
        mover, positions, _ = moved[hypothesis_key[g]]
        rows = positions[first - h.start[g] : last - h.start[g] + 1]
        if len(rows) != last - first + 1:
            raise ValueError(
                f"hypothesis ({_describe(h.keys, g)}): its trajectory covers {len(positions)} frames, its runs more"
            )
        return moved_object_code(mover), rows.ravel()

    runs = []
    for g, first, last, first_stamp, last_stamp, sub_activity, affordance in zip(
        h.hypothesis[starts].tolist(),
        h.position[starts].tolist(),
        h.position[ends].tolist(),
        first_stamps.tolist(),
        last_stamps.tolist(),
        sub_activities,
        affordances,
    ):
        code, positions = moved_over(g, first, last)
        runs.append(
            Run(
                first_position=first,
                last_position=last,
                first_stamp=m.time(first_stamp),
                last_stamp=m.time(last_stamp),
                sub_activity=sub_activity,
                affordances=affordance,
                moved_object=code,
                moved_object_positions=positions,
            )
        )

    new_message = np.ones(len(observed), dtype=bool)
    new_message[1:] = h.message_key[1:] != h.message_key[:-1]
    bounds = [*np.flatnonzero(new_message).tolist(), len(observed)]
    out = []
    for first, end in zip(bounds[:-1], bounds[1:]):
        stamp = int(stamps_ns[observed[first]])
        out.append(
            (
                stamp,
                Message(
                    header=m.header(stamp),
                    observed_until_stamp=m.time(stamp),
                    observed_until_position=int(observed[first]),
                    rate_hz=float(rate_hz),
                    horizon_s=float(h.keys["horizon_s"][first]),
                    method=str(h.keys["method"][first]),
                    segmentation=str(h.keys["segmentation"][first]),
                    fold=str(h.keys["fold"][first]),
                    object_ids=object_ids_msg,
                    hypotheses=[
                        Hypothesis(
                            rank=int(h.keys["rank"][g]),
                            weight=float(h.keys["weight"][g]),
                            runs=runs[run_bounds[g] : run_bounds[g + 1]],
                            target=moved[hypothesis_key[g]][2] if hypothesis_key[g] in moved else no_positions,
                        )
                        for g in range(first, end)
                    ],
                ),
            )
        )
    return out


def anticipations_from_messages(messages: Sequence[Any], session_id: str, subject: str) -> tuple[pa.Table, pa.Table]:
    """The (anticipations, object_anticipations) tables of decoded atcrf_msgs/Anticipation
    messages of one session: each row the longest run of its own label, truth null, rows in
    order of HYPOTHESIS_KEYS (then object, then first frame)."""
    object_ids = {tuple(int(i) for i in msg.object_ids) for msg in messages}
    if len(object_ids) > 1:
        raise ValueError(
            f"the anticipation messages name different objects {sorted(object_ids)}: one session's, please"
        )
    ids = np.array(next(iter(object_ids), ()), dtype=np.int64)
    hypotheses: list[tuple] = []  # per hypothesis: its HYPOTHESIS_KEYS and weight
    run_of: list[int] = []  # per run: its hypothesis
    first, last, sub, affordance = [], [], [], []
    for msg in messages:
        point = (msg.observed_until_position, msg.method, msg.segmentation, msg.fold, msg.horizon_s)
        for hyp in msg.hypotheses:
            hypotheses.append((*point, hyp.rank, hyp.weight))
            for run in hyp.runs:
                if len(run.affordances) != len(ids):
                    raise ValueError(
                        f"anticipation message of {msg.method}/{msg.segmentation} at position "
                        f"{msg.observed_until_position}: a run has {len(run.affordances)} affordances "
                        f"for {len(ids)} objects"
                    )
                run_of.append(len(hypotheses) - 1)
                first.append(run.first_position)
                last.append(run.last_position)
                sub.append(run.sub_activity)
                affordance.append(list(run.affordances))
    if not run_of:
        return ANTICIPATIONS_SCHEMA.empty_table(), OBJECT_ANTICIPATIONS_SCHEMA.empty_table()
    keys = dict(zip((*HYPOTHESIS_KEYS, "weight"), (np.array(v, dtype=object) for v in zip(*hypotheses))))
    hyp_of = np.array(run_of, dtype=np.int64)
    firsts, lasts = np.array(first, dtype=np.int64), np.array(last, dtype=np.int64)
    affordances = np.array(affordance, dtype=object).reshape(len(run_of), len(ids))

    def rows(schema: pa.Schema, label: str, labels: np.ndarray, extra: dict[str, Any]) -> pa.Table:
        """One row per longest run of `labels` (per run of a message) within a hypothesis."""
        starts = _run_starts(hyp_of, [labels])
        n = len(starts)
        columns: dict[str, Any] = {k: v[hyp_of[starts]].tolist() for k, v in keys.items()}
        columns |= {"subject": [subject] * n, "session_id": [session_id] * n, "truth": [None] * n}
        columns |= {"first_frame": firsts[starts], "last_frame": lasts[_run_ends(starts, len(hyp_of))]}
        columns |= {name: [value] * n for name, value in extra.items()}
        columns[label] = labels[starts].tolist()
        return pa.table({f.name: pa.array(columns[f.name], f.type) for f in schema}, schema=schema)

    anticipations = rows(ANTICIPATIONS_SCHEMA, "sub_activity", np.array(sub, dtype=object), {})
    per_object = [
        rows(OBJECT_ANTICIPATIONS_SCHEMA, "affordance", affordances[:, o], {"object_index": o, "object_id": int(i)})
        for o, i in enumerate(ids)
    ]
    objects = pa.concat_tables(per_object) if per_object else OBJECT_ANTICIPATIONS_SCHEMA.empty_table()
    order = [(k, "ascending") for k in HYPOTHESIS_KEYS]
    return (
        anticipations.sort_by([*order, ("first_frame", "ascending")]),
        objects.sort_by([*order, ("object_index", "ascending"), ("first_frame", "ascending")]),
    )


def trajectories_from_messages(messages: Sequence[Any], session_id: str, subject: str) -> pa.Table:
    """The anticipated_trajectories rows of decoded atcrf_msgs/Anticipation messages of one
    session: one per hypothesis whose runs move something, in order of HYPOTHESIS_KEYS."""
    cols: dict[str, list] = {f.name: [] for f in ANTICIPATED_TRAJECTORIES_SCHEMA}
    for msg in messages:
        for hyp in msg.hypotheses:
            codes = {int(run.moved_object) for run in hyp.runs}
            if codes == {NO_MOVED_OBJECT}:
                continue
            where = f"anticipation message of {msg.method}/{msg.segmentation} at position {msg.observed_until_position}"
            if len(codes) > 1 or NO_MOVED_OBJECT in codes:
                raise ValueError(f"{where}: rank {hyp.rank}'s runs move different things {sorted(codes)}")
            mover = mover_of_code(codes.pop())
            target = np.asarray(hyp.target, dtype=np.float64)
            if target.shape not in ((0,), (3,)):
                raise ValueError(f"{where}: rank {hyp.rank}'s target has {len(target)} values (expected 3 or none)")
            row = {
                "method": msg.method,
                "segmentation": msg.segmentation,
                "fold": msg.fold,
                "subject": subject,
                "session_id": session_id,
                "observed_until_frame": int(msg.observed_until_position),
                "horizon_s": float(msg.horizon_s),
                "rank": int(hyp.rank),
                "weight": float(hyp.weight),
                "first_frame": int(hyp.runs[0].first_position),
                "last_frame": int(hyp.runs[-1].last_position),
                "mover": mover,
                "object_id": int(msg.object_ids[mover]) if mover >= 0 else None,
                "positions": np.concatenate([run.moved_object_positions for run in hyp.runs]).tolist(),
            }
            row |= dict(zip(TARGET_COLUMNS, target.tolist() if len(target) else [None] * 3))
            for name, value in row.items():
                cols[name].append(value)
    table = pa.table(cols, schema=ANTICIPATED_TRAJECTORIES_SCHEMA)
    return table.sort_by([(k, "ascending") for k in HYPOTHESIS_KEYS])
