"""Kinematics: smooth hand paths, and a skeleton with fixed bone lengths that follows the hands.

Hands move along minimum-jerk profiles (the usual model of human point-to-point reaching) on
cubic Bezier curves lifted in the middle. The body follows the hands: the hips shift toward a far
target, the torso turns and leans forward just enough for the arm to reach (solved per frame on a
grid of lean angles), the head turns toward the active hand, and two-bone inverse kinematics
places the elbows. Orientations of the 11 oriented joints come from the bone directions: the
torso frame from spine and shoulder line, the limbs by the shortest rotation of the bone from its
hanging direction, so that a T-pose facing the camera gives identity matrices (OpenNI's
convention). Everything is vectorised over frames.
"""

from __future__ import annotations

import numpy as np

from schemas.vocab import JOINT_INDEX

from .subjects import LEFT, RIGHT, BodyDims

UP = np.array([0.0, 1.0, 0.0])


def minimum_jerk(n: int) -> np.ndarray:
    """(n,) progress 0 -> 1 with the minimum-jerk profile 10s^3 - 15s^4 + 6s^5."""
    s = np.linspace(0.0, 1.0, n) if n > 1 else np.ones(1)
    return s**3 * (10 - 15 * s + 6 * s**2)


def timed_progress(n: int, start: float, end: float) -> np.ndarray:
    """(n,) minimum-jerk progress that moves only between fractions `start` and `end` of n frames."""
    t = np.linspace(0.0, 1.0, n) if n > 1 else np.ones(1)
    s = np.clip((t - start) / max(end - start, 1e-6), 0.0, 1.0)
    return s**3 * (10 - 15 * s + 6 * s**2)


def bezier_path(p0: np.ndarray, p1: np.ndarray, progress: np.ndarray, lift: float) -> np.ndarray:
    """(n, 3) points of a cubic Bezier from p0 to p1 whose inner control points are raised by `lift`."""
    p0, p1 = np.asarray(p0, float), np.asarray(p1, float)
    c1 = p0 + (p1 - p0) / 3 + UP * lift
    c2 = p0 + 2 * (p1 - p0) / 3 + UP * lift
    s = progress[:, None]
    return (1 - s) ** 3 * p0 + 3 * (1 - s) ** 2 * s * c1 + 3 * (1 - s) * s**2 * c2 + s**3 * p1


def moving_average(x: np.ndarray, window: int) -> np.ndarray:
    """Centred moving average along axis 0 with edge padding (same length)."""
    if window <= 1 or len(x) == 0:
        return x
    pad = window // 2
    xp = np.concatenate([np.repeat(x[:1], pad, 0), x, np.repeat(x[-1:], window - 1 - pad, 0)])
    c = np.cumsum(np.concatenate([np.zeros_like(xp[:1]), xp]), axis=0)
    return (c[window:] - c[:-window]) / window


def sliding_max(x: np.ndarray, window: int) -> np.ndarray:
    if window <= 1 or len(x) == 0:
        return x
    pad = window // 2
    xp = np.concatenate([np.repeat(x[:1], pad), x, np.repeat(x[-1:], window - 1 - pad)])
    return np.lib.stride_tricks.sliding_window_view(xp, window).max(axis=-1)


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.maximum(np.linalg.norm(v, axis=-1, keepdims=True), 1e-9)


