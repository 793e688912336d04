"""Cumulative (thermometer) binning: each raw value becomes 10 binary features (paper section 6,
FEATURES_SPEC 4), with thresholds fitted on the training fold only.

Pooling (the ATCRF variant, 4.2): per kind and column, the values of all given segments are pooled
(object nodes over all objects, object-object edges over all ordered pairs, temporal edges over all
consecutive segment pairs). `fit_bins` sees only the feature sets it is given; `fit_fold_bins`
drops the held-out subject's sessions first, so a test session can never move a threshold.

Thresholds: with the pooled finite values sorted as v(0..N-1), theta_k = v(ceil(k N / 10) - 1)
for k = 1..10, the empirical k/10 quantile. This departs from the ATCRF code's v(k floor(N / 10)),
which for N < 10 puts every threshold at the minimum and for N divisible by 10 repeats theta_9 as
theta_10; the quantile form is defined for every N >= 1, is non-decreasing, handles ties by the
sort, and puts theta_10 at the training maximum. A constant feature gets ten equal thresholds, so
its bits are constant. A column with no finite training value gets NaN thresholds.

Bits (4.1): b_k = 1 if x <= theta_k, feature-major (position 10 i + k - 1). A NaN raw value, or a
NaN threshold, gives 0 bits: no evidence.
"""

from __future__ import annotations

import json
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from schemas.feature_tables import KINDS, N_BINS, feature_columns_of
from stages.crf.graph import SegmentGraph
from stages.features.segment import FeatureSet

if TYPE_CHECKING:
    import pyarrow as pa

THRESHOLDS_FORMAT = "atcrf.bin_thresholds/1"


@dataclass(frozen=True)
class KindThresholds:
    columns: tuple[str, ...]
    thresholds: np.ndarray  # (F, N_BINS) float64, non-decreasing per row
    counts: np.ndarray  # (F,) int64: finite training values per column


@dataclass(frozen=True)
class BinThresholds:
    """Fitted thresholds of every kind (keys of schemas.feature_tables.KINDS)."""

    kinds: dict[str, KindThresholds]

    def binarize(self, kind: str, columns: Sequence[str], values: np.ndarray) -> np.ndarray:
        """(..., F) raw values with the given columns -> (..., F * N_BINS) uint8 bits."""
        fitted = self.kinds[kind]
        where = {name: i for i, name in enumerate(fitted.columns)}
        missing = [c for c in columns if c not in where]
        if missing:
            raise ValueError(f"BinThresholds: no thresholds for {kind} columns {missing}")
        theta = fitted.thresholds[[where[c] for c in columns]]  # (F, N_BINS)
        values = np.asarray(values, dtype=np.float64)
        bits = values[..., None] <= theta  # NaN on either side compares False
        return bits.reshape(values.shape[:-1] + (len(columns) * N_BINS,)).astype(np.uint8)

    def to_json(self) -> str:
        """Deterministic JSON (sorted keys, shortest round-trip floats, NaN as null)."""
        doc = {
            "format": THRESHOLDS_FORMAT,
            "n_bins": N_BINS,
            "kinds": {
                kind: {
                    "columns": list(t.columns),
                    "counts": [int(c) for c in t.counts],
                    "thresholds": [[None if np.isnan(v) else float(v) for v in row] for row in t.thresholds],
                }
                for kind, t in self.kinds.items()
            },
        }
        return json.dumps(doc, sort_keys=True, separators=(",", ":"), allow_nan=False)

    @classmethod
    def from_json(cls, text: str) -> BinThresholds:
        doc = json.loads(text)
        if doc.get("format") != THRESHOLDS_FORMAT or doc.get("n_bins") != N_BINS:
            raise ValueError(
                f"bin thresholds: format {doc.get('format')!r} with {doc.get('n_bins')} bins (expected "
                f"{THRESHOLDS_FORMAT!r}, {N_BINS})"
            )
        kinds = {}
        for kind, t in doc["kinds"].items():
            rows = np.array(
                [[np.nan if v is None else v for v in row] for row in t["thresholds"]], dtype=np.float64
            ).reshape(-1, N_BINS)
            kinds[kind] = KindThresholds(tuple(t["columns"]), rows, np.asarray(t["counts"], dtype=np.int64))
        return cls(kinds)

    def to_arrow(self) -> pa.Table:
        """One row per (kind, column): kind, column, count, theta_1..theta_10 (null for NaN)."""
        import pyarrow as pa

        kinds = sorted(self.kinds)
        rows = [
            (kind, name, int(t.counts[i]), t.thresholds[i])
            for kind in kinds
            for t in [self.kinds[kind]]
            for i, name in enumerate(t.columns)
        ]
        theta = np.array([r[3] for r in rows], dtype=np.float64).reshape(-1, N_BINS)
        columns = {
            "kind": pa.array([r[0] for r in rows], pa.string()),
            "column": pa.array([r[1] for r in rows], pa.string()),
            "count": pa.array([r[2] for r in rows], pa.int64()),
        }
        for k in range(N_BINS):
            columns[f"theta_{k + 1}"] = pa.array(theta[:, k], pa.float64(), mask=np.isnan(theta[:, k]))
        return pa.table(columns, metadata={"atcrf.format": THRESHOLDS_FORMAT})

    @classmethod
    def from_arrow(cls, table: pa.Table) -> BinThresholds:
        kind = table.column("kind").to_pylist()
        name = table.column("column").to_pylist()
        count = table.column("count").to_numpy()
        theta = np.stack(
            [table.column(f"theta_{k + 1}").to_numpy(zero_copy_only=False).astype(np.float64) for k in range(N_BINS)],
            axis=1,
        )
        kinds = {}
        for k in dict.fromkeys(kind):
            rows = [i for i, v in enumerate(kind) if v == k]
            kinds[k] = KindThresholds(tuple(name[i] for i in rows), theta[rows], count[rows].astype(np.int64))
        return cls(kinds)


