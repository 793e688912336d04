"""ATCRF-discrete's temperature, chosen on training sessions by the expected frame accuracy."""

from dataclasses import replace

import numpy as np
import pytest

from stages.anticipation.hypotheses import horizon_frames
from stages.anticipation.methods import anticipate
from stages.anticipation.observe import observe
from stages.anticipation.online import anticipation_points, point_seed
from stages.anticipation.truth import frame_truth
from stages.anticipation.tuning import choose_particle_temperature, choose_temperature
from tests.anticipation_data import TRAIN, fold_models, fold_motion, simulated_session


def expected_accuracy(method, sessions, detection, model, horizon_s, every_s, motion=None) -> float:
    """The weighted futures of `method` as the online loop runs it (seeded per session and point),
    scored frame by frame."""
    n = horizon_frames(horizon_s, model.rate_hz)
    right = frames = 0.0
    for session in sessions:
        truth_sub, _ = frame_truth(session.ground_truth, session.frames, session.n_objects)
        for t in anticipation_points(session, every_s, model.rate_hz):
            truth = truth_sub[t + 1 : t + 1 + n]
            scored = truth >= 0
            if not scored.any():
                continue
            past = observe(session, t, "ground_truth", detection, model.stride, model.contact_m)
            rng = np.random.default_rng(point_seed(0, session.info.session_id, method, t))
            (hypotheses,) = anticipate(method, past, model, detection, [n], rng, 10**6, motion=motion)
            for h in hypotheses:
                right += h.weight * float((h.sub_activity[: len(truth)] == truth)[scored].sum())
            frames += float(scored.sum())
    return right / frames


def test_each_temperature_is_scored_as_atcrf_discrete_runs_with_it_and_the_choice_is_the_best():
    detection, model = fold_models()
    sessions = [simulated_session(s, a) for s, a in TRAIN[:2]]
    grid = (0.5, 2.0, 1e12)
    assert model.temperature not in grid  # each candidate's current labels differ from the model's
    choice = choose_temperature(sessions, detection, model, grid=grid, horizon_s=3.0, every_s=3.0)
    at_test_time = [
        expected_accuracy("atcrf_discrete", sessions, detection, replace(model, temperature=t), 3.0, 3.0) for t in grid
    ]
    assert choice.scores == pytest.approx(at_test_time, abs=1e-9)
    # the far end: the energy nearly ignored, the current segment's labels near uniform in q
    far = replace(model, temperature=grid[-1])
    assert choice.scores[-1] == pytest.approx(expected_accuracy("markov", sessions, detection, far, 3.0, 3.0), abs=1e-9)
    assert choice.temperature == choice.grid[int(np.argmax(choice.scores))]
    assert choice.points > 0 and choice.frames > 0
    assert len(set(np.round(choice.scores, 12))) > 1  # the energy moves the weights


def test_no_training_session_is_refused():
    detection, model = fold_models()
    with pytest.raises(ValueError, match="no training sessions"):
        choose_temperature([], detection, model)


def test_the_particle_temperature_scores_full_as_it_runs_and_only_it_moves_the_particles():
    detection, model = fold_models()
    motion = fold_motion()
    sessions = [simulated_session(*TRAIN[0])]
    grid = (0.5, 1e12)
    choice = choose_particle_temperature(sessions, detection, model, motion, grid=grid, horizon_s=3.0, every_s=4.0)
    at_test_time = [
        expected_accuracy("full", sessions, detection, replace(model, particle_temperature=t), 3.0, 4.0, motion)
        for t in grid
    ]
    assert choice.scores == pytest.approx(at_test_time, abs=1e-9)
    assert choice.scores[0] != pytest.approx(choice.scores[1], abs=1e-6)
    assert choice.temperature == grid[int(np.argmax(choice.scores))]
    # the particles' weights follow their own temperature, not ATCRF-discrete's
    assert expected_accuracy(
        "full", sessions, detection, replace(model, temperature=7.0), 3.0, 4.0, motion
    ) == pytest.approx(expected_accuracy("full", sessions, detection, model, 3.0, 4.0, motion), abs=1e-12)
