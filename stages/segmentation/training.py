"""What the segmentation learns from a fold's training sessions before it segments the test ones:
the DP's boundary evidence and length prior, the moves' temperature and the vote's weights
(stages.segmentation.candidates.choose_scorer_terms and choose_vote_weights), and the frame stride
the fold's model was trained with.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from schemas.files import feature_file
from stages.detection.model import DetectionModel
from stages.detection.store import has_ground_truth
from stages.errors import MissingInputError
from stages.features.frame import FrameQuantities, frame_quantities
from stages.resample import resample_session
from stages.segmentation.candidates import SegmentationParams, choose_scorer_terms, choose_vote_weights
from stages.session import Labeling
from stages.session_mcap import read_session_mcap
from stages.subsets import evenly_spaced


def labelled_sessions(mcaps: Sequence[Path], rate_hz: float) -> list[tuple[FrameQuantities, Labeling]]:
    """(frames, ground truth) of the session MCAPs that have ground truth, at `rate_hz`."""
    out = []
    for path in mcaps:
        session = resample_session(read_session_mcap(path), rate_hz)
        truth = session.ground_truth
        if truth is not None and has_ground_truth(session):
            out.append((frame_quantities(session), truth))
    return out


def fitted_segmentation_params(
    model: DetectionModel,
    train_mcaps: Sequence[Path],
    params: SegmentationParams,
    prior_sessions: int,
    boundary_sessions: int,
    rate_hz: float,
) -> tuple[SegmentationParams, int, int]:
    """`params` with the DP's boundary evidence and length prior, then the moves' temperature and
    the vote's weights, learnt on the fold's training sessions: all are chosen on
    `prior_sessions` of them, the boundary model fitted on up to `boundary_sessions` of the others
    (both evenly spaced in the given order), with how many of each had ground truth.
    Unchanged when prior_sessions is 0."""
    chosen = evenly_spaced(train_mcaps, prior_sessions) if prior_sessions > 0 else []
    train = labelled_sessions(chosen, rate_hz)
    if not train:
        return params, 0, 0
    others = (
        evenly_spaced([path for path in train_mcaps if path not in chosen], boundary_sessions)
        if boundary_sessions > 0
        else []
    )
    boundary_train = labelled_sessions(others, rate_hz)
    params = choose_scorer_terms(train, boundary_train, model, params)
    return choose_vote_weights(train, model, params), len(train), len(boundary_train)


def training_feature_stride(train_features: Mapping[str, Path]) -> int:
    """The frame stride of the features the fold's model was trained on (the table metadata of the
    first session's features folder), so that candidates are described exactly as the training
    segments were."""
    import pyarrow.parquet as pq

    if not train_features:
        raise MissingInputError("the fold has no training sessions with features to segment with")
    first = sorted(train_features.items())[0][1]
    return int(pq.read_schema(first / feature_file("skeleton")).metadata[b"atcrf.stride"])


def scorer_facts(params: SegmentationParams) -> dict[str, Any]:
    """What was learnt, for the step's manifest (nothing when no prior was fitted)."""
    if params.prior is None:
        return {}
    return {
        "boundary_weight": params.boundary_weight,
        "temperature": params.temperature,
        "dp_best_votes": params.votes.dp_best,
        "heuristic_share": params.votes.heuristic_share,
        **{f"prior_{name}": round(value, 6) for name, value in vars(params.prior).items()},
    }
