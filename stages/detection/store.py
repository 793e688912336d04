"""The files of the features step (named in schemas.files), written and read back as a SessionFeatures.

A session without ground-truth segments (an unlabelled robot log) gets the same files with no
rows and `"labelled": false` in session.json: it has no features under a ground-truth
segmentation, and is labelled over detected segments instead (the segment step)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from schemas.feature_tables import KINDS
from schemas.files import SEGMENTS_FILE, SESSION_FILE, feature_file
from schemas.vocab import AFFORDANCE_INDEX, SUB_ACTIVITY_INDEX
from stages.crf.graph import Labels
from stages.detection.examples import SessionFeatures
from stages.errors import MissingInputError
from stages.features.segment import FeatureSet
from stages.session import Session


def has_ground_truth(session: Session) -> bool:
    """Whether the session has ground-truth segments to compute features over."""
    return session.ground_truth is not None and len(session.ground_truth.segments) > 0


def segments_table(session: Session):
    """One row per ground-truth segment: frames, sub-activity, and the affordance of each object
    (no rows for an unlabelled session)."""
    import pyarrow as pa

    truth = session.ground_truth
    segs = truth.segments if truth is not None else ()
    return pa.table(
        {
            "session_id": pa.array([session.info.session_id] * len(segs), pa.string()),
            "segment": pa.array(range(len(segs)), pa.int32()),
            "start_frame": pa.array([s.start_frame for s in segs], pa.int64()),
            "end_frame": pa.array([s.end_frame for s in segs], pa.int64()),
            "sub_activity": pa.array([s.sub_activity for s in segs], pa.string()),
            "affordances": pa.array([list(s.affordances) for s in segs], pa.list_(pa.string())),
        }
    )


def session_json(session: Session) -> str:
    info = session.info
    return (
        json.dumps(
            {
                "session_id": info.session_id,
                "subject": info.subject,
                "activity": info.activity,
                "object_ids": list(info.object_ids),
                "object_types": list(info.object_types),
                "simulated": info.simulated,
                "labelled": has_ground_truth(session),
            },
            indent=1,
            sort_keys=True,
        )
        + "\n"
    )


def is_labelled(folder: Path) -> bool:
    """Whether a features step folder holds features under a ground-truth segmentation (folders
    written before the flag existed always did: the step refused unlabelled sessions then)."""
    return bool(json.loads((folder / SESSION_FILE).read_text()).get("labelled", True))


def load_session_features(folder: Path) -> SessionFeatures:
    """The features and ground truth of a labelled session's folder (see `is_labelled`)."""
    import pyarrow.parquet as pq

    meta = json.loads((folder / SESSION_FILE).read_text())
    if not is_labelled(folder):
        raise MissingInputError(
            f"session {meta['session_id']} ({folder}) has no ground-truth segments, "
            "hence no features to train or label on"
        )
    tables = {kind: pq.read_table(folder / feature_file(kind)) for kind in KINDS}
    features = FeatureSet.from_tables(tables, meta["object_ids"], meta["object_types"])
    segs = pq.read_table(folder / SEGMENTS_FILE).sort_by("segment").to_pydict()
    truth = Labels(
        np.array([SUB_ACTIVITY_INDEX[s] for s in segs["sub_activity"]], dtype=np.int64),
        np.array([[AFFORDANCE_INDEX[a] for a in affs] for affs in segs["affordances"]], dtype=np.int64).reshape(
            len(segs["segment"]), len(meta["object_ids"])
        ),
    )
    return SessionFeatures(features, meta["activity"], truth)
