"""The sensors' errors: the skeleton tracker's jitter and hand jumps, the object tracker's box
jitter, drifts and losses, and the integer confidences.

Calibration (CAD120.md, from the ATCRF paper): the hand joints are within 10 cm of the true hand
in about 83% of frames; the tracked object box overlaps the object's box by at least 10% (IoU,
see `box_iou`) in about 78% of frames. Jitter is slow (first-order autoregressive, as a tracker's
smoothing makes it); jumps and tracker failures are episodes drawn as events, so the cost is per
event, never per frame.

How slow: the calibration figure fixes the error's spread, not how fast it changes. At a
frame-to-frame correlation of 0.85 (a correlation time of about half a second) the jitter alone
made a hand at rest appear to move faster than a reaching hand really does, so that no motion
cue marked where one step ended and the next began (bench/RESULTS.md, "Segmentation
diagnosis"); a tracker's error mostly drifts with the pose, so the skeleton jitter now keeps a
correlation time of a few seconds, with the same spread and the same share of frames within
10 cm.
"""

from __future__ import annotations

import numpy as np

from schemas.vocab import JOINT_INDEX, JOINTS

from .config import SimulationConfig

# Skeleton jitter per joint as a multiple of config.joint_noise_m (the hands use hand_noise_m).
JOINT_NOISE_SCALE = {
    "HEAD": 1.0,
    "NECK": 0.8,
    "TORSO": 0.8,
    "LEFT_SHOULDER": 1.2,
    "RIGHT_SHOULDER": 1.2,
    "LEFT_ELBOW": 1.8,
    "RIGHT_ELBOW": 1.8,
    "LEFT_HIP": 1.2,
    "RIGHT_HIP": 1.2,
    "LEFT_KNEE": 2.0,
    "RIGHT_KNEE": 2.0,
    "LEFT_FOOT": 2.5,
    "RIGHT_FOOT": 2.5,
}
HELD_HAND_NOISE_FACTOR = 1.6  # hand jitter grows while the hand holds an object (occlusion)
HELD_HAND_JUMP_FACTOR = 2.0  # and so do the hand jumps
JITTER_CORRELATION = 0.97  # frame-to-frame correlation of the skeleton jitter (module docstring)
BOX_JITTER_CORRELATION = 0.7
HAND_JOINTS = (JOINT_INDEX["LEFT_HAND"], JOINT_INDEX["RIGHT_HAND"])
ELBOW_JOINTS = (JOINT_INDEX["LEFT_ELBOW"], JOINT_INDEX["RIGHT_ELBOW"])


def ar1_noise(rng: np.random.Generator, shape: tuple[int, ...], rho: float) -> np.ndarray:
    """Unit-variance first-order autoregressive noise along axis 0 (stationary from frame 0)."""
    from scipy.signal import lfilter

    white = rng.standard_normal(shape)
    white[0] /= np.sqrt(1 - rho * rho)
    return lfilter([np.sqrt(1 - rho * rho)], [1.0, -rho], white, axis=0)


def _episodes(rng: np.random.Generator, hazard: np.ndarray, lengths: tuple[int, int]) -> list[tuple[int, int]]:
    """Non-overlapping (start, end) episodes: one may start at frame t with probability hazard[t]."""
    starts = np.flatnonzero(rng.random(len(hazard)) < hazard)
    episodes, free_from = [], 0
    durations = rng.integers(lengths[0], lengths[1] + 1, len(starts))
    for s, d in zip(starts, durations):
        if s >= free_from:
            episodes.append((int(s), int(min(s + d, len(hazard)))))
            free_from = s + d + 1
    return episodes