def _body_axes(yaw: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Person's right and forward directions for a yaw (0: facing the camera, i.e. -z; the
    person's right is then -x; positive yaw turns the person toward +x)."""
    s, c = np.sin(yaw), np.cos(yaw)
    z = np.zeros_like(yaw)
    right = np.stack([-c, z, -s], -1)
    forward = np.stack([s, z, -c], -1)
    return right, forward


def _upper_body(body: BodyDims, hip: np.ndarray, yaw: np.ndarray, lean: np.ndarray):
    """Neck and the two shoulders for hip centres (N, 3), yaw (N,) and forward lean (N,)."""
    right, forward = _body_axes(yaw)
    spine = np.cos(lean)[:, None] * UP + np.sin(lean)[:, None] * forward
    neck = hip + spine * body.neck_above_hip
    base = neck - spine * body.shoulder_below_neck
    shoulders = np.stack([base - right * body.shoulder_half_width, base + right * body.shoulder_half_width], 1)
    return spine, neck, shoulders


POLE_SMOOTHING_FRAMES = 9  # where the bend direction turns fast (arm nearly along the pole), spread the turn


def _perpendicular(v: np.ndarray, dn: np.ndarray) -> np.ndarray:
    return _unit(v - np.sum(v * dn, -1, keepdims=True) * dn)


def _two_bone(root: np.ndarray, target: np.ndarray, a: float, b: float, pole: np.ndarray):
    """Two-bone IK (shoulder-elbow-hand, hip-knee-foot): middle joints and the ends actually
    reached, bending toward `pole` (smoothed over frames); bone lengths a and b are kept exactly."""
    d = target - root
    dist = np.linalg.norm(d, axis=-1)
    reach = np.clip(dist, abs(a - b) + 1.0, 0.999 * (a + b))
    dn = _unit(d)
    end = root + dn * reach[..., None]
    pole = _perpendicular(moving_average(_perpendicular(pole, dn), POLE_SMOOTHING_FRAMES), dn)
    cos_a = (a * a + reach**2 - b * b) / (2 * a * reach)
    sin_a = np.sqrt(np.clip(1 - cos_a**2, 0.0, 1.0))
    middle = root + a * (cos_a[..., None] * dn + sin_a[..., None] * pole)
    return middle, end


def _arm_pole(right: np.ndarray, forward: np.ndarray, arm: np.ndarray) -> np.ndarray:
    """Elbows point down and out, and only out and back while the arm (shoulder to hand
    direction, (N, 2, 3)) itself points down: a bend direction never near the arm's, so it does
    not flip, and natural for reaching, carrying and bringing a hand to the mouth."""
    side = np.stack([-right, right], 1)  # outward for the left and the right arm
    down_weight = 0.8 * np.clip(1.0 + arm[..., 1:2], 0.0, 1.0)
    return side * 0.6 - UP * down_weight - forward[:, None, :] * 0.2


LEAN_GRID = np.radians(np.arange(0.0, 72.0, 2.0))


def pose_skeleton(
    body: BodyDims,
    base: np.ndarray,
    hand_targets: np.ndarray,
    active: np.ndarray,
    sway_mm: float,
    phase: float,
    rest_weight: np.ndarray,
    rest_points: np.ndarray,
) -> dict[str, np.ndarray]:
    """Skeleton (N, 15, 3) in room mm following the hand targets (N, 2, 3).

    `active` (N,) is the hand doing the task (its target steers hip shift, yaw and gaze). A hand
    with rest_weight 1 (N, 2) hangs from its shoulder wherever the torso goes; its target then is
    rest_points (2, 3), the hanging rest of the upright body. Returns joints, the head yaw and
    pitch relative to the torso (N,), and the torso yaw and lean (N,).
    """
    n = len(hand_targets)
    t = np.arange(n)
    act = hand_targets[t, active]
    # Weight shift toward a target far to the side, and a turn toward it.
    dx = act[:, 0] - base[0]
    shift_x = np.sign(dx) * np.clip(0.5 * (np.abs(dx) - 150.0), 0.0, 170.0)
    shift_x = moving_average(shift_x, 9)
    sway = sway_mm * np.sin(2 * np.pi * t / (14.0 * 4.5) + phase)
    hip = np.tile(base, (n, 1)).astype(float)
    hip[:, 0] += shift_x + sway
    rel = act - hip
    yaw = np.clip(0.45 * np.arctan2(rel[:, 0], -rel[:, 2]), -np.radians(35), np.radians(35))
    yaw = moving_average(yaw, 7)
    right, forward = _body_axes(yaw)
    # Smallest forward lean (on a grid) that brings the working hands' targets within 92% of the
    # arm's reach; where none does, the lean that comes closest.
    working = rest_weight < 0.5
    excess = (
        np.stack(
            [
                np.max(
                    np.where(
                        working,
                        np.linalg.norm(hand_targets - _upper_body(body, hip, yaw, np.full(n, lean))[2], axis=-1),
                        0.0,
                    ),
                    axis=1,
                )
                for lean in LEAN_GRID
            ]
        )
        - 0.92 * body.reach
    )  # (leans, N)
    ok = excess <= 0
    need = LEAN_GRID[np.where(ok.any(0), ok.argmax(0), excess.argmin(0))]
    lean = moving_average(sliding_max(need, 5), 9)
    spine, neck, shoulders = _upper_body(body, hip, yaw, lean)
    side = np.stack([-right, right], 1)  # outward for the left and the right arm
    hang = shoulders + side * 40.0 - UP * 0.9 * body.reach + forward[:, None, :] * 60.0
    hand_targets = hand_targets + rest_weight[..., None] * (hang - rest_points)
    arm = _unit(hand_targets - shoulders)
    elbows, hands = _two_bone(shoulders, hand_targets, body.upper_arm, body.forearm, _arm_pole(right, forward, arm))
    torso = hip + spine * body.torso_above_hip
    # Head: pitched down toward the active hand and turned toward it (relative to the torso).
    gaze = act - neck
    head_yaw = np.clip(0.6 * np.arctan2(gaze[:, 0], -gaze[:, 2]) - yaw, -np.radians(45), np.radians(45))
    horiz = np.linalg.norm(gaze[:, [0, 2]], axis=-1)
    head_pitch = np.clip(np.arctan2(-gaze[:, 1], np.maximum(horiz, 50.0)) * 0.6 - lean, -np.radians(25), np.radians(40))
    head_pitch = moving_average(head_pitch, 5)
    head_yaw = moving_average(head_yaw, 5)
    head_dir = np.cos(head_pitch)[:, None] * spine + np.sin(head_pitch)[:, None] * _unit(
        forward - np.sum(forward * spine, -1, keepdims=True) * spine
    )
    head = neck + head_dir * body.head_above_neck
    # Legs: hips turn a third as much as the shoulders; the feet stand under the shifted hips
    # and the knees bend forward to take up the sway and the lean.
    hip_right, hip_forward = _body_axes(yaw / 3)
    hips = np.stack([hip - hip_right * body.hip_half_width, hip + hip_right * body.hip_half_width], 1)
    stance = np.tile(base, (n, 1)).astype(float)
    stance[:, 0] += shift_x
    stance[:, 1] = body.foot_height
    stance[:, 2] -= 40.0
    feet_target = np.stack([stance - hip_right * body.hip_half_width, stance + hip_right * body.hip_half_width], 1)
    knees, feet = _two_bone(hips, feet_target, body.thigh, body.shin, np.repeat(hip_forward[:, None, :], 2, 1))
    joints = np.empty((n, 15, 3))
    ji = JOINT_INDEX
    joints[:, ji["HEAD"]] = head
    joints[:, ji["NECK"]] = neck
    joints[:, ji["TORSO"]] = torso
    joints[:, ji["LEFT_SHOULDER"]] = shoulders[:, LEFT]
    joints[:, ji["RIGHT_SHOULDER"]] = shoulders[:, RIGHT]
    joints[:, ji["LEFT_ELBOW"]] = elbows[:, LEFT]
    joints[:, ji["RIGHT_ELBOW"]] = elbows[:, RIGHT]
    joints[:, ji["LEFT_HAND"]] = hands[:, LEFT]
    joints[:, ji["RIGHT_HAND"]] = hands[:, RIGHT]
    joints[:, ji["LEFT_HIP"]] = hips[:, LEFT]
    joints[:, ji["RIGHT_HIP"]] = hips[:, RIGHT]
    joints[:, ji["LEFT_KNEE"]] = knees[:, LEFT]
    joints[:, ji["RIGHT_KNEE"]] = knees[:, RIGHT]
    joints[:, ji["LEFT_FOOT"]] = feet[:, LEFT]
    joints[:, ji["RIGHT_FOOT"]] = feet[:, RIGHT]
    return {"joints": joints, "head_yaw": head_yaw, "head_pitch": head_pitch, "yaw": yaw, "lean": lean}


def _frame_from_y_and_x(y_dir: np.ndarray, x_ref: np.ndarray) -> np.ndarray:
    """(N, 3, 3) rotations with columns x, y, z: y along y_dir, x as close to x_ref as possible."""
    y = _unit(y_dir)
    x = _unit(x_ref - np.sum(x_ref * y, -1, keepdims=True) * y)
    return np.stack([x, y, np.cross(x, y)], -1)


def shortest_rotation(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(N, 3, 3) rotations taking unit vectors a to unit vectors b (undefined only for b = -a)."""
    a, b = np.broadcast_arrays(_unit(a), _unit(b))
    v = np.cross(a, b)
    c = np.sum(a * b, -1)
    k = np.zeros(a.shape[:-1] + (3, 3))
    k[..., 0, 1], k[..., 0, 2], k[..., 1, 2] = -v[..., 2], v[..., 1], -v[..., 0]
    k[..., 1, 0], k[..., 2, 0], k[..., 2, 1] = v[..., 2], -v[..., 1], v[..., 0]
    factor = 1.0 / np.maximum(1.0 + c, 1e-6)
    return np.eye(3) + k + (k @ k) * factor[..., None, None]


# Bones whose direction orients a limb joint: (joint, from, to, direction of that bone in a T-pose
# facing the camera, in the torso frame).
_LIMB_BONES = (
    ("LEFT_SHOULDER", "LEFT_SHOULDER", "LEFT_ELBOW", (1.0, 0.0, 0.0)),
    ("LEFT_ELBOW", "LEFT_ELBOW", "LEFT_HAND", (1.0, 0.0, 0.0)),
    ("RIGHT_SHOULDER", "RIGHT_SHOULDER", "RIGHT_ELBOW", (-1.0, 0.0, 0.0)),
    ("RIGHT_ELBOW", "RIGHT_ELBOW", "RIGHT_HAND", (-1.0, 0.0, 0.0)),
    ("LEFT_HIP", "LEFT_HIP", "LEFT_KNEE", (0.0, -1.0, 0.0)),
    ("LEFT_KNEE", "LEFT_KNEE", "LEFT_FOOT", (0.0, -1.0, 0.0)),
    ("RIGHT_HIP", "RIGHT_HIP", "RIGHT_KNEE", (0.0, -1.0, 0.0)),
    ("RIGHT_KNEE", "RIGHT_KNEE", "RIGHT_FOOT", (0.0, -1.0, 0.0)),
)


def joint_orientations(joints: np.ndarray, head_yaw: np.ndarray, head_pitch: np.ndarray) -> np.ndarray:
    """(N, 11, 3, 3) orientations of the oriented joints (columns: the joint's axes) from bones.

    Works in whatever frame `joints` is given (room or camera)."""
    ji = JOINT_INDEX
    j = joints
    hip_c = (j[:, ji["LEFT_HIP"]] + j[:, ji["RIGHT_HIP"]]) / 2
    shoulder_line = j[:, ji["LEFT_SHOULDER"]] - j[:, ji["RIGHT_SHOULDER"]]
    torso = _frame_from_y_and_x(j[:, ji["NECK"]] - hip_c, shoulder_line)
    neck = _frame_from_y_and_x(j[:, ji["HEAD"]] - j[:, ji["NECK"]], shoulder_line)
    cy, sy = np.cos(head_yaw), np.sin(head_yaw)
    cp, sp = np.cos(head_pitch), np.sin(head_pitch)
    n = len(j)
    turn = np.zeros((n, 3, 3))
    turn[:, 0, 0], turn[:, 0, 2], turn[:, 1, 1], turn[:, 2, 0], turn[:, 2, 2] = cy, -sy, 1.0, sy, cy
    nod = np.zeros((n, 3, 3))
    nod[:, 0, 0], nod[:, 1, 1], nod[:, 1, 2], nod[:, 2, 1], nod[:, 2, 2] = 1.0, cp, sp, -sp, cp
    out = np.empty((n, 11, 3, 3))
    out[:, ji["TORSO"]] = torso
    out[:, ji["NECK"]] = neck
    out[:, ji["HEAD"]] = neck @ turn @ nod
    down = np.array([0.0, -1.0, 0.0])
    hip_frame = _frame_from_y_and_x(j[:, ji["NECK"]] - hip_c, j[:, ji["LEFT_HIP"]] - j[:, ji["RIGHT_HIP"]])
    for name, a, b, tpose in _LIMB_BONES:
        parent = hip_frame if "HIP" in name or "KNEE" in name else torso
        local = np.einsum("nji,nj->ni", parent, j[:, ji[b]] - j[:, ji[a]])
        swing = shortest_rotation(np.tile(down, (n, 1)), local)
        rest = shortest_rotation(down, np.asarray(tpose))
        out[:, ji[name]] = parent @ swing @ np.swapaxes(rest, -1, -2)
    return out
