"""ATCRF-discrete's temperature, chosen on training sessions by the expected frame accuracy."""

import numpy as np
import pytest

from stages.anticipation.hypotheses import horizon_frames
from stages.anticipation.methods import anticipate
from stages.anticipation.observe import observe
from stages.anticipation.online import anticipation_points
from stages.anticipation.truth import frame_truth
from stages.anticipation.tuning import choose_temperature
from tests.anticipation_data import TRAIN, fold_models, simulated_session


def markov_expected_accuracy(sessions, detection, model, horizon_s, every_s) -> float:
    """The markov method's weighted futures scored frame by frame, computed independently."""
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
            (hypotheses,) = anticipate("markov", past, model, detection, [n], np.random.default_rng(0), 10**6)
            for h in hypotheses:
                right += h.weight * float((h.sub_activity[: len(truth)] == truth)[scored].sum())
            frames += float(scored.sum())
    return right / frames


def test_the_far_end_of_the_grid_is_the_markov_proposal_and_the_choice_its_best_score():
    detection, model = fold_models()
    sessions = [simulated_session(s, a) for s, a in TRAIN[:2]]
    choice = choose_temperature(sessions, detection, model, grid=(0.5, 2.0, 1e12), horizon_s=3.0, every_s=3.0)
    assert choice.scores[-1] == pytest.approx(markov_expected_accuracy(sessions, detection, model, 3.0, 3.0), abs=1e-9)
    assert choice.temperature == choice.grid[int(np.argmax(choice.scores))]
    assert choice.points > 0 and choice.frames > 0
    assert len(set(np.round(choice.scores, 12))) > 1  # the energy moves the weights


def test_no_training_session_is_refused():
    detection, model = fold_models()
    with pytest.raises(ValueError, match="no training sessions"):
        choose_temperature([], detection, model)
