"""The batch CDR encoder gives exactly rosbags' bytes for the per-frame session messages."""

from __future__ import annotations

import numpy as np
import pytest
from test_session_mcap import make_session

from schemas import messages as m
from stages.session import Session
from stages.session_mcap import write_session_frames


class RecordingSink:
    def __init__(self) -> None:
        self.records: list[tuple[str, str, int, bytes]] = []

    def write_raw(self, topic: str, typename: str, stamp_ns: int, data: bytes) -> None:
        self.records.append((topic, typename, stamp_ns, data))

    def write_raw_frames(self, topics, stamps_ns, columns) -> None:
        for i, stamp in enumerate(stamps_ns):
            for (topic, typename), column in zip(topics, columns):
                self.write_raw(topic, typename, stamp, column[i])


def rosbags_bytes(session: Session) -> list[tuple[str, str, int, bytes]]:
    """The per-frame messages built as Python objects and serialized by rosbags, one by one."""
    n, out = session.n_frames, []
    for i in range(n):
        stamp = int(session.stamps_ns[i])
        skeleton = m.msg_class(m.SKELETON)(
            header=m.header(stamp),
            frame=int(session.frames[i]),
            tracked=bool(session.tracked[i]),
            positions=session.joint_positions[i].ravel(),
            position_confidence=session.joint_confidence[i],
            orientations=session.joint_orientations[i].ravel(),
            orientation_confidence=session.orientation_confidence[i],
        )
        out.append((m.TOPIC_SKELETON, m.SKELETON, stamp, m.serialize(skeleton, m.SKELETON)))
        if session.n_objects:
            objects = m.msg_class(m.OBJECTS)(
                header=m.header(stamp),
                frame=int(session.frames[i]),
                ids=np.asarray(session.info.object_ids, np.uint32),
                types=list(session.info.object_types),
                boxes=session.object_boxes[i].ravel(),
                transforms=session.object_transforms[i].ravel(),
                centroids=session.object_centroids[i].ravel(),
                extents=session.object_extents[i].ravel(),
                flags=session.object_flags[i],
            )
            out.append((m.TOPIC_OBJECTS, m.OBJECTS, stamp, m.serialize(objects, m.OBJECTS)))
    return out


@pytest.mark.parametrize(
    "k,types", [(0, ()), (2, ("bowl", "box")), (5, ("medcinebox", "cup", "box", "box", "microwave"))]
)
def test_frames_equal_rosbags_serialization(k: int, types: tuple[str, ...]) -> None:
    import dataclasses

    session = make_session(n=12, k=min(k, 2), seed=k)
    rng = np.random.default_rng(k)
    n = session.n_frames
    session.info = dataclasses.replace(session.info, object_ids=tuple(range(1, k + 1)), object_types=types)
    session.object_boxes = rng.normal(size=(n, k, 4)) * 300
    session.object_transforms = rng.normal(size=(n, k, 6))
    session.object_centroids = np.where(rng.random((n, k, 3)) < 0.3, np.nan, rng.normal(size=(n, k, 3)))
    session.object_extents = rng.normal(size=(n, k, 3))
    session.object_flags = rng.integers(0, 16, size=(n, k)).astype(np.uint8)
    session.tracked = rng.random(n) < 0.7
    session.stamps_ns = np.sort(rng.integers(0, 3_000_000_000_000, size=n))
    session.frames = np.arange(1000, 1000 + n)
    sink = RecordingSink()
    write_session_frames(sink, session)
    assert sink.records == rosbags_bytes(session)
