"""Response decisions in the annotated MCAP (/decisions beside /instructions) and in replay, and
an annotated MCAP without decisions as it was before they existed."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import pyarrow as pa
import pytest
from mcap.reader import make_reader

from schemas.response_tables import DECISIONS_SCHEMA
from stages.export.annotate import read_decisions, write_annotated_mcap
from stages.export.rerun_replay import write_rrd
from stages.ingest.robot_bag_writer import Instruction, write_robot_bag
from stages.ingest.rosbag import read_rosbag
from stages.resample import resample_session
from stages.session_mcap import read_session_mcap
from tests.rosbag_data import START_NS, recording
from tests.test_export_rerun import chunks, column

GIVEN = (Instruction(START_NS + 2_000_000_000, "pour", 1), Instruction(START_NS + 5_000_000_000, "door", 2))


def decisions_table(session_id: str) -> pa.Table:
    rows = []
    for instruction, decided in zip(GIVEN, (("wait", "pour"), ("open", "keep_closed"))):
        for policy, decision in zip(("atcrf_discrete", "markov"), decided):
            rows.append(
                {
                    "session_id": session_id,
                    "subject": "robot",
                    "fold": "fold-robot",
                    "instruction_stamp_ns": instruction.stamp_ns,
                    "kind": instruction.kind,
                    "policy": policy,
                    "decision": decision,
                    "object_id": instruction.object_id,
                    "observed_until_frame": (instruction.stamp_ns - START_NS) * 14 // 10**9,
                    "window_s": 3.0,
                    "anticipations": [f"0.5 {policy} hypothesis"],
                    "truth": policy == "atcrf_discrete",
                    "first_use_frame": 40 if policy == "atcrf_discrete" else -1,
                    "lead_s": float("nan"),
                    "correct": policy == "atcrf_discrete",
                }
            )
    rows.append(rows[0] | {"session_id": "another"})  # another session's row: left out
    return pa.Table.from_pylist(rows, schema=DECISIONS_SCHEMA)


@pytest.fixture(scope="module")
def annotated(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("annotated")
    write_robot_bag(tmp / "log.bag", replace(recording(), instructions=GIVEN))
    session = resample_session(read_rosbag(tmp / "log.bag")[0], 14.0)
    counts = write_annotated_mcap(tmp / "a.mcap", session, [], None, decisions_table(session.info.session_id))
    return session, counts, tmp / "a.mcap"


def test_decisions_at_their_instructions_stamps_after_the_frame_before(annotated) -> None:
    session, counts, path = annotated
    assert counts["/decisions"] == 4 and counts["/instructions"] == 2
    got = [(m.policy, m.kind, m.decision, m.correct, m.observed_until_position) for m in read_decisions(path)]
    assert got == [
        ("atcrf_discrete", "pour", "wait", True, 28),
        ("markov", "pour", "pour", False, 28),
        ("atcrf_discrete", "door", "open", True, 70),
        ("markov", "door", "keep_closed", False, 70),
    ]
    with open(path, "rb") as stream:
        order = [(c.topic, msg.log_time) for _, c, msg in make_reader(stream).iter_messages(log_time_order=False)]
    assert [t for _, t in order] == sorted(t for _, t in order)  # in time order in the file
    assert [t for topic, t in order if topic == "/decisions"] == [i.stamp_ns for i in GIVEN for _ in range(2)]
    assert read_session_mcap(path).instructions == GIVEN


def test_a_session_without_decisions_gets_the_file_it_got_before(tmp_path: Path) -> None:
    write_robot_bag(tmp_path / "log.bag", recording())
    session = resample_session(read_rosbag(tmp_path / "log.bag")[0], 14.0)
    write_annotated_mcap(tmp_path / "before.mcap", session, [])
    write_annotated_mcap(tmp_path / "with.mcap", session, [], None, decisions_table("another"))
    assert (tmp_path / "before.mcap").read_bytes() == (tmp_path / "with.mcap").read_bytes()
    assert read_decisions(tmp_path / "with.mcap") == []


def test_replay_shows_each_decision_at_its_stamp(annotated, tmp_path: Path) -> None:
    session, _, path = annotated
    write_rrd(tmp_path / "r.rrd", read_session_mcap(path), [], decisions=read_decisions(path))
    batches = chunks(tmp_path / "r.rrd", "/labels/decisions/atcrf_discrete")
    states = [b for b in batches if "StateChange:state" in b.schema.names]
    logs = [b for b in batches if "TextLog:text" in b.schema.names]
    assert column(states, "StateChange:state") == [["wait"], ["open"]]
    frames = [int(session.frames[p]) for p in (28, 70)]
    assert column(states, "frame") == column(logs, "frame") == frames
    assert [t.value for t in column(logs, "time")] == [i.stamp_ns for i in GIVEN]  # the instruction's own stamp
    texts = [t[0] for t in column(logs, "TextLog:text")]
    assert (
        texts[0].startswith("pour: wait (atcrf_discrete), correct") and "1. 0.5 atcrf_discrete hypothesis" in texts[0]
    )
