"""The detection model of one fold, learnt from its training sessions only.

Everything learnable comes from the training sessions: bin thresholds (pooled over their ground
truth segments), the CRF weights of the full and the additive-only model (structural SVM), the
high-level activity classifier (fitted on the training sessions' ground-truth labelings) and the
class frequencies the max-class baseline uses. Saved as a folder of .npy / JSON files whose bytes
depend only on the inputs and parameters (no timings, no dates).
"""

from __future__ import annotations

import json
import logging
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from schemas.vocab import ACTIVITIES, ACTIVITY_INDEX, AFFORDANCES, SUB_ACTIVITIES
from stages.activity.classifier import ActivityClassifier, fit_activity_classifier, session_descriptor
from stages.baselines.simple import class_frequencies
from stages.crf.energy import Weights
from stages.crf.graph import AllowedLabels, FeatureSizes, Labels, allowed_from_types
from stages.crf.learning import LossKind, SsvmResult, TrainingExample, fit_ssvm
from stages.detection.examples import SessionFeatures, labeling_of, session_graph
from stages.features.binning import BinThresholds, fit_bins

log = logging.getLogger(__name__)

MODEL_FILES = ("model.json", "thresholds.json", "weights_full.npy", "weights_additive.npy", "activity_weights.npy")


@dataclass(frozen=True)
class DetectionModel:
    thresholds: BinThresholds
    weights: dict[str, Weights]  # "full", "additive"
    activity: ActivityClassifier
    sub_activity_frequency: np.ndarray  # (K2,) training segment counts
    affordance_frequency: np.ndarray  # (K1,) training object-node counts
    activity_frequency: np.ndarray  # (n_activities,) training session counts
    training_sessions: tuple[str, ...]

    def save(self, folder: Path) -> None:
        folder.mkdir(parents=True, exist_ok=True)
        meta = {
            "training_sessions": list(self.training_sessions),
            "sizes": {name: vars(w.sizes) for name, w in self.weights.items()},
            "sub_activity_frequency": self.sub_activity_frequency.tolist(),
            "affordance_frequency": self.affordance_frequency.tolist(),
            "activity_frequency": self.activity_frequency.tolist(),
        }
        (folder / "model.json").write_text(json.dumps(meta, indent=1, sort_keys=True) + "\n")
        (folder / "thresholds.json").write_text(self.thresholds.to_json())
        for name, w in self.weights.items():
            np.save(folder / f"weights_{name}.npy", w.flat())
        np.save(folder / "activity_weights.npy", self.activity.weights)

    @classmethod
    def load(cls, folder: Path) -> DetectionModel:
        meta = json.loads((folder / "model.json").read_text())
        weights = {
            name: Weights.from_flat(np.load(folder / f"weights_{name}.npy"), FeatureSizes(**sizes))
            for name, sizes in meta["sizes"].items()
        }
        return cls(
            thresholds=BinThresholds.from_json((folder / "thresholds.json").read_text()),
            weights=weights,
            activity=ActivityClassifier(np.load(folder / "activity_weights.npy")),
            sub_activity_frequency=np.asarray(meta["sub_activity_frequency"]),
            affordance_frequency=np.asarray(meta["affordance_frequency"]),
            activity_frequency=np.asarray(meta["activity_frequency"]),
            training_sessions=tuple(meta["training_sessions"]),
        )


def allowing_truth(allowed: AllowedLabels, truth: Labels) -> AllowedLabels:
    """The type restriction widened where the ground truth uses a label its type does not list
    (real annotations may), so that training never sees an impossible truth."""
    sub = allowed.sub_activity.copy()
    aff = allowed.affordance.copy()
    s_idx = np.arange(truth.sub_activity.shape[0])
    sub[s_idx, truth.sub_activity] = True
    seg, obj = np.indices(truth.affordance.shape)
    aff[seg, obj, truth.affordance] = True
    return AllowedLabels(sub, aff)


def fit_detection_model(
    train: list[SessionFeatures],
    C: float = 0.1,
    epsilon: float = 0.01,
    loss: LossKind = "hamming",
    max_iterations: int = 200,
) -> tuple[DetectionModel, dict[str, SsvmResult]]:
    """Fit every learnable part on `train` (ground-truth labelled sessions of the training fold)."""
    if not train:
        raise ValueError("fit_detection_model: no training sessions")
    thresholds = fit_bins([s.features for s in train])
    weights: dict[str, Weights] = {}
    results: dict[str, SsvmResult] = {}
    for name, additive in (("full", False), ("additive", True)):
        examples = []
        for s in train:
            graph = session_graph(s.features, thresholds, additive)
            truth = s.known_truth
            examples.append(TrainingExample(graph, truth, allowing_truth(allowed_from_types(graph), truth)))
        results[name] = fit_ssvm(examples, C=C, epsilon=epsilon, loss=loss, max_iterations=max_iterations)
        weights[name] = results[name].weights
        log.info("%s model: %d iterations, converged %s", name, results[name].iterations, results[name].converged)
    descriptors = np.array(
        [
            session_descriptor(labeling_of(s.known_truth, s.features, "truth", "ground_truth"), s.features.object_types)
            for s in train
        ]
    )
    activities = np.array([ACTIVITY_INDEX[s.activity] for s in train])
    model = DetectionModel(
        thresholds=thresholds,
        weights=weights,
        activity=fit_activity_classifier(descriptors, activities),
        sub_activity_frequency=class_frequencies(
            np.concatenate([s.known_truth.sub_activity for s in train]), len(SUB_ACTIVITIES)
        ),
        affordance_frequency=class_frequencies(
            np.concatenate([s.known_truth.affordance.ravel() for s in train]), len(AFFORDANCES)
        ),
        activity_frequency=class_frequencies(activities, len(ACTIVITIES)),
        training_sessions=tuple(s.features.session_id for s in train),
    )
    return model, results
