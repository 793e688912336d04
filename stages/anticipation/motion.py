"""Where things go: the affordance potentials (stages.anticipation.heatmaps) and the trajectory
model (stages.anticipation.trajectories) of a fold, fitted on its training sessions' frames and
ground truth only, saved beside the fold's anticipation model.

Saved as a JSON file and .npy arrays whose bytes depend only on the training sessions and the
parameters; sessions are taken in session-id order, so the order they are given in does not
matter.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from schemas.vocab import AFFORDANCE_INDEX, SUB_ACTIVITY_INDEX
from stages.anticipation.heatmaps import AffordancePotentials, fit_potentials, potential_examples
from stages.anticipation.trajectories import TrajectoryModel, fit_trajectories, moved_path, normalised
from stages.features.frame import frame_quantities
from stages.resample import segments_over
from stages.session import Session

MOTION_FORMAT = "atcrf.motion_model/1"
ARRAYS = {
    "potential_params": ("potentials", "params"),
    "potential_samples": ("potentials", "samples"),
    "trajectory_controls": ("trajectories", "controls"),
    "trajectory_spread": ("trajectories", "spread"),
    "trajectory_counts": ("trajectories", "counts"),
}
MOTION_MODEL_FILES: tuple[str, ...] = ("motion.json", *(f"motion_{name}.npy" for name in ARRAYS))


@dataclass(frozen=True)
class MotionModel:
    potentials: AffordancePotentials
    trajectories: TrajectoryModel
    contact_m: float  # the hand contact distance the surfaces were found with
    training_sessions: tuple[str, ...]

    def save(self, folder: Path) -> None:
        folder.mkdir(parents=True, exist_ok=True)
        meta = {"format": MOTION_FORMAT, "contact_m": self.contact_m, "training_sessions": list(self.training_sessions)}
        (folder / MOTION_MODEL_FILES[0]).write_text(json.dumps(meta, indent=1, sort_keys=True) + "\n")
        for name, (part, field) in ARRAYS.items():
            np.save(folder / f"motion_{name}.npy", getattr(getattr(self, part), field))

    @classmethod
    def load(cls, folder: Path) -> MotionModel:
        path = folder / MOTION_MODEL_FILES[0]
        if not path.is_file():
            raise FileNotFoundError(f"{path}: no motion model here (the fit step writes it)")
        meta = json.loads(path.read_text())
        if meta.get("format") != MOTION_FORMAT:
            raise ValueError(f"{path}: not a motion model of format {MOTION_FORMAT!r}")
        arrays = {name: np.load(folder / f"motion_{name}.npy") for name in ARRAYS}
        return cls(
            potentials=AffordancePotentials(arrays["potential_params"], arrays["potential_samples"]),
            trajectories=TrajectoryModel(
                arrays["trajectory_controls"], arrays["trajectory_spread"], arrays["trajectory_counts"]
            ),
            contact_m=float(meta["contact_m"]),
            training_sessions=tuple(meta["training_sessions"]),
        )


def fit_motion_model(train: list[Session], contact_m: float) -> MotionModel:
    """Potentials and trajectories from the labelled sessions `train` (a fold's training sessions)."""
    labelled = sorted((s for s in train if s.ground_truth is not None), key=lambda s: s.info.session_id)
    if not labelled:
        raise ValueError("fit_motion_model: no labelled training session")
    examples: dict[str, list[np.ndarray]] = {}
    paths: list[tuple[int, np.ndarray]] = []
    for session in labelled:
        assert session.ground_truth is not None
        frames = frame_quantities(session)
        over = segments_over(session.ground_truth.segments, frames.frame_numbers)
        bounds = [(s.start_frame - 1, s.end_frame - 1) for s in over]
        affordances = np.array([[AFFORDANCE_INDEX[a] for a in s.affordances] for s in over], dtype=np.int64).reshape(
            len(over), frames.n_objects
        )
        potential_examples(frames, bounds, affordances, contact_m, examples)
        for s, (first, last) in zip(over, bounds):
            path = moved_path(frames, first, last)
            if path is not None:
                paths.append((SUB_ACTIVITY_INDEX[s.sub_activity], normalised(path)))
    return MotionModel(
        potentials=fit_potentials(examples),
        trajectories=fit_trajectories(paths),
        contact_m=float(contact_m),
        training_sessions=tuple(s.info.session_id for s in labelled),
    )
