"""The temperatures of the weights q(future) exp(E / T), chosen on the training fold: ATCRF-
discrete's (`choose_temperature`) and the particle methods' (`choose_particle_temperature`: their
energies carry the future frames' trajectory and feature terms, so the discrete one need not fit
them).

T is chosen over a grid by the expected frame accuracy of the weighted futures: at anticipation
points of training sessions (past segmented by their ground truth, labelled by the fold's CRF),
the summed weight of the futures whose sub-activity at a future frame is the true one, averaged
over the scored frames of the horizon. It is a score of the weights themselves (top-3 and micro
P/R see only their order). Each candidate T is scored as the method runs with it: T sets both
the current segment's label probabilities in q (stages.anticipation.proposal.current_labels) and
the weight of the energy, so the grid's far end is q with its current labels near uniform and the
energy nearly ignored. The particles are those of 'full' (on a ground-truth past: the sampled
structure, no re-segmentation), drawn with the online loop's seed per (session, point) at every
T (their current labels come from q at that T, so the particles themselves differ with T). The
CRF was fitted on those same sessions, so its past labels there are better than on a new
subject's: the price of not refitting it per inner fold.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace

import numpy as np

from stages.anticipation.hypotheses import horizon_frames
from stages.anticipation.methods import discrete_scores
from stages.anticipation.models import AnticipationModel
from stages.anticipation.motion import MotionModel
from stages.anticipation.observe import ObservedPast, observe
from stages.anticipation.online import anticipation_points, point_seed
from stages.anticipation.particles import DEFAULT_KEEP, DEFAULT_N_PARTICLES, full
from stages.anticipation.proposal import Context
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


# (session, point, its past, T) -> (C,) normalised weights and (C, n_future) sub-activities
Futures = Callable[[Session, int, ObservedPast, float], tuple[np.ndarray, np.ndarray]]


def best_of_grid(
    name: str,
    sessions: Sequence[Session],
    detection: DetectionModel,
    model: AnticipationModel,
    futures: Futures,
    grid: Sequence[float],
    horizon_s: float,
    every_s: float,
) -> TemperatureChoice:
    """The grid's temperature of best expected frame accuracy over `horizon_s` of the weighted
    `futures` (module docstring) on labelled training `sessions`; ties go to the larger T."""
    if not sessions:
        raise ValueError(f"{name}: no training sessions")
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
                weights, subs = futures(session, t, past, float(temperature))
                hits = (subs[:, : len(truth)] == truth)[:, scored].sum(axis=1)  # scored frames each gets right
                totals[i] += weights @ hits
            points += 1
            frames += int(scored.sum())
    if not frames:
        raise ValueError(f"{name}: no scored future frame in the training sessions")
    scores = totals / frames
    best = max(range(len(grid)), key=lambda i: (scores[i], grid[i]))
    return TemperatureChoice(float(grid[best]), tuple(float(x) for x in scores), tuple(grid), points, frames)


def choose_temperature(
    sessions: Sequence[Session],
    detection: DetectionModel,
    model: AnticipationModel,
    grid: Sequence[float] = TEMPERATURE_GRID,
    horizon_s: float = 10.0,
    every_s: float = 2.0,
) -> TemperatureChoice:
    """ATCRF-discrete's temperature (`best_of_grid`) at the model's rate."""
    n_future = horizon_frames(horizon_s, model.rate_hz)

    def futures(session: Session, t: int, past: ObservedPast, temperature: float) -> tuple[np.ndarray, np.ndarray]:
        at_t = replace(model, temperature=temperature)
        chains, log_q, energy = discrete_scores(past, at_t, detection, n_future, current_ends=False)
        subs = np.stack([c.frames(past.labels.affordance[-1], n_future)[0] for c in chains])
        return weights_at(log_q, energy, temperature), subs

    return best_of_grid("choose_temperature", sessions, detection, model, futures, grid, horizon_s, every_s)


def choose_particle_temperature(
    sessions: Sequence[Session],
    detection: DetectionModel,
    model: AnticipationModel,
    motion: MotionModel,
    grid: Sequence[float] = TEMPERATURE_GRID,
    horizon_s: float = 10.0,
    every_s: float = 2.0,
    seed: int = 0,
    n_particles: int = DEFAULT_N_PARTICLES,
    keep: int = DEFAULT_KEEP,
) -> TemperatureChoice:
    """The particle methods' temperature (`best_of_grid`): the kept futures of 'full' with the
    fold's `motion` model, `n_particles` drawn and `keep` kept per point, seeded as the online
    loop seeds 'full' with `seed`."""
    n_future = horizon_frames(horizon_s, model.rate_hz)

    def futures(session: Session, t: int, past: ObservedPast, temperature: float) -> tuple[np.ndarray, np.ndarray]:
        rng = np.random.default_rng(point_seed(seed, session.info.session_id, "full", t))
        ctx = Context(
            replace(model, particle_temperature=temperature), detection, rng, False, motion, n_particles, keep
        )
        kept = full(past, ctx, n_future, keep)
        return np.array([w for w, *_ in kept]), np.stack([sub for _, sub, *_ in kept])

    return best_of_grid("choose_particle_temperature", sessions, detection, model, futures, grid, horizon_s, every_s)
