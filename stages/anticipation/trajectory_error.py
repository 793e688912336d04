"""Trajectory error (paper Fig. 13; ../shared/ANTICIPATION.md's protocol) and its Kalman baselines.

Queries (`trajectory_queries`): at each anticipation point t inside a ground-truth segment whose
moved thing (stages.anticipation.trajectories.moved_thing over the whole segment: the evaluation's
choice, so that every method is asked about the same thing) exists, and that has frames left
after t. The progress of the sub-activity is the fraction of the segment's frames up to t, in
tenths (0..9). Per horizon h, the true trajectory is the mover's positions over the frames t + 1
.. min(segment end, t + h frames): the small temporal window.

Error (`trajectory_error_rows`): the modified Hausdorff distance (Dubuisson and Jain: the larger
of the two directed mean closest-point distances) between the anticipated trajectory, taken at
the true trajectory's frames (cut to them, or held at its last point where it is shorter: the
object rests at its target), and the true one. Both then have the true trajectory's length in
points, over which each directed distance is averaged: the normalisation by the true
trajectory's length. In cm.

Any method plugs in by handing one anticipated trajectory ((n, 3) positions of the future frames
t + 1, ...) per query. The baselines:
- 'kalman': a constant-velocity Kalman filter over the mover's positions observed in the current
  segment (positions 0..t only), predicted forward;
- 'kalman_target': the same, with a target drawn from the affordance heatmap
  (stages.anticipation.heatmaps.propose_targets, the fold's MotionModel) as a measurement of the
  position at the segment's predicted end, the path between smoothed (Rauch-Tung-Striebel). The
  affordance is the CRF's label of the moved object at t ('movable' aims at a support surface,
  as 'placeable' does); a hand, or an affordance without a heatmap, has no target and the
  prediction is the plain filter's. The prediction's length is the duration model's median
  remaining time of the CRF's sub-activity given the time spent (at least one frame).
And ATCRF's (`particle_trajectories`): the kept particles of the method 'full' at the point
(stages.anticipation.particles, seeded as the anticipate step seeds 'full'), each giving the
query's mover the trajectory it anticipates for the thing it moves when that is the mover
(`trajectory_mover`), else the mover's position at t held (the particle leaves it where it is):
'full_map' the best particle's, 'full_mean' the weight-averaged one per future frame.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from schemas.vocab import AFFORDANCE_INDEX, AFFORDANCES, SUB_ACTIVITIES
from stages.anticipation.heatmaps import GROUP_OF, TARGET_OF, propose_targets, scene_at
from stages.anticipation.hypotheses import horizon_frames
from stages.anticipation.methods import Proposal
from stages.anticipation.models import AnticipationModel
from stages.anticipation.motion import MotionModel
from stages.anticipation.observe import ObservedPast, observe
from stages.anticipation.online import check_inputs, point_seed
from stages.anticipation.particles import DEFAULT_KEEP, DEFAULT_N_PARTICLES, full
from stages.anticipation.proposal import Context
from stages.anticipation.supports import observed_surfaces
from stages.anticipation.trajectories import LEFT_HAND, moved_thing, mover_positions
from stages.detection.model import DetectionModel
from stages.features.frame import FrameQuantities, frame_quantities
from stages.session import Session

BASELINES = ("kalman", "kalman_target")
PARTICLE_ESTIMATES = ("full_map", "full_mean")
PARTICLE_METHOD = "full"
PROGRESS_TENTHS = 10
POSITION_SD_M = 0.01  # measurement noise of an observed position
ACCELERATION_SD_M = 0.005  # process noise: random acceleration per frame, m / frame^2
TARGET_SD_M = 0.02  # how far the sampled target may be from where the motion ends
TARGET_AFFORDANCE = {"movable": "placeable"}  # a moved object's goal is a support surface


def modified_hausdorff(a: np.ndarray, b: np.ndarray) -> float:
    """The modified Hausdorff distance between point sets a (n, 3) and b (m, 3), in their unit."""
    a, b = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    if not len(a) or not len(b):
        raise ValueError(f"modified Hausdorff distance of {len(a)} and {len(b)} points: both need one")
    d = np.linalg.norm(a[:, None, :] - b[None, :, :], axis=-1)
    return float(max(d.min(axis=1).mean(), d.min(axis=0).mean()))


def aligned(anticipated: np.ndarray, n: int) -> np.ndarray:
    """(n, 3) `anticipated` cut to n points, or held at its last point where it is shorter."""
    anticipated = np.asarray(anticipated, dtype=np.float64).reshape(-1, 3)
    if not len(anticipated):
        raise ValueError("an anticipated trajectory needs at least one future point")
    return anticipated[np.minimum(np.arange(n), len(anticipated) - 1)]


def _constant_velocity() -> tuple[np.ndarray, np.ndarray]:
    """The state transition F (6, 6) of (position, velocity per frame) and the process noise Q."""
    f = np.eye(6)
    f[:3, 3:] = np.eye(3)
    g = np.vstack([0.5 * np.eye(3), np.eye(3)])  # a random acceleration's effect over one frame
    return f, ACCELERATION_SD_M**2 * g @ g.T


def kalman_filter(observed: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The filtered state (6,) and covariance (6, 6) after the observed positions (L, 3): the
    state starts at the first position with the velocity of the first step (zero for one
    position), so a path of constant velocity is followed without error."""
    observed = np.asarray(observed, dtype=np.float64).reshape(-1, 3)
    if not len(observed):
        raise ValueError("the Kalman filter needs at least one observed position")
    f, q = _constant_velocity()
    h = np.hstack([np.eye(3), np.zeros((3, 3))])
    r = POSITION_SD_M**2 * np.eye(3)
    velocity = observed[1] - observed[0] if len(observed) > 1 else np.zeros(3)
    x = np.r_[observed[min(1, len(observed) - 1)], velocity]
    p = np.diag([POSITION_SD_M**2] * 3 + [2 * POSITION_SD_M**2] * 3)
    for z in observed[2:]:
        x, p = f @ x, f @ p @ f.T + q
        gain = p @ h.T @ np.linalg.inv(h @ p @ h.T + r)
        x = x + gain @ (z - h @ x)
        p = (np.eye(6) - gain @ h) @ p
    return x, p


