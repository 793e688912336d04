"""Simulated sessions in memory (no depth rendering: objects at their true centroids) and the
detection and anticipation models of a small fold, for the anticipation tests and bench."""

from __future__ import annotations

from dataclasses import replace
from functools import cache

import numpy as np

from schemas.vocab import N_JOINTS, N_ORIENTED_JOINTS
from stages.anticipation.models import DEFAULT_CONTACT_M, AnticipationModel, fit_anticipation_model
from stages.anticipation.motion import MotionModel, fit_motion_model
from stages.crf.energy import energy
from stages.crf.graph import Labels
from stages.detection.examples import SessionFeatures, labels_of, session_graph
from stages.detection.model import DetectionModel, fit_detection_model
from stages.features.frame import frame_quantities
from stages.features.segment import features_for_segments, raw_features
from stages.geometry import openni_mm_to_canonical
from stages.ingest.simulate import SimulationConfig, simulate_video
from stages.segmentation.candidates import SegmentationParams, session_scorer
from stages.segmentation.scorer import LengthPrior, fit_segment_cost, log_normal_lengths
from stages.session import Labeling, Session, SessionInfo, empty_object_arrays

CONFIG = SimulationConfig(seed=3, depth=False)
STRIDE = 2
TRAIN = [(s, a) for s in (1, 3, 4) for a in ("making_cereal", "arranging_objects", "taking_food")]
TEST = [(5, "making_cereal"), (5, "arranging_objects")]


@cache
def simulated_session(subject: int, activity: str, index: int = 0, seed: int = CONFIG.seed) -> Session:
    """The simulated video (CONFIG with simulator seed `seed`) as a session: the tracker's joints,
    true object centroids (NaN where the object tracker failed), the video's ground truth."""
    v = simulate_video(replace(CONFIG, seed=seed), subject, activity, index)
    n, k = v.n_frames, len(v.object_ids)
    objects = empty_object_arrays(n, k)
    centroids = openni_mm_to_canonical(v.true_object_centroids_mm)
    centroids[v.tracker_failed] = np.nan
    objects["object_centroids"] = centroids
    objects["object_boxes"] = v.tracked_boxes.astype(np.float64)
    objects["object_transforms"] = v.transforms.astype(np.float64)
    info = SessionInfo(
        v.video_id,
        f"Subject{subject}",
        activity,
        tuple(v.object_ids),
        tuple(v.object_types),
        "simulated-cad120",
        "0" * 64,
        CONFIG.rate_hz,
        simulated=True,
    )
    return Session(
        info=info,
        frames=np.arange(1, n + 1, dtype=np.int64),
        stamps_ns=np.rint(np.arange(n) * 1e9 / CONFIG.rate_hz).astype(np.int64),
        tracked=np.ones(n, dtype=bool),
        joint_positions=openni_mm_to_canonical(v.noisy_joints_mm),
        joint_confidence=np.ones((n, N_JOINTS)),
        joint_orientations=np.zeros((n, N_ORIENTED_JOINTS, 9)),
        orientation_confidence=np.ones((n, N_ORIENTED_JOINTS)),
        ground_truth=Labeling("ground_truth", "ground_truth", activity, tuple(v.object_ids), tuple(v.segments)),
        **objects,
    )


def session_features(session: Session) -> SessionFeatures:
    features = raw_features(session, stride=STRIDE)
    assert session.ground_truth is not None
    return SessionFeatures(features, session.info.activity, labels_of(session.ground_truth, session.n_objects))


@cache
def training_features() -> tuple[SessionFeatures, ...]:
    return tuple(session_features(simulated_session(s, a)) for s, a in TRAIN)


@cache
def fold_models() -> tuple[DetectionModel, AnticipationModel]:
    """The detection model (few cutting-plane iterations) and anticipation model of the fold
    trained on TRAIN."""
    train = list(training_features())
    detection, _, _ = fit_detection_model(
        train, C_grid=(0.1,), losses=("hamming",), max_iterations=15, inner_max_iterations=5
    )
    return detection, fit_anticipation_model(train, detection.thresholds)


@cache
def fold_motion() -> MotionModel:
    """The motion model of the fold trained on TRAIN."""
    return fit_motion_model([simulated_session(s, a) for s, a in TRAIN], DEFAULT_CONTACT_M)


def augmented_energy(past, detection: DetectionModel, frames, chain) -> float:
    """The full CRF energy of the past graph augmented with `chain`'s future segments over
    `frames` (the observed ones followed by the future's), computed from scratch: the independent
    reference of the anticipation code's future energies."""
    numbers = frames.frame_numbers
    segments = [(int(numbers[a]), int(numbers[b])) for a, b in zip(past.starts, past.ends)]
    position = past.observed_until + 1 + chain.remaining
    for length in chain.lengths:
        segments.append((int(numbers[position]), int(numbers[position + length - 1])))
        position += length
    graph = session_graph(features_for_segments(frames, segments, past.features.stride), detection.thresholds, False)
    labels = Labels(
        np.r_[past.labels.sub_activity[:-1], chain.current, chain.subs].astype(np.int64),
        np.vstack([past.labels.affordance, np.array(chain.affs)]).astype(np.int64),
    )
    return energy(graph, detection.weights["full"], labels)


@cache
def fold_segmentation_terms() -> SegmentationParams:
    """Segmentation terms of the fold trained on TRAIN as the segment step learns them, cut short:
    the length prior's log-normal on the training segment lengths, its cost the one at which the
    DP's best segmentations of the training sessions have as many segments as their ground truth
    (scorer.fit_segment_cost), its weight that cost's size (no grid search, no boundary evidence)."""
    detection, model = fold_models()
    sessions = [simulated_session(s, a) for s, a in TRAIN]
    truths = [s.ground_truth for s in sessions]
    assert all(t is not None for t in truths)
    log_mean, log_std = log_normal_lengths([g.end_frame - g.start_frame + 1 for t in truths for g in t.segments])
    params = SegmentationParams(feature_stride=model.stride)
    scorers = [session_scorer(frame_quantities(s), detection, params) for s in sessions]
    anchor = fit_segment_cost(scorers, [len(t.segments) for t in truths])
    return replace(params, prior=LengthPrior(log_mean, log_std, abs(anchor), anchor))
