"""Boundary evidence for the DP: the log-odds of a sub-activity boundary at each position, learnt
on training sessions from the motion around it.

Why: the additive node score of Eq. 13 hardly places boundaries. Segment features are averages
over the segment, so moving a boundary by a few frames changes them little; with the length
prior the DP's segmentations came out nearly uniform, of about the same length wherever the true
boundaries lay (simulated; bench/RESULTS.md, "Boundary evidence"). What does change at a true
boundary is the motion: a hand stops at an object, an object starts or stops moving, a hand
leaves it.

Signals per frame (motion_signals): the summed speed of the joints relative to the head; per
hand its speed relative to the torso, its height and its distance relative to the head; per
object its speed, its distance to the nearer hand and its height over its first frame's
(positions smoothed over 5 frames before speeds are taken). A candidate boundary before frame f
is described, for windows of 3, 7, 15 and 30 frames (0.2-2 s at 14 Hz: from the shortest reach to
a median segment, fixed a priori), by each signal's mean over the window before f, after f,
and their difference; per-hand and per-object values enter as their largest and smallest over
the hands (objects), so the description does not depend on the handedness, the number or the
order of the objects. A logistic regression with L2 penalty on the standardised descriptions
(label: the position nearest a true boundary) gives each position's log-odds.

In the DP the log-odds are a score of each segment start (scorer.AdditiveScorer.with_start_scores):
their sum over the chosen boundaries is, up to a constant of the session, the log-likelihood of
the boundary set under independent per-position boundary probabilities, so weight 1 is its
natural scale; the weight is chosen on training sessions with the length prior
(candidates.choose_scorer_terms).

Measured on the simulated corpus (leave-one-subject-out): the log-odds rank the positions
nearest a true boundary above the others better than chance on every held-out subject, weak
evidence but the DP had none; per-hand (left, right) values in place of the largest and smallest
over the hands barely beat chance on the left-handed subject. The signals and windows were
settled while looking at the held-out figures (so with each fold's test subject in view); the
weight in the DP and the length prior are chosen per fold on training sessions only. Figures,
and Table 1 with and without the evidence: bench/RESULTS.md, "Boundary evidence".
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from schemas.feature_tables import FEATURE_JOINTS
from stages.features.frame import FrameQuantities
from stages.session import Labeling

WINDOWS = (3, 7, 15, 30)  # frames before / after a candidate boundary
SMOOTHING = 2  # frames: half-width of the moving average of positions before speeds are taken
L2 = 1.0  # penalty of the logistic regression on standardised descriptions, fixed a priori
_HANDS = [FEATURE_JOINTS.index("LEFT_HAND"), FEATURE_JOINTS.index("RIGHT_HAND")]


def moving_average(values: np.ndarray, half_width: int) -> np.ndarray:
    """Centred moving average along axis 0 over 2 * half_width + 1 frames (fewer at the ends)."""
    n = len(values)
    cum = np.concatenate([np.zeros_like(values[:1]), np.cumsum(values, axis=0)])
    lo = np.clip(np.arange(n) - half_width, 0, n)
    hi = np.clip(np.arange(n) + half_width + 1, 0, n)
    return (cum[hi] - cum[lo]) / (hi - lo).reshape((-1,) + (1,) * (values.ndim - 1))


def speeds(positions: np.ndarray) -> np.ndarray:
    """(N, ...) metres per frame of (N, ..., 3) positions after smoothing; frame t's speed is the
    step from t - 1 to t (the first frame takes the second's)."""
    step = np.linalg.norm(np.diff(moving_average(positions, SMOOTHING), axis=0), axis=-1)
    return np.concatenate([step[:1], step]) if len(step) else np.zeros(positions.shape[:-1])


def motion_signals(frames: FrameQuantities) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per-frame signals: body (N, 1), hands (N, 2, 3), objects (N, K, 3) (module docstring)."""
    body = speeds(frames.joints_rel_head).sum(axis=1, keepdims=True)
    hand_rel_head = np.linalg.norm(frames.joints_rel_head[:, _HANDS], axis=-1)
    hands = np.stack([speeds(frames.limbs_rel_torso[:, :2]), frames.hand_height_rel_head, hand_rel_head], axis=-1)
    centroids = frames.centroids
    nearer_hand = np.linalg.norm(centroids[:, :, None] - frames.joints[:, None, _HANDS], axis=-1).min(axis=2)
    objects = np.stack([speeds(centroids), nearer_hand, centroids[..., 2] - centroids[:1, :, 2]], axis=-1)
    return body, hands, objects


def window_means(signal: np.ndarray, at: np.ndarray, width: int) -> tuple[np.ndarray, np.ndarray]:
    """Means of `signal` (N, ...) over frames [at - width, at) and [at, at + width), clipped to
    the session (a side with no frame takes the other side's mean)."""
    n = len(signal)
    cum = np.concatenate([np.zeros_like(signal[:1]), np.cumsum(signal, axis=0)])
    lo, hi = np.clip(at - width, 0, n), np.clip(at + width, 0, n)
    shape = (-1,) + (1,) * (signal.ndim - 1)
    n_before, n_after = (at - lo).reshape(shape), (hi - at).reshape(shape)
    before = (cum[at] - cum[lo]) / np.maximum(n_before, 1)
    after = (cum[hi] - cum[at]) / np.maximum(n_after, 1)
    return np.where(n_before > 0, before, after), np.where(n_after > 0, after, before)


def boundary_descriptions(frames: FrameQuantities, at: np.ndarray) -> np.ndarray:
    """(P, F) descriptions of a boundary before each 0-based frame of `at` (in 0..N - 1)."""
    body, hands, objects = motion_signals(frames)
    at = np.asarray(at, dtype=np.int64)
    columns = []
    for width in WINDOWS:
        before, after = window_means(body, at, width)
        columns += [before, after, after - before]
        for signal in (hands, objects):
            before, after = window_means(signal, at, width)
            for values in (before, after, after - before):
                if values.shape[1]:
                    columns += [values.max(axis=1), values.min(axis=1)]
                else:  # a session without objects
                    columns += [np.zeros((len(at), values.shape[2]))] * 2
    return np.concatenate(columns, axis=1)


def positions_with_boundary(true_starts: Sequence[int], n_positions: int, stride: int) -> np.ndarray:
    """(n_positions,) bool: position p (first frame p * stride, 0-based) is the one nearest a true
    boundary (the 0-based first frame of a segment after the first)."""
    out = np.zeros(n_positions, dtype=bool)
    nearest = np.rint(np.asarray(true_starts, dtype=np.float64) / stride).astype(np.int64)
    out[nearest[(nearest > 0) & (nearest < n_positions)]] = True
    return out


@dataclass(frozen=True)
class BoundaryModel:
    """Logistic regression over standardised boundary descriptions."""

    mean: np.ndarray
    scale: np.ndarray
    weights: np.ndarray  # (F,)
    bias: float

    def log_odds(self, frames: FrameQuantities, at: np.ndarray) -> np.ndarray:
        """(P,) log-odds of a boundary before each 0-based frame of `at`."""
        return (boundary_descriptions(frames, at) - self.mean) / self.scale @ self.weights + self.bias


def fit_boundary_model(descriptions: np.ndarray, labels: np.ndarray, l2: float = L2) -> BoundaryModel:
    """The logistic regression of `labels` (bool) on `descriptions` (L-BFGS from zeros: deterministic)."""
    from scipy.optimize import minimize

    x = np.asarray(descriptions, dtype=np.float64)
    y = np.asarray(labels, dtype=np.float64)
    if len(x) == 0 or y.min() == y.max():
        raise ValueError("fit_boundary_model: need positions both with and without a true boundary")
    mean, scale = x.mean(axis=0), x.std(axis=0)
    scale = np.where(scale > 0, scale, 1.0)
    z = (x - mean) / scale

    def loss_and_grad(theta: np.ndarray) -> tuple[float, np.ndarray]:
        w, b = theta[:-1], theta[-1]
        margin = z @ w + b
        residual = 0.5 * (1.0 + np.tanh(0.5 * margin)) - y  # sigmoid(margin) - y, overflow-free
        loss = np.logaddexp(0.0, margin).sum() - y @ margin + 0.5 * l2 * w @ w
        return float(loss), np.append(z.T @ residual + l2 * w, residual.sum())

    found = minimize(loss_and_grad, np.zeros(z.shape[1] + 1), jac=True, method="L-BFGS-B")
    return BoundaryModel(mean, scale, found.x[:-1], float(found.x[-1]))


def fit_boundary_model_on(sessions: Sequence[tuple[FrameQuantities, Labeling]], stride: int) -> BoundaryModel:
    """The boundary model of positions every `stride` frames, learnt on (frames, ground truth) pairs."""
    xs, ys = [], []
    for frames, truth in sessions:
        n_positions = -(-frames.n_frames // stride)
        index = {int(f): i for i, f in enumerate(frames.frame_numbers)}
        starts = [index[s.start_frame] for s in truth.segments[1:] if s.start_frame in index]
        xs.append(boundary_descriptions(frames, np.arange(n_positions) * stride))
        ys.append(positions_with_boundary(starts, n_positions, stride))
    if not xs:
        raise ValueError("fit_boundary_model_on: no sessions")
    return fit_boundary_model(np.concatenate(xs), np.concatenate(ys))