def kalman_path(observed: np.ndarray, n: int, target: np.ndarray | None = None) -> np.ndarray:
    """(n, 3) positions predicted for the n frames after the observed ones; with `target`, the
    target is taken as a measurement of the position at the n-th frame and the predicted states
    smoothed back (Rauch-Tung-Striebel)."""
    if n < 1:
        raise ValueError(f"a predicted path needs at least one frame, got {n}")
    x, p = kalman_filter(observed)
    f, q = _constant_velocity()
    means, covariances = [], []
    for _ in range(n):
        x, p = f @ x, f @ p @ f.T + q
        means.append(x)
        covariances.append(p)
    if target is None:
        return np.array(means)[:, :3]
    h = np.hstack([np.eye(3), np.zeros((3, 3))])
    gain = covariances[-1] @ h.T @ np.linalg.inv(h @ covariances[-1] @ h.T + TARGET_SD_M**2 * np.eye(3))
    smoothed = [means[-1] + gain @ (np.asarray(target, dtype=np.float64) - h @ means[-1])]
    for k in range(n - 2, -1, -1):  # predicted-only states: the filtered covariance is the predicted one
        back = covariances[k] @ f.T @ np.linalg.inv(covariances[k + 1])
        smoothed.append(means[k] + back @ (smoothed[-1] - means[k + 1]))
    return np.array(smoothed[::-1])[:, :3]


