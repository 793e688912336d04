"""The detection model of one fold, learnt from its training sessions only.

Everything learnable comes from the training sessions: bin thresholds (pooled over their ground
truth segments), the SSVM's C and loss (chosen by cross-validation over the training subjects,
stages.detection.selection; the full model's choice serves the additive-only model too), the CRF
weights of the full and the additive-only model, two high-level activity classifiers and the class
frequencies the max-class baseline uses. `activity`, the one applied, is fitted on the cross-fitted
predicted labelings of the training sessions (each labelled by an inner model that never saw its
subject), because at test time it reads predicted labelings; `activity_truth_trained` is fitted on
their ground-truth labelings, kept for comparison. With a single training subject there are no
inner folds: the first grid point is used and both classifiers are the ground-truth one. Saved as
a folder of .npy / JSON files whose bytes depend only on the inputs and parameters (no timings, no dates).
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
from stages.detection.selection import DEFAULT_C_GRID, DEFAULT_LOSSES, InnerExample, Selection, select_hyperparameters
from stages.features.binning import BinThresholds, fit_bins

log = logging.getLogger(__name__)

MODEL_FILES = (
    "model.json",
    "thresholds.json",
    "weights_full.npy",
    "weights_additive.npy",
    "activity_weights.npy",
    "activity_truth_weights.npy",
)


@dataclass(frozen=True)
class DetectionModel:
    thresholds: BinThresholds
    weights: dict[str, Weights]  # "full", "additive"
    activity: ActivityClassifier  # fitted on cross-fitted predicted labelings
    activity_truth_trained: ActivityClassifier  # fitted on ground-truth labelings
    sub_activity_frequency: np.ndarray  # (K2,) training segment counts
    affordance_frequency: np.ndarray  # (K1,) training object-node counts
    activity_frequency: np.ndarray  # (n_activities,) training session counts
    training_sessions: tuple[str, ...]
    C: float
    loss: LossKind

    def save(self, folder: Path) -> None:
        folder.mkdir(parents=True, exist_ok=True)
        meta = {
            "training_sessions": list(self.training_sessions),
            "sizes": {name: vars(w.sizes) for name, w in self.weights.items()},
            "sub_activity_frequency": self.sub_activity_frequency.tolist(),
            "affordance_frequency": self.affordance_frequency.tolist(),
            "activity_frequency": self.activity_frequency.tolist(),
            "C": self.C,
            "loss": self.loss,
        }
        (folder / "model.json").write_text(json.dumps(meta, indent=1, sort_keys=True) + "\n")
        (folder / "thresholds.json").write_text(self.thresholds.to_json())
        for name, w in self.weights.items():
            np.save(folder / f"weights_{name}.npy", w.flat())
        np.save(folder / "activity_weights.npy", self.activity.weights)
        np.save(folder / "activity_truth_weights.npy", self.activity_truth_trained.weights)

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
            activity_truth_trained=ActivityClassifier(np.load(folder / "activity_truth_weights.npy")),
            sub_activity_frequency=np.asarray(meta["sub_activity_frequency"]),
            affordance_frequency=np.asarray(meta["affordance_frequency"]),
            activity_frequency=np.asarray(meta["activity_frequency"]),
            training_sessions=tuple(meta["training_sessions"]),
            C=float(meta["C"]),
            loss=meta["loss"],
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
    C_grid: tuple[float, ...] = DEFAULT_C_GRID,
    losses: tuple[LossKind, ...] = DEFAULT_LOSSES,
    epsilon: float = 0.01,
    max_iterations: int = 200,
    inner_epsilon: float = 0.05,
    inner_max_iterations: int = 20,
) -> tuple[DetectionModel, dict[str, SsvmResult], Selection | None]:
    """Fit every learnable part on `train` (ground-truth labelled sessions of the training fold):
    C and loss chosen over C_grid x losses by the inner folds (None when `train` has one subject),
    then the final fits on all of `train` at epsilon / max_iterations."""
    if not train:
        raise ValueError("fit_detection_model: no training sessions")
    thresholds = fit_bins([s.features for s in train])
    graphs = {
        name: [session_graph(s.features, thresholds, additive) for s in train]
        for name, additive in (("full", False), ("additive", True))
    }
    examples = {
        name: [
            TrainingExample(g, s.known_truth, allowing_truth(allowed_from_types(g), s.known_truth))
            for g, s in zip(gs, train)
        ]
        for name, gs in graphs.items()
    }
    selection = None
    C, loss = C_grid[0], losses[0]
    if len({s.features.subject for s in train}) > 1:
        inner = [
            InnerExample(s.features.session_id, s.features.subject, e, allowed_from_types(e.graph))
            for s, e in zip(train, examples["full"])
        ]
        selection = select_hyperparameters(inner, C_grid, losses, inner_epsilon, inner_max_iterations)
        C, loss = selection.C, selection.loss
    weights: dict[str, Weights] = {}
    results: dict[str, SsvmResult] = {}
    for name in ("full", "additive"):
        results[name] = fit_ssvm(examples[name], C=C, epsilon=epsilon, loss=loss, max_iterations=max_iterations)
        weights[name] = results[name].weights
        log.info("%s model: %d iterations, converged %s", name, results[name].iterations, results[name].converged)
    activities = np.array([ACTIVITY_INDEX[s.activity] for s in train])
    truth_trained = fit_activity_classifier(
        activity_descriptors(train, {s.features.session_id: s.known_truth for s in train}), activities
    )
    crossfit = (
        fit_activity_classifier(activity_descriptors(train, selection.crossfit), activities)
        if selection is not None
        else truth_trained
    )
    model = DetectionModel(
        thresholds=thresholds,
        weights=weights,
        activity=crossfit,
        activity_truth_trained=truth_trained,
        sub_activity_frequency=class_frequencies(
            np.concatenate([s.known_truth.sub_activity for s in train]), len(SUB_ACTIVITIES)
        ),
        affordance_frequency=class_frequencies(
            np.concatenate([s.known_truth.affordance.ravel() for s in train]), len(AFFORDANCES)
        ),
        activity_frequency=class_frequencies(activities, len(ACTIVITIES)),
        training_sessions=tuple(s.features.session_id for s in train),
        C=C,
        loss=loss,
    )
    return model, results, selection


def activity_descriptors(sessions: list[SessionFeatures], labels: dict[str, Labels]) -> np.ndarray:
    """The activity classifier's input for each session, from the labels given for it."""
    return np.array(
        [
            session_descriptor(labeling_of(labels[s.features.session_id], s.features, "", "ground_truth"), s.features)
            for s in sessions
        ]
    )