def quantile_thresholds(values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(R, F) pooled raw values -> (F, N_BINS) thresholds and (F,) finite counts (module docstring)."""
    values = np.asarray(values, dtype=np.float64)
    finite = np.isfinite(values)
    counts = finite.sum(axis=0)
    ordered = np.sort(np.where(finite, values, np.inf), axis=0)  # finite values first
    k = np.arange(1, N_BINS + 1)
    index = np.ceil(k[None, :] * counts[:, None] / N_BINS).astype(np.int64) - 1  # (F, N_BINS)
    safe = np.clip(index, 0, max(values.shape[0] - 1, 0))
    if values.shape[0] == 0:
        return np.full((values.shape[1], N_BINS), np.nan), counts.astype(np.int64)
    theta = np.take_along_axis(ordered, safe.T, axis=0).T
    theta[counts == 0] = np.nan
    return theta, counts.astype(np.int64)


TrainingItem = FeatureSet | Mapping[str, "pa.Table"]
"""A session's features: a FeatureSet, or its six Arrow tables (`FeatureSet.tables()`, e.g. read
back from Parquet)."""


def pooled_rows(item: TrainingItem, kind: str) -> tuple[tuple[str, ...], np.ndarray]:
    """The columns and (R, F) rows of one kind that binning pools: object-object without the
    diagonal (the tables have no diagonal rows)."""
    if isinstance(item, FeatureSet):
        values = item.array(kind)
        if kind == "object_object":
            values = values[:, ~np.eye(item.n_objects, dtype=bool)]
        return item.columns[kind], values.reshape(-1, values.shape[-1])
    table = item[kind]
    columns = feature_columns_of(table.schema)
    rows = (
        np.stack([table.column(c).to_numpy(zero_copy_only=False).astype(np.float64) for c in columns], axis=-1)
        if columns
        else np.zeros((table.num_rows, 0))
    )
    return columns, rows


def subject_of(item: TrainingItem) -> str:
    if isinstance(item, FeatureSet):
        return item.subject
    return str(item["skeleton"].column("subject")[0].as_py())


def fit_bins(training: Iterable[TrainingItem]) -> BinThresholds:
    """Thresholds from the given (training) sessions only, all with the same columns."""
    training = list(training)
    if not training:
        raise ValueError("fit_bins: no training feature sets")
    kinds = {}
    for kind in KINDS:
        pooled = [pooled_rows(item, kind) for item in training]
        columns = pooled[0][0]
        if any(c != columns for c, _ in pooled):
            raise ValueError(f"fit_bins: the training sessions have different {kind} columns")
        theta, counts = quantile_thresholds(np.concatenate([rows for _, rows in pooled], axis=0))
        kinds[kind] = KindThresholds(columns, theta, counts)
    return BinThresholds(kinds)


def fit_fold_bins(sessions: Iterable[TrainingItem], held_out_subject: str) -> BinThresholds:
    """Thresholds for the fold that tests on `held_out_subject`: its sessions are never seen."""
    return fit_bins(item for item in sessions if subject_of(item) != held_out_subject)


@dataclass(frozen=True)
class BinnedFeatureSet:
    """Binary features of one session: arrays as in FeatureSet, last axis = 10 x columns."""

    session_id: str
    subject: str
    object_ids: tuple[int, ...]
    object_types: tuple[str, ...]
    arrays: dict[str, np.ndarray]  # kind -> uint8 array
    columns: dict[str, tuple[str, ...]]  # raw columns per kind


def apply_bins(features: FeatureSet, thresholds: BinThresholds) -> BinnedFeatureSet:
    """Bin every kind of `features` (any column subset, e.g. after `additive_only`)."""
    arrays = {kind: thresholds.binarize(kind, features.columns[kind], features.array(kind)) for kind in KINDS}
    k = features.n_objects
    arrays["object_object"][:, np.arange(k), np.arange(k)] = 0
    return BinnedFeatureSet(
        features.session_id,
        features.subject,
        features.object_ids,
        features.object_types,
        arrays,
        dict(features.columns),
    )


def to_graph_arrays(binned: BinnedFeatureSet) -> SegmentGraph:
    """The CRF's segment graph (stages.crf.graph.SegmentGraph) of one binned session, as float64
    0/1 arrays: phi_o (S, K, Fo), phi_s (S, Fs), phi_oo (S, K, K, Foo) with a zero diagonal,
    phi_so (S, K, Fso), phi_to (S-1, K, Fot), phi_ts (S-1, Fst)."""
    a = {kind: array.astype(np.float64) for kind, array in binned.arrays.items()}
    return SegmentGraph(
        phi_o=a["object"],
        phi_s=a["skeleton"],
        phi_oo=a["object_object"],
        phi_so=a["skeleton_object"],
        phi_to=a["temporal_object"],
        phi_ts=a["temporal_skeleton"],
        object_types=binned.object_types,
    )