@dataclass(frozen=True)
class TrajectoryQuery:
    """One anticipation point inside a moving ground-truth segment (positions 0-based)."""

    session_id: str
    segment: int
    sub_activity: int  # the segment's true sub-activity
    mover: int  # object index, or RIGHT_HAND / LEFT_HAND
    first: int
    last: int
    observed_until: int

    @property
    def progress(self) -> int:
        """Tenths of the segment's frames seen up to the point, 0..PROGRESS_TENTHS - 1."""
        return int(PROGRESS_TENTHS * (self.observed_until - self.first) // (self.last - self.first + 1))


def trajectory_queries(session: Session, frames: FrameQuantities, points: Sequence[int]) -> list[TrajectoryQuery]:
    """The queries of `session` at `points` (module docstring); `frames` of the whole session."""
    truth = session.ground_truth
    if truth is None:
        return []
    bounds = np.searchsorted(session.frames, [(s.start_frame, s.end_frame) for s in truth.segments]).reshape(-1, 2)
    movers = [moved_thing(frames, int(a), int(b)) for a, b in bounds]
    out = []
    for t in points:
        inside = np.flatnonzero((bounds[:, 0] <= t) & (t < bounds[:, 1]))
        for i in inside:
            mover = movers[i]
            if mover is not None:
                sub = SUB_ACTIVITIES.index(truth.segments[i].sub_activity)
                a, b = (int(x) for x in bounds[i])
                out.append(TrajectoryQuery(session.info.session_id, int(i), sub, mover, a, b, int(t)))
    return out


def trajectory_error_rows(
    method: str,
    queries: Sequence[TrajectoryQuery],
    anticipated: Sequence[np.ndarray],
    frames: FrameQuantities,
    horizons_s: Sequence[float],
    rate_hz: float,
) -> dict[str, list]:
    """Columns of schemas.anticipation_tables.TRAJECTORY_ERRORS_SCHEMA but fold and subject: one
    row per query and horizon, `anticipated[i]` the method's trajectory for `queries[i]`
    (module docstring); `frames` of the whole session (the truth)."""
    if len(anticipated) != len(queries):
        raise ValueError(f"{method}: {len(anticipated)} anticipated trajectories for {len(queries)} queries")
    names = ("method", "session_id", "segment", "sub_activity", "mover", "observed_until_frame", "progress")
    cols: dict[str, list] = {n: [] for n in (*names, "horizon_s", "n_frames", "mhd_cm")}
    for query, path in zip(queries, anticipated):
        positions = mover_positions(frames, query.mover)
        for h in horizons_s:
            stop = min(query.last, query.observed_until + horizon_frames(h, rate_hz))
            true = positions[query.observed_until + 1 : stop + 1]
            error = 100.0 * modified_hausdorff(aligned(path, len(true)), true)
            row = (
                method,
                query.session_id,
                query.segment,
                SUB_ACTIVITIES[query.sub_activity],
                query.mover,
                query.observed_until,
                query.progress / PROGRESS_TENTHS,
                float(h),
                len(true),
                error,
            )
            for name, value in zip(cols, row):
                cols[name].append(value)
    return cols


def predicted_length(past: ObservedPast, model: AnticipationModel) -> int:
    """Frames left in the current segment: the duration model's median given the time spent."""
    return max(1, Proposal(past, model, 2).remaining(int(past.labels.sub_activity[-1]), past.elapsed))


def affordance_target(
    past: ObservedPast, mover: int, motion: MotionModel, rng: np.random.Generator
) -> np.ndarray | None:
    """A target for the moved object drawn from its heatmap (module docstring), or None."""
    if mover < 0:
        return None
    labels = past.labels.affordance[-1]
    name = AFFORDANCES[labels[mover]]
    name = TARGET_AFFORDANCE.get(name, name)
    if name not in GROUP_OF:
        return None
    t = past.observed_until
    target = None
    if name in TARGET_OF:
        others = [j for j, a in enumerate(labels) if a == AFFORDANCE_INDEX[TARGET_OF[name]] and j != mover]
        target = others[0] if others else None
    scene = scene_at(past.frames, t, observed_surfaces(past.frames, t, motion.contact_m), target)
    targets, _, _ = propose_targets(motion.potentials, name, scene, past.frames.centroids[t, mover], 1, rng)
    return targets[0]


def baseline_trajectories(
    session: Session,
    queries: Sequence[TrajectoryQuery],
    detection: DetectionModel,
    model: AnticipationModel,
    motion: MotionModel,
    seed: int = 0,
) -> dict[str, list[np.ndarray]]:
    """Per baseline, the anticipated trajectory of every query, from positions 0..t of the
    session only (the past observed as stages.anticipation.observe does)."""
    check_inputs(session, detection, model, [], "ground_truth", model.rate_hz)
    out: dict[str, list[np.ndarray]] = {b: [] for b in BASELINES}
    for query in queries:
        t = query.observed_until
        past = observe(session, t, "ground_truth", detection, model.stride, model.contact_m)
        observed = mover_positions(past.frames, query.mover)[int(past.starts[-1]) : t + 1]
        n = predicted_length(past, model)
        rng = np.random.default_rng(point_seed(seed, query.session_id, f"kalman_target:{query.mover}", t))
        out["kalman"].append(kalman_path(observed, n))
        out["kalman_target"].append(kalman_path(observed, n, affordance_target(past, query.mover, motion, rng)))
    return out


def trajectory_mover(frames: FrameQuantities, t: int, trajectory: np.ndarray) -> int:
    """What an anticipated trajectory moves: the thing (object index, or RIGHT_HAND / LEFT_HAND)
    whose position at `t` is nearest to the trajectory's first point. A particle's trajectory
    starts where its mover was at the observed frame (at it while the current segment runs on,
    one Bezier step from it otherwise); the particles do not hand their mover over."""
    things = [*range(frames.n_objects), *range(-1, LEFT_HAND - 1, -1)]
    positions = np.array([mover_positions(frames, m)[t] for m in things])
    distance = np.linalg.norm(positions - np.asarray(trajectory)[0], axis=1)
    return things[int(np.nanargmin(distance))]


def mover_trajectory(frames: FrameQuantities, t: int, mover: int, trajectory: np.ndarray | None, n: int) -> np.ndarray:
    """(n, 3): `trajectory` if it moves `mover`, else the mover's position at t held."""
    if trajectory is not None and trajectory_mover(frames, t, trajectory) == mover:
        return aligned(trajectory, n)
    return np.repeat(mover_positions(frames, mover)[t][None], n, axis=0)


def particle_trajectories(
    session: Session,
    queries: Sequence[TrajectoryQuery],
    detection: DetectionModel,
    model: AnticipationModel,
    motion: MotionModel,
    n_future: int,
    seed: int = 0,
    n_particles: int = DEFAULT_N_PARTICLES,
    keep: int = DEFAULT_KEEP,
) -> dict[str, list[np.ndarray]]:
    """Per PARTICLE_ESTIMATES, the (n_future, 3) trajectory of every query's mover from the kept
    particles of 'full' (module docstring), from positions 0..t of the session only."""
    check_inputs(session, detection, model, [PARTICLE_METHOD], "ground_truth", model.rate_hz)
    out: dict[str, list[np.ndarray]] = {e: [] for e in PARTICLE_ESTIMATES}
    pasts: dict[int, tuple[ObservedPast, list]] = {}
    for query in queries:
        t = query.observed_until
        if t not in pasts:
            past = observe(session, t, "ground_truth", detection, model.stride, model.contact_m)
            rng = np.random.default_rng(point_seed(seed, query.session_id, PARTICLE_METHOD, t))
            ctx = Context(model, detection, rng, False, motion, n_particles, keep)
            pasts[t] = (past, full(past, ctx, n_future, keep))
        past, futures = pasts[t]
        paths = np.array([mover_trajectory(past.frames, t, query.mover, f[3], n_future) for f in futures])
        weights = np.array([f[0] for f in futures])
        out["full_map"].append(paths[0])
        out["full_mean"].append(np.einsum("f,fnd->nd", weights / weights.sum(), paths))
    return out


def session_trajectory_errors(
    session: Session,
    points: Sequence[int],
    detection: DetectionModel,
    model: AnticipationModel,
    motion: MotionModel,
    horizons_s: Sequence[float] = (1.0, 3.0, 10.0),
    seed: int = 0,
    n_particles: int = DEFAULT_N_PARTICLES,
    keep: int = DEFAULT_KEEP,
) -> dict[str, list]:
    """The trajectory-error rows of one labelled session at `points`: the baselines' and those of
    the particles of 'full' (`particle_trajectories`)."""
    frames = frame_quantities(session)
    queries = trajectory_queries(session, frames, points)
    found = baseline_trajectories(session, queries, detection, model, motion, seed)
    n_future = horizon_frames(max(horizons_s), model.rate_hz)
    found |= particle_trajectories(session, queries, detection, model, motion, n_future, seed, n_particles, keep)
    parts = [
        trajectory_error_rows(m, queries, found[m], frames, horizons_s, model.rate_hz)
        for m in (*PARTICLE_ESTIMATES, *BASELINES)
    ]
    return {name: [v for part in parts for v in part[name]] for name in parts[0]}
