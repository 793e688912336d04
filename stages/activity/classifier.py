"""High-level activity from a session's (detected) segment labels.

A session is described by what was detected in it, never by its ground truth: the share of
frames given each sub-activity, the share of segments in which each affordance was taken by
some object, the share of each sub-activity's segments in which each affordance was taken
(microwaving and taking food differ by whether the microwave contains during placing or during
moving), the sub-activity transition counts (normalised), which object types are present (an
input of the session, not a label), and how far the objects detected as movable rose or fell
while moving (stacking and unstacking have the same labels and differ only in that; from the
segment features' observed displacements). A multinomial logistic regression with L2 penalty,
fitted by L-BFGS on the training fold, maps that to one of the 10 activities. Deterministic:
the optimiser starts from zeros.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from schemas.vocab import ACTIVITIES, AFFORDANCE_INDEX, AFFORDANCES, OBJECT_TYPES, SUB_ACTIVITIES, SUB_ACTIVITY_INDEX
from stages.features.segment import FeatureSet
from stages.session import Labeling

N_FEATURES = (
    len(SUB_ACTIVITIES)
    + len(AFFORDANCES)
    + len(SUB_ACTIVITIES) * len(AFFORDANCES)
    + len(SUB_ACTIVITIES) ** 2
    + len(OBJECT_TYPES)
    + 1
)
RISE_SCALE_M = 0.1  # the rise of moved objects in tenths of a metre, the other entries' order of size


def session_descriptor(labeling: Labeling, features: FeatureSet) -> np.ndarray:
    """The fixed-length description of one labeled session (see module docstring); `features`
    are the segment features of the labeling's segmentation."""
    if features.n_segments != len(labeling.segments):
        raise ValueError(
            f"session {features.session_id}: {len(labeling.segments)} labelled segments "
            f"but features of {features.n_segments}"
        )
    k2, k1 = len(SUB_ACTIVITIES), len(AFFORDANCES)
    sub = np.zeros(k2)
    aff = np.zeros(k1)
    aff_by_sub = np.zeros((k2, k1))
    segments_of = np.zeros(k2)
    trans = np.zeros((k2, k2))
    previous = None
    for seg in labeling.segments:
        s = SUB_ACTIVITY_INDEX[seg.sub_activity]
        sub[s] += seg.length
        segments_of[s] += 1
        for a in set(seg.affordances):
            aff[AFFORDANCE_INDEX[a]] += 1
            aff_by_sub[s, AFFORDANCE_INDEX[a]] += 1
        if previous is not None:
            trans[previous, s] += 1
        previous = s
    n_segments = max(len(labeling.segments), 1)
    types = np.array([t in features.object_types for t in OBJECT_TYPES], dtype=np.float64)
    return np.concatenate(
        [
            sub / max(sub.sum(), 1.0),
            aff / n_segments,
            (aff_by_sub / np.maximum(segments_of[:, None], 1.0)).ravel(),
            trans.ravel() / n_segments,
            types,
            [movable_rise(labeling, features) / RISE_SCALE_M],
        ]
    )


def movable_rise(labeling: Labeling, features: FeatureSet) -> float:
    """Mean vertical displacement (m) of an object over the segments in which it is labelled
    movable; 0 when none is."""
    moving = np.array([[a == "movable" for a in seg.affordances] for seg in labeling.segments], dtype=bool)
    if not moving.any():
        return 0.0
    rise = features.array("object")[..., features.columns["object"].index("displacement_z")]
    return float(rise[moving].mean())


@dataclass(frozen=True)
class ActivityClassifier:
    weights: np.ndarray  # (n_activities, N_FEATURES + 1), last column is the bias

    def predict(self, descriptors: np.ndarray) -> np.ndarray:
        x = np.atleast_2d(descriptors)
        scores = x @ self.weights[:, :-1].T + self.weights[:, -1]
        return np.argmax(scores, axis=1)


def fit_activity_classifier(descriptors: np.ndarray, activities: np.ndarray, l2: float = 1e-2) -> ActivityClassifier:
    """Fit on training sessions: descriptors (n, N_FEATURES), activities (n,) indices into ACTIVITIES."""
    from scipy.optimize import minimize

    x = np.asarray(descriptors, dtype=np.float64)
    y = np.asarray(activities, dtype=np.int64)
    n, d = x.shape
    c = len(ACTIVITIES)
    onehot = np.zeros((n, c))
    onehot[np.arange(n), y] = 1.0
    xb = np.hstack([x, np.ones((n, 1))])

    def loss_and_grad(flat: np.ndarray) -> tuple[float, np.ndarray]:
        w = flat.reshape(c, d + 1)
        z = xb @ w.T
        z -= z.max(axis=1, keepdims=True)
        logp = z - np.log(np.exp(z).sum(axis=1, keepdims=True))
        p = np.exp(logp)
        loss = -(onehot * logp).sum() / n + 0.5 * l2 * (w[:, :-1] ** 2).sum()
        grad = (p - onehot).T @ xb / n
        grad[:, :-1] += l2 * w[:, :-1]
        return loss, grad.ravel()

    result = minimize(loss_and_grad, np.zeros(c * (d + 1)), jac=True, method="L-BFGS-B", options={"maxiter": 500})
    return ActivityClassifier(weights=result.x.reshape(c, d + 1))
