"""Trajectories (paper section 4.2, Eq. 2) and the future frames they make.

A trajectory is a cubic Bezier curve B(tau) = (1-tau)^3 S + 3(1-tau)^2 tau L1 + 3(1-tau) tau^2 L2
+ tau^3 E from the moved object's (or the free hand's) current position S to a sampled target E.
The control points live in a normalised frame where S = 0 and E = (1, 0, 0): scaled by
r = |E - S|, axes u = (E - S) / r, n = the upward unit vector perpendicular to u in the vertical
plane through u (the horizontal x axis's remainder when u is vertical), w = u x n. So one pair
L1, L2 per sub-activity describes every curve of that sub-activity whatever its length and
direction.

Fit, per sub-activity on the training fold: every ground-truth segment whose moved thing (the
object whose centroid moved farthest between the segment's first and last frame, else the hand
that did, when that net motion is at least MIN_MOTION_M) gives a trajectory, its positions over
the segment at tau = i / (L - 1), normalised; L1, L2 are the least-squares solution over all
points of all trajectories of the sub-activity (linear in L1, L2), and the spread is the root
mean square, per coordinate, of each trajectory's own least-squares control points around them.
A sub-activity with no trajectory takes the fit over every trajectory of the fold, and with none
in the fold the straight line (L1 = (1/3, 0, 0), L2 = (2/3, 0, 0), spread 0). A curve is sampled
by drawing L1, L2 from independent normals around the fitted ones with the fitted spread.

Future frames: the held object follows its curve, the hand holding it (the hand nearer to the
object at the last observed frame) follows with the offset it had there, a moving free hand
follows its curve; every other joint and object stays as last observed, the object's box is
shifted by the image shift of its centroid (projected with the CAD-120 intrinsics,
stages.geometry), and the active-hand decision is the last observed one (the hand that acts
keeps its role through the future).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from schemas.feature_tables import FEATURE_JOINTS
from schemas.vocab import SUB_ACTIVITIES
from stages.anticipation.augmented import frames_at
from stages.anticipation.supports import HANDS
from stages.features.frame import FrameQuantities
from stages.geometry import canonical_to_openni_mm, openni_mm_to_pixel

K2 = len(SUB_ACTIVITIES)
MIN_MOTION_M = 0.05
MIN_FRAMES = 3
STRAIGHT = np.array([[1 / 3, 0.0, 0.0], [2 / 3, 0.0, 0.0]])
RIGHT_HAND, LEFT_HAND = -1, -2  # movers that are hands (the original code's object ids -1, -2)
_NECK, _TORSO = FEATURE_JOINTS.index("NECK"), FEATURE_JOINTS.index("TORSO")


def bernstein(tau: np.ndarray) -> np.ndarray:
    """(T, 4) cubic Bernstein weights at `tau`."""
    tau = np.asarray(tau, dtype=np.float64)[:, None]
    return np.hstack([(1 - tau) ** 3, 3 * (1 - tau) ** 2 * tau, 3 * (1 - tau) * tau**2, tau**3])


def curve_frame(start: np.ndarray, end: np.ndarray) -> tuple[float, np.ndarray]:
    """r = |end - start| and the rotation (3, 3) whose columns are u, n, w (module docstring)."""
    delta = np.asarray(end, dtype=np.float64) - np.asarray(start, dtype=np.float64)
    r = float(np.linalg.norm(delta))
    if r == 0:
        return 0.0, np.eye(3)
    u = delta / r
    for axis in (np.array([0.0, 0.0, 1.0]), np.array([1.0, 0.0, 0.0])):
        n = axis - (axis @ u) * u
        if np.linalg.norm(n) > 1e-6:
            break
    n = n / np.linalg.norm(n)
    return r, np.column_stack([u, n, np.cross(u, n)])


def bezier(start: np.ndarray, end: np.ndarray, controls: np.ndarray, tau: np.ndarray) -> np.ndarray:
    """(T, 3) the curve from `start` to `end` with normalised control points `controls` (2, 3) at `tau`."""
    r, rotation = curve_frame(start, end)
    inner = np.asarray(start) + r * (np.asarray(controls) @ rotation.T)
    return bernstein(tau) @ np.vstack([start, inner, end])


def normalised(path: np.ndarray) -> np.ndarray:
    """(L, 3) `path` in its own normalised frame (its first point 0, its last (1, 0, 0))."""
    r, rotation = curve_frame(path[0], path[-1])
    return (path - path[0]) @ rotation / r


def least_squares_controls(paths: list[np.ndarray]) -> np.ndarray:
    """(2, 3) L1, L2 minimising the squared distance of the normalised curves to `paths`
    (each normalised, its points at tau = i / (L - 1))."""
    design, rhs = [], []
    for p in paths:
        weights = bernstein(np.linspace(0.0, 1.0, len(p)))
        design.append(weights[:, 1:3])
        rhs.append(p - weights[:, 3:] * np.array([1.0, 0.0, 0.0]))
    solution, *_ = np.linalg.lstsq(np.vstack(design), np.vstack(rhs), rcond=None)
    return solution


@dataclass(frozen=True)
class TrajectoryModel:
    """Per sub-activity: normalised control points, their spread and the trajectory count."""

    controls: np.ndarray  # (K2, 2, 3)
    spread: np.ndarray  # (K2, 2, 3)
    counts: np.ndarray  # (K2,) int64

    def sample(
        self, sub_activity: int, start: np.ndarray, end: np.ndarray, n_frames: int, rng: np.random.Generator
    ) -> np.ndarray:
        """(n_frames + 1, 3) a sampled curve of `sub_activity` at tau = i / n_frames: row 0 is
        `start` (the last observed frame), row n_frames is `end`."""
        if n_frames < 1:
            raise ValueError(f"a trajectory needs at least one future frame, got {n_frames}")
        controls = self.controls[sub_activity] + self.spread[sub_activity] * rng.standard_normal((2, 3))
        return bezier(start, end, controls, np.arange(n_frames + 1) / n_frames)


def fit_trajectories(paths: list[tuple[int, np.ndarray]]) -> TrajectoryModel:
    """The trajectory model from (sub-activity index, normalised path) pairs (module docstring)."""
    controls = np.broadcast_to(STRAIGHT, (K2, 2, 3)).copy()
    spread = np.zeros((K2, 2, 3))
    counts = np.zeros(K2, dtype=np.int64)
    if not paths:
        return TrajectoryModel(controls, spread, counts)
    own = [least_squares_controls([p]) for _, p in paths]
    labels = np.array([s for s, _ in paths], dtype=np.int64)
    pooled = least_squares_controls([p for _, p in paths])
    pooled_spread = np.sqrt(np.mean([(c - pooled) ** 2 for c in own], axis=0))
    for s in range(K2):
        chosen = np.flatnonzero(labels == s)
        counts[s] = len(chosen)
        if not len(chosen):
            controls[s], spread[s] = pooled, pooled_spread
            continue
        controls[s] = least_squares_controls([paths[i][1] for i in chosen])
        spread[s] = np.sqrt(np.mean([(own[i] - controls[s]) ** 2 for i in chosen], axis=0))
    return TrajectoryModel(controls, spread, counts)


def moved_thing(frames: FrameQuantities, first: int, last: int) -> int | None:
    """The mover over positions first..last (module docstring): an object index, or RIGHT_HAND /
    LEFT_HAND, or None when nothing moved MIN_MOTION_M or the segment is shorter than MIN_FRAMES."""
    if last - first + 1 < MIN_FRAMES:
        return None
    objects = frames.centroids[first : last + 1]  # (L, K, 3)
    hands = frames.joints[first : last + 1][:, list(HANDS)]  # (L, 2, 3)
    for positions, code in ((objects, lambda i: i), (hands, lambda i: -1 - i)):
        if not positions.shape[1]:
            continue
        motion = np.linalg.norm(positions[-1] - positions[0], axis=-1)
        best = int(np.argmax(motion))
        if motion[best] >= MIN_MOTION_M:
            return code(best)
    return None


def mover_positions(frames: FrameQuantities, mover: int) -> np.ndarray:
    """(N, 3) the positions of `mover` (an object index, or RIGHT_HAND / LEFT_HAND) over the frames."""
    return frames.centroids[:, mover] if mover >= 0 else frames.joints[:, HANDS[-1 - mover]]


def moved_path(frames: FrameQuantities, first: int, last: int) -> np.ndarray | None:
    """(L, 3) the path over positions first..last of the thing that moved (`moved_thing`), or None."""
    mover = moved_thing(frames, first, last)
    return None if mover is None else mover_positions(frames, mover)[first : last + 1]


def holding_hand(frames: FrameQuantities, obj: int, t: int) -> int:
    """FEATURE_JOINTS index of the hand nearer to object `obj` at position `t`."""
    distances = np.linalg.norm(frames.joints[t, list(HANDS)] - frames.centroids[t, obj], axis=1)
    return HANDS[int(np.argmin(distances))]


def future_frames(frames: FrameQuantities, path: np.ndarray, mover: int, start: int = 0) -> FrameQuantities:
    """`frames` from position `start` on, then one future frame per row of `path` (n, 3) (the
    trajectory without its starting point, e.g. `TrajectoryModel.sample(...)[1:]`): object
    `mover` (>= 0) and the hand holding it on the curve, or the hand RIGHT_HAND / LEFT_HAND, the
    rest as last observed (module docstring)."""
    path = np.asarray(path, dtype=np.float64).reshape(-1, 3)
    n, last = len(path), frames.n_frames - 1
    if mover >= frames.n_objects or mover < LEFT_HAND:
        raise ValueError(f"session {frames.session_id}: no mover {mover} among {frames.n_objects} objects and 2 hands")
    out = frames_at(frames, np.arange(start, frames.n_frames + n))
    future = slice(out.n_frames - n, out.n_frames)
    centroids, boxes = out.centroids.copy(), out.boxes.copy()
    joints = out.joints.copy()
    if mover >= 0:
        hand = holding_hand(frames, mover, last)
        hand_path = path + (frames.joints[last, hand] - frames.centroids[last, mover])
        centroids[future, mover] = path
        u0, v0 = openni_mm_to_pixel(canonical_to_openni_mm(frames.centroids[last, mover]))
        u, v = openni_mm_to_pixel(canonical_to_openni_mm(path))
        boxes[future, mover] += np.column_stack([u - u0, v - v0, u - u0, v - v0])
    else:
        hand, hand_path = HANDS[-1 - mover], path
    joints[future, hand] = hand_path
    head = frames.joints[last, _NECK] - frames.joints_rel_head[last, _NECK]
    rel_head = out.joints_rel_head.copy()
    rel_head[future, hand] = hand_path - head
    limbs = out.limbs_rel_torso.copy()
    limbs[future, HANDS.index(hand)] = hand_path - frames.joints[last, _TORSO]
    heights = out.hand_height_rel_head.copy()
    heights[future, HANDS.index(hand)] = hand_path[:, 2] - head[2]
    return replace(
        out,
        centroids=centroids,
        boxes=boxes,
        joints=joints,
        joints_rel_head=rel_head,
        limbs_rel_torso=limbs,
        hand_height_rel_head=heights,
    )
