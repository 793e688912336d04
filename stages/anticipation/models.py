"""What anticipation learns on a fold's training sessions (ground-truth segments and labels only).

- Transition tables (Eq. 9's last factor, factorised): the next sub-activity given the last one
  (first order) or the last two (second order) and whether a hand touches some object; each
  object's next affordance given its type, its hand contact, its last affordance and the next
  sub-activity; and the same affordance table without object types (the paper's "no object
  types" variant). Smoothing is additive and hierarchical: every table is smoothed towards the
  one with one conditioning variable fewer, down to the uniform distribution (over the
  affordances the object's type allows, or all of them in the type-free table), with a pseudo-
  count of `smoothing` per class: P(c | ctx) = (n(ctx, c) + b P_base(c)) / (n(ctx) + b), b =
  smoothing x classes. Null is a context like any label but never an answer: the null column is
  dropped and the rows renormalised, so that no method anticipates null.
- Hand contact of an object at the end of a segment: the smaller of the two hands' distances to
  its centroid at the segment's last frame (the skeleton-object features' `last_*_hand_distance`)
  at most `contact_m`. It is what the features already carry, so the past's contact online is
  the same quantity at the last observed frame.
- Durations: per sub-activity, the distribution of segment lengths in frames, P(L = l | s) for
  l = 1..max_length (max_length = twice the longest training segment), smoothed towards the
  pooled distribution of all sub-activities, itself smoothed towards the uniform one. The
  remaining length of a segment that has lasted e frames is the survival conditioning
  P(L = e + r | s) / P(L >= e | s), r = 0..; a segment already longer than max_length ends now.
- Exemplars (nearest-neighbour baseline): every training segment's binned sub-activity node
  features (the fold's bin thresholds), where it starts in its session, and its session's
  per-frame labels from there on (sub-activity, and per object type the affordance of the
  session's first object of that type, -1 where it has none), null frames replaced by the
  nearest earlier non-null label (a session's leading null frames by its first non-null one).
- Temperature of the ATCRF-discrete weights exp(energy / temperature), and that of the particle
  methods' weights (their energies carry the future frames' trajectory terms, so the discrete
  one need not fit them): each chosen on the training fold by stages.anticipation.tuning (the
  fit step), or given.

Saved as a JSON file and .npy arrays whose bytes depend only on the inputs and parameters.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass, fields
from pathlib import Path

import numpy as np

from schemas.vocab import AFFORDANCE_INDEX, AFFORDANCES, OBJECT_TYPES, SUB_ACTIVITIES, TYPE_AFFORDANCES
from stages.detection.examples import SessionFeatures
from stages.features.binning import BinThresholds
from stages.features.segment import FeatureSet

K1, K2, N_TYPES = len(AFFORDANCES), len(SUB_ACTIVITIES), len(OBJECT_TYPES)
NULL = SUB_ACTIVITIES.index("null")
TYPE_INDEX = {t: i for i, t in enumerate(OBJECT_TYPES)}
MODEL_FORMAT = "atcrf.anticipation_model/2"  # 2: particle_temperature
DEFAULT_SMOOTHING = 0.5
DEFAULT_CONTACT_M = 0.15  # a hand this close to an object's centroid touches it
DEFAULT_TEMPERATURE = 1.0
HAND_DISTANCE_COLUMNS = ("last_active_hand_distance", "last_other_hand_distance")

ARRAYS = (
    "sub_first",
    "sub_second",
    "aff_typed",
    "aff_free",
    "duration",
    "exemplar_features",
    "exemplar_start",
    "exemplar_stop",
    "frame_sub",
    "frame_aff",
)
ANTICIPATION_MODEL_FILES: tuple[str, ...] = ("anticipation.json", *(f"anticipation_{name}.npy" for name in ARRAYS))


@dataclass(frozen=True)
class AnticipationModel:
    """Shapes: C = 2 (hand contact no / yes), T = len(OBJECT_TYPES), M exemplars, F frames."""

    sub_first: np.ndarray  # (C, K2, K2): P(next | last, contact with any object), null column 0
    sub_second: np.ndarray  # (C, K2, K2, K2): P(next | before last, last, contact)
    aff_typed: np.ndarray  # (T, C, K1, K2, K1): P(next | type, contact, last affordance, next sub-activity)
    aff_free: np.ndarray  # (C, K1, K2, K1): the same without the object type
    duration: np.ndarray  # (K2, max_length + 1): P(L = l | sub-activity), column 0 unused (0)
    exemplar_features: np.ndarray  # (M, Fs_bits) uint8: binned sub-activity node features
    exemplar_start: np.ndarray  # (M,) int64: the exemplar's first frame in frame_sub / frame_aff
    exemplar_stop: np.ndarray  # (M,) int64: one past the last frame of its session there
    frame_sub: np.ndarray  # (F,) int64: training sessions' per-frame sub-activity, never null
    frame_aff: np.ndarray  # (F, T) int64: per type the affordance of the first object of that type, -1 none
    rate_hz: float
    stride: int  # frame stride of the training features (the past's features use the same)
    smoothing: float
    contact_m: float
    temperature: float  # ATCRF-discrete's (and the chain methods' current labels)
    particle_temperature: float  # the particle methods' (atcrf, full, full_no_types)
    thresholds_digest: str  # sha256 of the bin thresholds the exemplars were binned with
    training_sessions: tuple[str, ...]

    @property
    def max_length(self) -> int:
        return int(self.duration.shape[1] - 1)

    def save(self, folder: Path) -> None:
        folder.mkdir(parents=True, exist_ok=True)
        meta = {
            "format": MODEL_FORMAT,
            **{f.name: getattr(self, f.name) for f in fields(self) if f.name not in ARRAYS},
        }
        meta["training_sessions"] = list(self.training_sessions)
        (folder / ANTICIPATION_MODEL_FILES[0]).write_text(json.dumps(meta, indent=1, sort_keys=True) + "\n")
        for name in ARRAYS:
            np.save(folder / f"anticipation_{name}.npy", getattr(self, name))

    @classmethod
    def load(cls, folder: Path) -> AnticipationModel:
        path = folder / ANTICIPATION_MODEL_FILES[0]
        if not path.is_file():
            raise FileNotFoundError(f"{path}: no anticipation model here (the fit step writes it)")
        meta = json.loads(path.read_text())
        if meta.pop("format", None) != MODEL_FORMAT:
            raise ValueError(f"{path}: not an anticipation model of format {MODEL_FORMAT!r}")
        meta["training_sessions"] = tuple(meta["training_sessions"])
        arrays = {name: np.load(folder / f"anticipation_{name}.npy") for name in ARRAYS}
        return cls(**arrays, **meta)


def thresholds_digest(thresholds: BinThresholds) -> str:
    return hashlib.sha256(thresholds.to_json().encode()).hexdigest()


def hand_contact(features: FeatureSet, contact_m: float) -> np.ndarray:
    """(S, K) bool: some hand within `contact_m` of the object's centroid at each segment's last frame."""
    columns = features.columns["skeleton_object"]
    missing = [c for c in HAND_DISTANCE_COLUMNS if c not in columns]
    if missing:
        raise ValueError(f"session {features.session_id}: skeleton_object features lack {missing} (hand contact)")
    distances = features.array("skeleton_object")[..., [columns.index(c) for c in HAND_DISTANCE_COLUMNS]]
    return np.nan_to_num(distances, nan=np.inf).min(axis=-1) <= contact_m


def smoothed(counts: np.ndarray, base: np.ndarray, pseudo: float) -> np.ndarray:
    """(counts + pseudo * base) / (row total + pseudo) over the last axis (`base` broadcasts)."""
    return (counts + pseudo * base) / (counts.sum(axis=-1, keepdims=True) + pseudo)


def without_null(table: np.ndarray) -> np.ndarray:
    """The sub-activity distributions (last axis) with null removed and renormalised."""
    out = table.copy()
    out[..., NULL] = 0.0
    return out / out.sum(axis=-1, keepdims=True)


def sub_activity_tables(
    sequences: list[np.ndarray], contacts: list[np.ndarray], smoothing: float
) -> tuple[np.ndarray, np.ndarray]:
    """First- and second-order tables (C, K2, K2) and (C, K2, K2, K2) from segment label sequences
    and, per segment, whether a hand touched some object at its end (module docstring)."""
    first = np.zeros((2, K2, K2))
    second = np.zeros((2, K2, K2, K2))
    for labels, touching in zip(sequences, contacts):
        h = touching.astype(np.int64)
        np.add.at(first, (h[:-1], labels[:-1], labels[1:]), 1.0)
        np.add.at(second, (h[1:-1], labels[:-2], labels[1:-1], labels[2:]), 1.0)
    pseudo = smoothing * K2
    by_last = smoothed(first.sum(axis=0), np.full(K2, 1.0 / K2), pseudo)  # (K2, K2)
    p_first = smoothed(first, by_last[None], pseudo)
    p_second = smoothed(second, p_first[:, None], pseudo)
    return without_null(p_first), without_null(p_second)


def affordance_tables(transitions: np.ndarray, smoothing: float) -> tuple[np.ndarray, np.ndarray]:
    """Typed (T, C, K1, K2, K1) and type-free (C, K1, K2, K1) tables from rows of (type, contact,
    last affordance, next sub-activity, next affordance) indices (module docstring)."""
    counts = np.zeros((N_TYPES, 2, K1, K2, K1))
    if len(transitions):
        np.add.at(counts, tuple(transitions.T), 1.0)
    allowed = np.zeros((N_TYPES, K1))
    for name, i in TYPE_INDEX.items():
        allowed[i, [AFFORDANCE_INDEX[a] for a in TYPE_AFFORDANCES[name]]] = 1.0
    pseudo_typed = (smoothing * allowed.sum(axis=1))[:, None, None, None, None]  # per type
    uniform = allowed / allowed.sum(axis=1, keepdims=True)  # (T, K1)
    by_sub = smoothed(counts.sum(axis=(1, 2)), uniform[:, None], pseudo_typed[:, :, 0, 0])  # (T, K2, K1)
    by_contact = smoothed(counts.sum(axis=2), by_sub[:, None], pseudo_typed[:, :, :, 0])  # (T, C, K2, K1)
    typed = smoothed(counts, by_contact[:, :, None], pseudo_typed)
    free_counts = counts.sum(axis=0)
    pseudo = smoothing * K1
    free_by_sub = smoothed(free_counts.sum(axis=(0, 1)), np.full(K1, 1.0 / K1), pseudo)  # (K2, K1)
    free_by_contact = smoothed(free_counts.sum(axis=1), free_by_sub[None], pseudo)  # (C, K2, K1)
    free = smoothed(free_counts, free_by_contact[:, None], pseudo)
    return typed, free


def duration_table(lengths: np.ndarray, labels: np.ndarray, smoothing: float, max_length: int) -> np.ndarray:
    """(K2, max_length + 1): P(L = l | s), smoothed towards the pooled lengths, those towards uniform."""
    counts = np.zeros((K2, max_length + 1))
    np.add.at(counts, (labels, np.minimum(lengths, max_length)), 1.0)
    uniform = np.r_[0.0, np.full(max_length, 1.0 / max_length)]
    pooled = smoothed(counts.sum(axis=0), uniform, smoothing * max_length)
    return smoothed(counts, pooled[None], smoothing * max_length)


def remaining_distribution(duration: np.ndarray, elapsed: int) -> np.ndarray:
    """P(remaining = r), r = 0..max_length - elapsed, of a segment with length distribution
    `duration` (max_length + 1,) that has lasted `elapsed` frames; [1.0] past max_length."""
    tail = duration[max(elapsed, 1) :]
    total = tail.sum()
    if elapsed > len(duration) - 1 or not total > 0:
        return np.ones(1)
    return tail / total


def per_frame_labels(session: SessionFeatures) -> tuple[np.ndarray, np.ndarray]:
    """(F,) sub-activity and (F, T) per-type affordance of each frame from the session's first
    segment's start to its last one's end, null replaced (module docstring)."""
    f, truth = session.features, session.known_truth
    lengths = (f.end_frames - f.start_frames + 1).astype(np.int64)
    sub = np.repeat(truth.sub_activity, lengths)
    known = sub != NULL
    if known.any():
        index = np.maximum.accumulate(np.where(known, np.arange(len(sub)), -1))
        sub = sub[np.where(index >= 0, index, int(np.argmax(known)))]
    else:
        sub = np.full_like(sub, 0)
    aff = np.full((len(sub), N_TYPES), -1, dtype=np.int64)
    for i, object_type in reversed(list(enumerate(f.object_types))):  # the first object of a type wins
        aff[:, TYPE_INDEX[object_type]] = np.repeat(truth.affordance[:, i], lengths)
    return sub, aff


def fit_anticipation_model(
    train: list[SessionFeatures],
    thresholds: BinThresholds,
    rate_hz: float = 14.0,
    smoothing: float = DEFAULT_SMOOTHING,
    contact_m: float = DEFAULT_CONTACT_M,
    temperature: float = DEFAULT_TEMPERATURE,
    particle_temperature: float = DEFAULT_TEMPERATURE,
) -> AnticipationModel:
    """Every part of the anticipation model from `train` (a fold's labelled training sessions,
    features under the ground-truth segmentation at `rate_hz`) and the fold's bin thresholds."""
    if not train:
        raise ValueError("fit_anticipation_model: no training sessions")
    if not smoothing > 0:
        raise ValueError(f"fit_anticipation_model: smoothing must be positive, got {smoothing}")
    strides = {s.features.stride for s in train}
    if len(strides) != 1:
        raise ValueError(f"fit_anticipation_model: training features have different strides {sorted(strides)}")
    sequences: list[np.ndarray] = []
    contacts: list[np.ndarray] = []
    transitions, lengths, exemplars = [], [], []
    starts, stops, frame_sub, frame_aff = [], [], [], []
    offset = 0
    for s in train:
        f, truth = s.features, s.known_truth
        touching = hand_contact(f, contact_m)  # (S, K)
        sequences.append(truth.sub_activity)
        contacts.append(np.asarray(touching.any(axis=1)))
        types = np.array([TYPE_INDEX[t] for t in f.object_types], dtype=np.int64)
        seg, obj = np.meshgrid(np.arange(f.n_segments - 1), np.arange(f.n_objects), indexing="ij")
        transitions.append(
            np.stack(
                [
                    types[obj].ravel(),
                    touching[seg, obj].ravel().astype(np.int64),
                    truth.affordance[seg, obj].ravel(),
                    truth.sub_activity[seg + 1].ravel(),
                    truth.affordance[seg + 1, obj].ravel(),
                ],
                axis=1,
            ).reshape(-1, 5)
        )
        length = (f.end_frames - f.start_frames + 1).astype(np.int64)
        lengths.append(length)
        exemplars.append(thresholds.binarize("skeleton", f.columns["skeleton"], f.array("skeleton")))
        sub, aff = per_frame_labels(s)
        starts.append(offset + np.concatenate([[0], np.cumsum(length)[:-1]]))
        stops.append(np.full(f.n_segments, offset + len(sub), dtype=np.int64))
        frame_sub.append(sub)
        frame_aff.append(aff)
        offset += len(sub)
    sub_first, sub_second = sub_activity_tables(sequences, contacts, smoothing)
    aff_typed, aff_free = affordance_tables(np.concatenate(transitions).astype(np.int64), smoothing)
    all_lengths = np.concatenate(lengths)
    duration = duration_table(all_lengths, np.concatenate(sequences), smoothing, 2 * int(all_lengths.max()))
    return AnticipationModel(
        sub_first=sub_first,
        sub_second=sub_second,
        aff_typed=aff_typed,
        aff_free=aff_free,
        duration=duration,
        exemplar_features=np.concatenate(exemplars).astype(np.uint8),
        exemplar_start=np.concatenate(starts).astype(np.int64),
        exemplar_stop=np.concatenate(stops).astype(np.int64),
        frame_sub=np.concatenate(frame_sub).astype(np.int64),
        frame_aff=np.concatenate(frame_aff).astype(np.int64),
        rate_hz=float(rate_hz),
        stride=int(strides.pop()),
        smoothing=float(smoothing),
        contact_m=float(contact_m),
        temperature=float(temperature),
        particle_temperature=float(particle_temperature),
        thresholds_digest=thresholds_digest(thresholds),
        training_sessions=tuple(s.features.session_id for s in train),
    )
