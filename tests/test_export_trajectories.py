"""Anticipated trajectories in /anticipation: each run carries its slice of the hypothesis'
trajectory and mover, the hypothesis its target, and the table comes back from the annotated
MCAP whichever reader decodes it."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pyarrow as pa
import pytest
from export_data import detected
from test_export_anticipation import (
    MARKOV_1,
    MARKOV_2,
    SESSION,
    SID,
    SUBJECT,
    TABLES,
    embedded_schema_messages,
    hypothesis,
    replaced,
    rosbags_messages,
    tables,
)

from schemas import messages as m
from schemas.anticipation_tables import ANTICIPATED_TRAJECTORIES_SCHEMA
from stages.anticipation.trajectory_outputs import motion_target
from stages.export.annotate import read_anticipations, write_annotated_mcap
from stages.export.anticipation_messages import anticipation_messages, trajectories_from_messages

CURVE = np.column_stack([np.linspace(0.1, 0.8, 14), np.full(14, 0.2), np.linspace(1.0, 1.3, 14)])
HELD = np.vstack([CURVE[:9], np.repeat(CURVE[8:9], 5, axis=0)])  # rests at its target from frame 29 on


def trajectory_row(keys: list[dict], mover: int, positions: np.ndarray) -> dict:
    target = motion_target(positions)
    row = {k: keys[0][k] for k in ("method", "segmentation", "fold", "subject", "session_id")}
    row |= {k: keys[0][k] for k in ("observed_until_frame", "horizon_s", "rank", "weight")}
    row |= {"first_frame": 21, "last_frame": 34, "mover": mover, "object_id": mover + 1 if mover >= 0 else None}
    row |= {"positions": positions.ravel().tolist()}
    return row | dict(zip(("target_x", "target_y", "target_z"), [None] * 3 if target is None else target.tolist()))


TRAJECTORIES = pa.Table.from_pylist(
    [trajectory_row(MARKOV_2[0], -1, HELD), trajectory_row(MARKOV_1[0], 0, CURVE)], ANTICIPATED_TRAJECTORIES_SCHEMA
)


def test_runs_carry_their_slice_of_the_trajectory_and_the_hypothesis_its_target() -> None:
    assert motion_target(CURVE) is None and np.array_equal(motion_target(HELD), CURVE[8])
    found = anticipation_messages(
        *TABLES, SESSION.stamps_ns, SESSION.info.object_ids, rate_hz=14.0, trajectories=TRAJECTORIES
    )
    msg = next(msg for _, msg in found if msg.method == "markov" and msg.observed_until_position == 20)
    first, second = msg.hypotheses
    assert [r.moved_object for r in first.runs] == [0, 0, 0] and len(first.target) == 0
    assert [(r.first_position, r.last_position) for r in first.runs] == [(21, 25), (26, 30), (31, 34)]
    assert np.array_equal(first.runs[1].moved_object_positions, CURVE[5:10].ravel())
    assert [r.moved_object for r in second.runs] == [-2] and np.array_equal(second.target, CURVE[8])
    chance = next(msg for _, msg in found if msg.method == "chance")
    assert {(r.moved_object, len(r.moved_object_positions)) for h in chance.hypotheses for r in h.runs} == {(-1, 0)}
    short = TRAJECTORIES.slice(0, 1).set_column(
        TRAJECTORIES.schema.get_field_index("positions"),
        ANTICIPATED_TRAJECTORIES_SCHEMA.field("positions"),
        pa.array([HELD[:3].ravel().tolist()], pa.list_(pa.float64())),
    )
    with pytest.raises(ValueError, match="row 0: 9 position values for 14 frames"):
        anticipation_messages(*TABLES, SESSION.stamps_ns, SESSION.info.object_ids, rate_hz=14.0, trajectories=short)
    stranger = replaced(TRAJECTORIES, "observed_until_frame", 7)
    with pytest.raises(ValueError, match="names a hypothesis the anticipations do not have"):
        anticipation_messages(*TABLES, SESSION.stamps_ns, SESSION.info.object_ids, rate_hz=14.0, trajectories=stranger)


@pytest.fixture(scope="module")
def annotated(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("trajectories") / "a.mcap"
    other = tables(hypothesis("markov", 3, 1.0, 1, 1.0, [(4, 5, "reaching", None)], [[(4, 5, "movable", None)]] * 2))
    both = [pa.concat_tables([mine, replaced(theirs, "session_id", "x")]) for mine, theirs in zip(TABLES, other)]
    write_annotated_mcap(path, SESSION, [detected(SESSION, "full", "dp")], (*both, TRAJECTORIES))
    return path


@pytest.mark.parametrize("read", [embedded_schema_messages, rosbags_messages, read_anticipations])
def test_the_trajectories_round_trip_through_the_annotated_mcap(annotated: Path, read) -> None:
    decoded = read(annotated)
    assert len(decoded) == 3 and all(msg.header.frame_id == m.FRAME_ID for msg in decoded)
    back = trajectories_from_messages(decoded, SID, SUBJECT)
    expected = TRAJECTORIES.sort_by([(k, "ascending") for k in ("observed_until_frame", "method", "rank")])
    assert back.equals(expected), back.to_pylist()


def test_the_replay_draws_the_trajectories_brighter_for_the_heavier_and_their_targets(tmp_path: Path) -> None:
    """At the markov point of frame 20 (1 s ahead): the two moving hypotheses' curves as line
    strips, grey levels 255 and 255 * 0.3 / 0.6 for weights 0.6 and 0.3, and the held curve's
    target as a point."""
    from test_export_rerun import chunks, column

    from stages.export.rerun_replay import choose_anticipations, write_rrd

    found = anticipation_messages(
        *TABLES, SESSION.stamps_ns, SESSION.info.object_ids, rate_hz=14.0, trajectories=TRAJECTORIES
    )
    shown = choose_anticipations([msg for _, msg in found], "markov", 1.0)
    out = tmp_path / "a.rrd"
    write_rrd(out, SESSION, [], anticipations=shown)
    entity = "/world/anticipated/markov/ground_truth/1s"
    batches = chunks(out, entity)
    frame = int(SESSION.frames[20])
    assert column(batches, "frame") == [frame]
    (strips,) = column(batches, "LineStrips3D:strips")
    assert [np.allclose(np.array(s), c) for s, c in zip(strips, (CURVE, HELD))] == [True, True]
    colours = column(batches, "LineStrips3D:colors")[0]
    assert [(c >> 24) & 0xFF for c in colours] == [255, 128]
    (targets,) = column(chunks(out, f"{entity}/targets"), "Points3D:positions")
    assert np.allclose(np.array(targets), [CURVE[8]])
