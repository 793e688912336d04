"""The segmentation terms a fold learnt (SegmentationParams), as a JSON file.

The segment step learns them on the fold's training sessions and writes them beside its
predictions, so that the anticipate step's online segmentation of the past ('full') uses the
same length prior, boundary evidence, moves' temperature and vote weights. Floats are written
with Python's shortest round-tripping repr and arrays as lists, so loading gives the same bits.
"""

from __future__ import annotations

import json
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np

from stages.errors import InputError
from stages.fileio import atomic_output
from stages.segmentation.boundary import BoundaryModel
from stages.segmentation.candidates import SegmentationParams, VoteWeights
from stages.segmentation.scorer import LengthPrior

FORMAT = "atcrf.segmentation_params/1"


def params_document(params: SegmentationParams) -> dict[str, Any]:
    """The JSON document of `params` (arrays as lists)."""
    doc = asdict(params)
    if params.boundary is not None:
        doc["boundary"] = {k: v.tolist() if isinstance(v, np.ndarray) else v for k, v in doc["boundary"].items()}
    return {"format": FORMAT, **doc}


def params_from_document(doc: dict[str, Any], where: Path | str) -> SegmentationParams:
    """SegmentationParams of a document written by params_document; InputError naming `where`
    when it is of another format or misses a field."""
    if doc.get("format") != FORMAT:
        raise InputError(where, "format", f"format {doc.get('format')!r}", FORMAT)
    try:
        fields = {k: v for k, v in doc.items() if k != "format"}
        prior = fields.pop("prior")
        boundary = fields.pop("boundary")
        votes = VoteWeights(**fields.pop("votes"))
        return SegmentationParams(
            **fields,
            votes=votes,
            prior=None if prior is None else LengthPrior(**prior),
            boundary=None
            if boundary is None
            else BoundaryModel(
                mean=np.asarray(boundary["mean"], dtype=np.float64),
                scale=np.asarray(boundary["scale"], dtype=np.float64),
                weights=np.asarray(boundary["weights"], dtype=np.float64),
                bias=float(boundary["bias"]),
            ),
        )
    except (KeyError, TypeError) as exc:
        raise InputError(where, None, f"segmentation parameters: {exc}", "the fields of SegmentationParams") from None


def save_params(path: Path, params: SegmentationParams) -> None:
    with atomic_output(Path(path)) as tmp:
        tmp.write_text(json.dumps(params_document(params), indent=1, sort_keys=True) + "\n")


def load_params(path: Path) -> SegmentationParams:
    try:
        doc = json.loads(Path(path).read_text())
    except (OSError, ValueError) as exc:
        raise InputError(path, None, f"unreadable segmentation parameters: {exc}", "a JSON document") from None
    return params_from_document(doc, path)
