"""Fig. 10 as PNG: an affordance heatmap and the trajectories sampled to its targets, over a frame.

At the first ground-truth 'moving' or 'placing' segment of a session in which an object is carried
(the moved thing of stages.anticipation.trajectories), seen from its first frame with what was observed up to then
(the support surfaces, the scene): the placeable heatmap of that object over the candidate
points (stages.anticipation.heatmaps), targets drawn from it and a Bezier trajectory of the
segment's sub-activity to each (the fold's motion model), beside the path the object was seen to take, from above.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from reports.confusion import DPI, PNG_METADATA, titled
from schemas.vocab import SUB_ACTIVITY_INDEX
from stages.anticipation.heatmaps import propose_targets, scene_at
from stages.anticipation.motion import MotionModel
from stages.anticipation.observe import truncate_session
from stages.anticipation.supports import observed_surfaces
from stages.anticipation.trajectories import moved_thing
from stages.features.frame import frame_quantities
from stages.session import Session

AFFORDANCE = "placeable"
CARRYING = ("moving", "placing")  # the sub-activities that carry an object to where it is placed
N_TARGETS = 8
SEED = 0


@dataclass(frozen=True)
class HeatmapExample:
    session_id: str
    frame: int  # the source frame number of the observed frame
    sub_activity: str
    points: np.ndarray  # (P, 3) candidate points
    weights: np.ndarray  # (P,) the heatmap, summing to 1
    targets: np.ndarray  # (N, 3) sampled targets
    curves: list[np.ndarray]  # (n + 1, 3) each, from the object to a target
    true_path: np.ndarray  # (m, 3) the path the object was seen to take over the segment


def heatmap_example(session: Session, motion: MotionModel) -> HeatmapExample | None:
    """The figure's data for the first segment of `session` that carries an object, or None."""
    if session.ground_truth is None:
        return None
    frames = frame_quantities(session)
    for segment in session.ground_truth.segments:
        first, last = np.searchsorted(session.frames, [segment.start_frame, segment.end_frame])
        if last <= first or segment.sub_activity not in CARRYING:
            continue
        mover = moved_thing(frames, int(first), int(last))
        if mover is None or mover < 0 or not np.isfinite(frames.centroids[first : last + 1, mover]).all():
            continue
        seen = frame_quantities(truncate_session(session, int(first) + 1))  # the past only
        scene = scene_at(seen, int(first), observed_surfaces(seen, int(first), motion.contact_m))
        start = seen.centroids[int(first), mover]
        rng = np.random.default_rng(SEED)
        targets, points, weights = propose_targets(motion.potentials, AFFORDANCE, scene, start, N_TARGETS, rng)
        sub = SUB_ACTIVITY_INDEX[segment.sub_activity]
        curves = [motion.trajectories.sample(sub, start, target, int(last - first), rng) for target in targets]
        return HeatmapExample(
            session.info.session_id,
            int(session.frames[first]),
            segment.sub_activity,
            points,
            weights,
            targets,
            curves,
            frames.centroids[int(first) : int(last) + 1, mover],
        )
    return None


def write_heatmap_figure(example: HeatmapExample, out_dir: Path, note: str = "") -> Path:
    """Fig. 10 from above (x forward, y left): candidate points coloured by the heatmap, the
    sampled targets and trajectories, the observed path dashed."""
    from matplotlib.figure import Figure

    title = titled(
        f"Fig. 10: {AFFORDANCE} heatmap and sampled trajectories\nsession {example.session_id}, frame "
        f"{example.frame} ({example.sub_activity})",
        note,
    )
    fig = Figure(figsize=(7.0, 6.0), dpi=DPI)
    ax = fig.add_subplot()
    order = np.argsort(example.weights)  # the heaviest drawn last, on top
    dots = ax.scatter(example.points[order, 0], example.points[order, 1], c=example.weights[order], s=4, cmap="inferno")
    fig.colorbar(dots, ax=ax, label="heatmap weight")
    for curve in example.curves:
        ax.plot(curve[:, 0], curve[:, 1], color="tab:cyan", linewidth=1.2, alpha=0.8)
    ax.plot(example.targets[:, 0], example.targets[:, 1], "x", color="tab:cyan", label="sampled targets")
    ax.plot(
        example.true_path[:, 0], example.true_path[:, 1], "--", color="tab:green", linewidth=2, label="observed path"
    )
    ax.set_xlabel("x, forward (m)")
    ax.set_ylabel("y, left (m)")
    ax.set_aspect("equal")
    ax.legend(frameon=False, fontsize=8)
    ax.set_title(title, fontsize=9)
    fig.tight_layout()
    path = out_dir / "affordance_heatmap.png"
    fig.savefig(path, format="png", metadata={**PNG_METADATA, "Title": title})
    return path
