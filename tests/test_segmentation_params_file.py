"""The segmentation terms a fold learnt survive their JSON file bit for bit; a file of another
format or missing a field is refused with its path."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from stages.errors import InputError
from stages.segmentation.boundary import BoundaryModel
from stages.segmentation.candidates import SegmentationParams, VoteWeights
from stages.segmentation.params_file import load_params, save_params
from stages.segmentation.scorer import LengthPrior

LEARNT = SegmentationParams(
    n_moves=7,
    temperature=0.1 + 0.2,  # not a short decimal: the file must keep its bits
    prior=LengthPrior(log_mean=np.log(37.0), log_std=0.61, weight=2.5, cost=-1.0 / 3.0),
    boundary=BoundaryModel(
        mean=np.array([0.1, 2.0 / 3.0]), scale=np.array([1.5, np.pi]), weights=np.array([-0.7, 1e-9]), bias=0.25
    ),
    boundary_weight=0.4,
    votes=VoteWeights(dp_best=3.0, heuristic_share=0.125),
    feature_stride=2,
    seed=5,
)


def same(a: SegmentationParams, b: SegmentationParams) -> bool:
    arrays = ("mean", "scale", "weights")
    return (
        all(np.array_equal(getattr(a.boundary, k), getattr(b.boundary, k)) for k in arrays)
        and a.boundary.bias == b.boundary.bias
        and (a.prior, a.votes, a.temperature, a.n_moves, a.seed) == (b.prior, b.votes, b.temperature, b.n_moves, b.seed)
    )


def test_learnt_terms_round_trip_bit_for_bit(tmp_path: Path) -> None:
    save_params(tmp_path / "p.json", LEARNT)
    assert same(load_params(tmp_path / "p.json"), LEARNT)
    save_params(tmp_path / "q.json", SegmentationParams())  # nothing learnt: no prior, no boundary model
    assert load_params(tmp_path / "q.json") == SegmentationParams()


def test_another_format_or_a_missing_field_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "p.json"
    save_params(path, LEARNT)
    doc = json.loads(path.read_text())
    path.write_text(json.dumps({**doc, "format": "other/1"}))
    with pytest.raises(InputError, match=f"{path}.*format 'other/1'"):
        load_params(path)
    del doc["prior"]
    path.write_text(json.dumps(doc))
    with pytest.raises(InputError, match=f"{path}.*segmentation parameters"):
        load_params(path)
