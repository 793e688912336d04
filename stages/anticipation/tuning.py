"""The temperature of ATCRF-discrete's weights q(future) exp(E / T), chosen on the training fold.

T is chosen over a grid by the expected frame accuracy of the weighted futures: at anticipation
points of training sessions (past segmented by their ground truth, labelled by the fold's CRF),
the summed weight of the futures whose sub-activity at a future frame is the true one, averaged
over the scored frames of the horizon. It is a score of the weights themselves (top-3 and micro
P/R see only their order). Each candidate T is scored as the method runs with it: T sets both
the current segment's label probabilities in q (stages.anticipation.proposal.current_labels) and
the weight of the energy, so the grid's far end is q with its current labels near uniform and the
energy nearly ignored. The CRF was fitted
on those same sessions, so its past labels there are better than on a new subject's: the price of
not refitting it per inner fold.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np

from stages.anticipation.hypotheses import horizon_frames
from stages.anticipation.methods import discrete_scores
from stages.anticipation.models import AnticipationModel
from stages.anticipation.observe import observe
from stages.anticipation.online import anticipation_points
from stages.anticipation.truth import frame_truth
from stages.detection.model import DetectionModel
from stages.session import Session

TEMPERATURE_GRID = (0.25, 0.5, 1.0, 2.0, 4.0, 8.0, 16.0, 64.0, 256.0)


@dataclass(frozen=True)
class TemperatureChoice:
    temperature: float
    scores: tuple[float, ...]  # expected frame accuracy per grid value
    grid: tuple[float, ...]
    points: int
    frames: int


def weights_at(log_q: np.ndarray, energy: np.ndarray, temperature: float) -> np.ndarray:
    """Normalised weights exp(log q + E / T) of one point's candidates."""
    log_weight = log_q + energy / temperature
    w = np.exp(log_weight - log_weight.max())
    return w / w.sum()


def choose_temperature(
    sessions: Sequence[Session],
    detection: DetectionModel,
    model: AnticipationModel,
    grid: Sequence[float] = TEMPERATURE_GRID,
    horizon_s: float = 10.0,
    every_s: float = 2.0,
) -> TemperatureChoice:
    """The grid's temperature of best expected frame accuracy over `horizon_s` (module
    docstring) on labelled training `sessions` at the model's rate; ties go to the larger T."""
    if not sessions:
        raise ValueError("choose_temperature: no training sessions")
    n_future = horizon_frames(horizon_s, model.rate_hz)
    totals = np.zeros(len(grid))
    points = frames = 0
    for session in sessions:
        truth_sub, _ = frame_truth(session.ground_truth, session.frames, session.n_objects)
        for t in anticipation_points(session, every_s, model.rate_hz):
            truth = truth_sub[t + 1 : t + 1 + n_future]
            scored = truth >= 0
            if not scored.any():
                continue
            past = observe(session, t, "ground_truth", detection, model.stride, model.contact_m)
            for i, temperature in enumerate(grid):
                at_t = replace(model, temperature=float(temperature))
                chains, log_q, energy = discrete_scores(past, at_t, detection, n_future, current_ends=False)
                subs = np.stack([c.frames(past.labels.affordance[-1], n_future)[0][: len(truth)] for c in chains])
                hits = (subs == truth)[:, scored].sum(axis=1)  # (C,) scored frames each chain gets right
                totals[i] += weights_at(log_q, energy, temperature) @ hits
            points += 1
            frames += int(scored.sum())
    if not frames:
        raise ValueError("choose_temperature: no scored future frame in the training sessions")
    scores = totals / frames
    best = max(range(len(grid)), key=lambda i: (scores[i], grid[i]))
    return TemperatureChoice(float(grid[best]), tuple(float(x) for x in scores), tuple(grid), points, frames)