def skeleton_noise(
    true_joints: np.ndarray, hand_holds: np.ndarray, config: SimulationConfig, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Noisy joints (N, 15, 3) mm, position confidences (N, 15) and orientation confidences (N, 11).

    `hand_holds` (N, 2) says whether each hand holds an object."""
    n = len(true_joints)
    sigma = np.array([1000.0 * config.joint_noise_m * JOINT_NOISE_SCALE.get(name, 1.0) for name in JOINTS])
    sigma = np.broadcast_to(sigma, (n, len(JOINTS))).copy()
    for h, j in enumerate(HAND_JOINTS):
        sigma[:, j] = 1000.0 * config.hand_noise_m * np.where(hand_holds[:, h], HELD_HAND_NOISE_FACTOR, 1.0)
    noisy = true_joints + ar1_noise(rng, true_joints.shape, JITTER_CORRELATION) * sigma[..., None]
    confidence = np.ones((n, len(JOINTS)), dtype=np.int64)
    orientation_confidence = np.ones((n, 11), dtype=np.int64)
    for h, (j, e) in enumerate(zip(HAND_JOINTS, ELBOW_JOINTS)):
        hazard = config.hand_jump_rate_hz / config.rate_hz * np.where(hand_holds[:, h], HELD_HAND_JUMP_FACTOR, 1.0)
        for s, t in _episodes(rng, hazard, config.hand_jump_frames):
            direction = rng.standard_normal(3)
            direction /= np.linalg.norm(direction)
            jump = direction * 1000.0 * rng.uniform(*config.hand_jump_m)
            noisy[s:t, j] += jump
            noisy[s:t, e] += 0.4 * jump
            if rng.random() < 0.7:
                confidence[s:t, j] = 0
                orientation_confidence[s:t, e] = 0
    return noisy, confidence, orientation_confidence


def box_iou(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Intersection over union of boxes (..., 4) x1, y1, x2, y2; 0 for degenerate boxes."""
    ix = np.clip(np.minimum(a[..., 2], b[..., 2]) - np.maximum(a[..., 0], b[..., 0]), 0, None)
    iy = np.clip(np.minimum(a[..., 3], b[..., 3]) - np.maximum(a[..., 1], b[..., 1]), 0, None)
    inter = ix * iy
    area_a = np.clip(a[..., 2] - a[..., 0], 0, None) * np.clip(a[..., 3] - a[..., 1], 0, None)
    area_b = np.clip(b[..., 2] - b[..., 0], 0, None) * np.clip(b[..., 3] - b[..., 1], 0, None)
    union = area_a + area_b - inter
    return np.where(union > 0, inter / np.maximum(union, 1e-9), 0.0)


def track_boxes(
    true_boxes: np.ndarray, moving: np.ndarray, config: SimulationConfig, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Tracked boxes (N, K, 4) integer-valued px, transforms (N, K, 6) and a failure mask (N, K).

    The box follows the true box with a margin and jitter; failure episodes (more frequent while
    the object moves) either lose the object (a degenerate or off-image box) or let the box drift
    off it; afterwards the tracker re-acquires the object."""
    n, k, _ = true_boxes.shape
    size = np.stack([true_boxes[..., 2] - true_boxes[..., 0], true_boxes[..., 3] - true_boxes[..., 1]], -1)
    margin = rng.uniform(0.0, 0.08, (1, k, 1)) * np.concatenate([size, size], -1) * np.array([-1, -1, 1, 1])
    boxes = true_boxes + margin + ar1_noise(rng, (n, k, 4), BOX_JITTER_CORRELATION) * config.box_jitter_px
    failed = np.zeros((n, k), dtype=bool)
    total = config.tracker_loss_rate_hz + config.tracker_drift_rate_hz
    loss_share = config.tracker_loss_rate_hz / total if total > 0 else 0.0
    for obj in range(k):
        hazard = total / config.rate_hz * np.where(moving[:, obj], config.tracker_moving_factor, 1.0)
        for s, t in _episodes(rng, hazard, config.tracker_failure_frames):
            failed[s:t, obj] = True
            if rng.random() < loss_share:
                kind = rng.integers(3)
                if kind == 0:
                    boxes[s:t, obj] = 0.0
                elif kind == 1:  # collapsed onto a corner
                    boxes[s:t, obj, 2:] = boxes[s:t, obj, :2]
                else:  # thrown off the image
                    boxes[s:t, obj] += np.array([700.0, 0.0, 700.0, 0.0]) * rng.choice([-1.0, 1.0])
            else:
                speed = rng.uniform(3.0, 9.0)
                heading = rng.uniform(0, 2 * np.pi)
                steps = np.arange(1, t - s + 1)[:, None] * speed
                shift = np.concatenate([steps * np.cos(heading), steps * np.sin(heading)], -1)
                boxes[s:t, obj] = boxes[s, obj] + np.concatenate([shift, shift], -1)
    inside = ~failed
    boxes = np.where(inside[..., None], np.clip(boxes, [0, 0, 0, 0], [639, 479, 639, 479]), boxes)
    boxes = np.round(boxes)
    transforms = _transforms(boxes, failed, rng)
    return boxes, transforms, failed


def _transforms(boxes: np.ndarray, failed: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """The tracker's 2x3 affine transform against the previous frame: scale, a little shear, shift."""
    n, k, _ = boxes.shape
    w = boxes[..., 2] - boxes[..., 0]
    h = boxes[..., 3] - boxes[..., 1]
    cx = (boxes[..., 0] + boxes[..., 2]) / 2
    cy = (boxes[..., 1] + boxes[..., 3]) / 2
    out = np.zeros((n, k, 6))
    out[..., 0] = out[..., 3] = 1.0
    ok = np.zeros((n, k), dtype=bool)
    ok[1:] = ~failed[1:] & ~failed[:-1] & (w[:-1] > 0) & (h[:-1] > 0)
    prev_w, prev_h = np.maximum(np.roll(w, 1, 0), 1.0), np.maximum(np.roll(h, 1, 0), 1.0)
    out[..., 0] = np.where(ok, w / prev_w, 1.0)
    out[..., 3] = np.where(ok, h / prev_h, 1.0)
    shear = rng.normal(0.0, 0.01, (n, k, 2))
    out[..., 1] = np.where(ok, shear[..., 0], 0.0)
    out[..., 2] = np.where(ok, shear[..., 1], 0.0)
    out[..., 4] = np.where(ok, cx - np.roll(cx, 1, 0), 0.0)
    out[..., 5] = np.where(ok, cy - np.roll(cy, 1, 0), 0.0)
    return np.round(out, 6)
