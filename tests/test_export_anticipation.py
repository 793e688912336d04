"""The /anticipation topic: hand-made anticipation tables -> messages -> annotated MCAP -> read back
by mcap's reader with a decoder built from the embedded schema alone and by rosbags -> the same
label runs and weights; the annotated MCAP without anticipations as before; the replay's strips."""

from __future__ import annotations

import argparse
import subprocess
import sys
import types
from pathlib import Path

import numpy as np
import pyarrow as pa
import pytest
from export_data import detected, synthetic_session
from test_export_rerun import chunks, column, rerun_cli

from schemas import messages as m
from schemas.anticipation_tables import ANTICIPATIONS_SCHEMA, OBJECT_ANTICIPATIONS_SCHEMA
from stages.errors import UsageError
from stages.export.annotate import read_anticipations, write_annotated_mcap
from stages.export.anticipation_messages import anticipation_messages, anticipations_from_messages
from stages.export.rerun_replay import choose_anticipations

ROOT = Path(__file__).resolve().parents[1]
BEFORE_ANTICIPATION = "6bc8e453fdfc1de43a84d55b082d3679e60a3b34"  # the last commit without /anticipation
SESSION = synthetic_session(n=30, k=2)  # objects 1 (bowl), 2 (box); positions 0..29 at 14 Hz
SID, SUBJECT = SESSION.info.session_id, SESSION.info.subject


def hypothesis(method, observed, horizon, rank, weight, subs, objects, segmentation="ground_truth", fold="1"):
    """Rows of one hypothesis: subs and each object's runs as (first, last, label, truth)."""
    keys = {
        "method": method,
        "segmentation": segmentation,
        "fold": fold,
        "subject": SUBJECT,
        "session_id": SID,
        "observed_until_frame": observed,
        "horizon_s": horizon,
        "rank": rank,
        "weight": weight,
    }
    sub_rows = [keys | {"first_frame": f, "last_frame": la, "sub_activity": s, "truth": t} for f, la, s, t in subs]
    object_rows = [
        keys | {"first_frame": f, "last_frame": la, "object_index": o, "object_id": o + 1, "affordance": a, "truth": t}
        for o, runs in enumerate(objects)
        for f, la, a, t in runs
    ]
    return sub_rows, object_rows


def tables(*hypotheses) -> tuple[pa.Table, pa.Table]:
    subs = [r for h in hypotheses for r in h[0]]
    objects = [r for h in hypotheses for r in h[1]]
    return pa.Table.from_pylist(subs, ANTICIPATIONS_SCHEMA), pa.Table.from_pylist(objects, OBJECT_ANTICIPATIONS_SCHEMA)


# markov at position 20, 1 s = 14 future frames 21..34 (30..34 past the session's end), cut by the truth
MARKOV_1 = hypothesis(
    "markov",
    20,
    1.0,
    1,
    0.6,
    [
        (21, 23, "reaching", "reaching"),
        (24, 25, "reaching", "moving"),
        (26, 29, "moving", "moving"),
        (30, 34, "moving", None),
    ],
    [
        [(21, 25, "movable", "movable"), (26, 29, "movable", "stationary"), (30, 34, "movable", None)],
        [(21, 29, "stationary", "stationary"), (30, 30, "stationary", None), (31, 34, "reachable", None)],
    ],
)
MARKOV_2 = hypothesis(
    "markov",
    20,
    1.0,
    2,
    0.3,
    [(21, 29, "placing", "moving"), (30, 34, "placing", None)],
    [[(21, 34, "placeable", None)], [(21, 34, "stationary", None)]],
)
MARKOV_3S = hypothesis(
    "markov",
    6,
    3.0,
    1,
    1.0,
    [(7, 12, "reaching", "reaching"), (13, 48, "moving", None)],
    [[(7, 48, "movable", None)], [(7, 48, "stationary", None)]],
)
CHANCE = [
    hypothesis("chance", 20, 1.0, r, w, [(21, 34, s, None)], [[(21, 34, "movable", None)], [(21, 34, "movable", None)]])
    for r, w, s in ((1, 0.4, "eating"), (2, 0.35, "opening"), (3, 0.25, "cleaning"))
]
TABLES = tables(MARKOV_2, MARKOV_3S, *CHANCE, MARKOV_1)  # any row order


def expected_tables() -> tuple[pa.Table, pa.Table]:
    """TABLES as the messages give them back: each row its own label's longest run, no truth."""
    merged = [
        hypothesis(
            "markov",
            6,
            3.0,
            1,
            1.0,
            [(7, 12, "reaching", None), (13, 48, "moving", None)],
            [[(7, 48, "movable", None)], [(7, 48, "stationary", None)]],
        ),
        *CHANCE,
        hypothesis(
            "markov",
            20,
            1.0,
            1,
            0.6,
            [(21, 25, "reaching", None), (26, 34, "moving", None)],
            [[(21, 34, "movable", None)], [(21, 30, "stationary", None), (31, 34, "reachable", None)]],
        ),
        hypothesis(
            "markov",
            20,
            1.0,
            2,
            0.3,
            [(21, 34, "placing", None)],
            [[(21, 34, "placeable", None)], [(21, 34, "stationary", None)]],
        ),
    ]
    a, o = tables(*merged)
    return a, o.sort_by(
        [(k, "ascending") for k in ("observed_until_frame", "method", "rank", "object_index", "first_frame")]
    )


def replaced(table: pa.Table, name: str, value) -> pa.Table:
    """`table` with every value of column `name` set to `value`."""
    i = table.schema.get_field_index(name)
    return table.set_column(i, table.schema.field(i), pa.array([value] * table.num_rows, table.schema.field(i).type))


def messages():
    return anticipation_messages(*TABLES, SESSION.stamps_ns, SESSION.info.object_ids, rate_hz=14.0)


def test_one_message_per_point_and_horizon_holding_label_runs() -> None:
    out = messages()
    assert [(msg.observed_until_position, msg.method, msg.horizon_s) for _, msg in out] == [
        (6, "markov", 3.0),
        (20, "chance", 1.0),
        (20, "markov", 1.0),
    ]
    stamp, msg = out[2]
    assert stamp == m.nanoseconds(msg.header.stamp) == m.nanoseconds(msg.observed_until_stamp) == SESSION.stamps_ns[20]
    assert (msg.segmentation, msg.fold, msg.rate_hz, list(msg.object_ids)) == ("ground_truth", "1", 14.0, [1, 2])
    assert [(h.rank, h.weight) for h in msg.hypotheses] == [(1, 0.6), (2, 0.3)]
    runs = [(r.first_position, r.last_position, r.sub_activity, list(r.affordances)) for r in msg.hypotheses[0].runs]
    assert runs == [  # the truth's cuts are gone; an object's change of affordance starts a run
        (21, 25, "reaching", ["movable", "stationary"]),
        (26, 30, "moving", ["movable", "stationary"]),
        (31, 34, "moving", ["movable", "reachable"]),
    ]
    last = msg.hypotheses[0].runs[-1]
    period = 1e9 / 14.0
    assert m.nanoseconds(last.first_stamp) == SESSION.stamps_ns[29] + round(2 * period)  # past the end: extrapolated
    assert m.nanoseconds(last.last_stamp) == SESSION.stamps_ns[29] + round(5 * period)
    assert m.nanoseconds(msg.hypotheses[0].runs[0].first_stamp) == SESSION.stamps_ns[21]
    assert (last.moved_object, len(last.moved_object_positions)) == (-1, 0)  # trajectories: part 2


@pytest.fixture(scope="module")
def annotated(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("anticipation") / "a.mcap"
    other = tables(hypothesis("markov", 3, 1.0, 1, 1.0, [(4, 5, "reaching", None)], [[(4, 5, "movable", None)]] * 2))
    both = tuple(pa.concat_tables([mine, replaced(theirs, "session_id", "x")]) for mine, theirs in zip(TABLES, other))
    counts = write_annotated_mcap(
        path, SESSION, [detected(SESSION, "full", "dp")], both
    )  # the other session's left out
    assert counts[m.TOPIC_ANTICIPATION] == 3
    return path


def embedded_schema_messages(path: Path) -> list:
    """/anticipation decoded with mcap's reader and a ROS 2 typestore made from nothing but the
    schema text the file embeds (what a generic ROS 2 MCAP reader does)."""
    from mcap.reader import make_reader
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    out = []
    with open(path, "rb") as f:
        for schema, channel, message in make_reader(f).iter_messages(topics=[m.TOPIC_ANTICIPATION]):
            assert (schema.encoding, channel.message_encoding, schema.name) == ("ros2msg", "cdr", m.ANTICIPATION)
            store = get_typestore(Stores.EMPTY)
            store.register(get_types_from_msg(schema.data.decode(), schema.name))
            decoded = store.deserialize_cdr(message.data, schema.name)
            assert message.log_time == m.nanoseconds(decoded.header.stamp)
            out.append(decoded)
    return out


def rosbags_messages(path: Path) -> list:
    from rosbags.highlevel import AnyReader

    with AnyReader([path]) as reader:
        conns = [c for c in reader.connections if c.topic == m.TOPIC_ANTICIPATION]
        return [reader.deserialize(raw, conn.msgtype) for conn, _, raw in reader.messages(connections=conns)]


def namespace(value):
    """Decoded dicts and lists as objects with attributes, as the other decoders give them."""
    if isinstance(value, dict):
        return types.SimpleNamespace(**{k: namespace(v) for k, v in value.items()})
    return [namespace(v) for v in value] if isinstance(value, list) else value


def rerun_reflection_messages(path: Path) -> list:
    """/anticipation decoded by Rerun's own ROS 2 decoder, from the schema the file embeds."""
    from rerun.chunk import RrdReader

    out = path.with_name("reflected.rrd")
    subprocess.run(
        [rerun_cli(), "mcap", "convert", str(path), "-d", "ros2_reflection", "-y", f"^{m.TOPIC_ANTICIPATION}$"]
        + ["-o", str(out)],
        capture_output=True,
        timeout=60,
        check=True,
    )
    rows = [
        (time, message)
        for c in RrdReader(out).stream().to_chunks()
        if c.entity_path == m.TOPIC_ANTICIPATION and not c.is_static
        for b in [c.to_record_batch()]
        for time, (message,) in zip(
            b.column("message_log_time").to_pylist(), b.column("atcrf_msgs.msg.Anticipation:message").to_pylist()
        )
    ]
    return [namespace(message) for _, message in sorted(rows, key=lambda row: row[0])]


@pytest.mark.parametrize(
    "read", [embedded_schema_messages, rosbags_messages, rerun_reflection_messages, read_anticipations]
)
def test_round_trip_through_the_annotated_mcap(annotated: Path, read) -> None:
    back = anticipations_from_messages(read(annotated), SID, SUBJECT)
    expected = expected_tables()
    assert back[0].equals(expected[0]), back[0].to_pylist()
    assert back[1].equals(expected[1]), back[1].to_pylist()


def test_anticipations_follow_their_frame_in_time_order(annotated: Path) -> None:
    from mcap.reader import make_reader

    with open(annotated, "rb") as f:
        reader = make_reader(f)
        order = [(c.topic, msg.log_time) for _, c, msg in reader.iter_messages(log_time_order=False)]
        metadata = {r.name: r.metadata for r in reader.iter_metadata()}
    times = [t for _, t in order]
    assert times == sorted(times)
    after = [order[i - 1] for i, (topic, _) in enumerate(order) if topic == m.TOPIC_ANTICIPATION]
    assert after[0] == ("/markers", SESSION.stamps_ns[6])  # right after its frame's messages
    assert metadata["atcrf"]["anticipations"] == '["markov/ground_truth", "chance/ground_truth"]'


def test_without_anticipations_the_annotated_mcap_is_what_it_was(tmp_path: Path, monkeypatch) -> None:
    """The writer of BEFORE_ANTICIPATION, run on the same input, writes the same bytes."""
    try:
        source = subprocess.run(
            ["git", "-C", str(ROOT), "show", f"{BEFORE_ANTICIPATION}:stages/export/annotate.py"],
            capture_output=True,
            text=True,
            check=True,
        ).stdout
    except (OSError, subprocess.CalledProcessError):
        pytest.skip(f"git or commit {BEFORE_ANTICIPATION[:8]} is not available")
    before = types.ModuleType("annotate_before_anticipation")
    monkeypatch.setitem(sys.modules, before.__name__, before)  # its dataclasses look their module up
    exec(compile(source, "annotate_before_anticipation.py", "exec"), before.__dict__)
    session = synthetic_session(n=40, k=2)
    detections = [detected(session, "full", "dp"), detected(session, "full", "heuristic", seed=2)]
    before.write_annotated_mcap(tmp_path / "before.mcap", session, detections)
    write_annotated_mcap(tmp_path / "now.mcap", session, detections)
    assert (tmp_path / "now.mcap").read_bytes() == (tmp_path / "before.mcap").read_bytes()
    assert read_anticipations(tmp_path / "now.mcap") == []


def test_tables_that_are_not_whole_hypotheses_are_refused() -> None:
    stamps, ids = SESSION.stamps_ns, SESSION.info.object_ids
    gap = tables(hypothesis("markov", 5, 1.0, 1, 1.0, [(6, 7, "reaching", None), (9, 9, "moving", None)], [[], []]))
    with pytest.raises(ValueError, match="observed_until_frame 5, method markov.*do not cover"):
        anticipation_messages(gap[0], gap[1].slice(0, 0), stamps, ids, rate_hz=14.0)
    half = tables(hypothesis("markov", 5, 1.0, 1, 1.0, [(6, 7, "reaching", None)], [[(6, 6, "movable", None)], []]))
    with pytest.raises(ValueError, match="each object's affordance once per frame"):
        anticipation_messages(*half, stamps, ids, rate_hz=14.0)
    with pytest.raises(ValueError, match="object_index 1, object_id 2 is not an object"):
        anticipation_messages(*tables(MARKOV_2), stamps, (1, 7), rate_hz=14.0)
    late = tables(
        hypothesis("markov", 40, 1.0, 1, 1.0, [(41, 42, "reaching", None)], [[(41, 42, "movable", None)]] * 2)
    )
    with pytest.raises(ValueError, match="observed until positions 40..40, the session has 30 frames"):
        anticipation_messages(*late, stamps, ids, rate_hz=14.0)
    a, o = TABLES
    with pytest.raises(ValueError, match="several sessions"):
        anticipation_messages(pa.concat_tables([a, replaced(a, "session_id", "y")]), o, stamps, ids, rate_hz=14.0)
    with pytest.raises(ValueError, match="different weights"):
        anticipation_messages(a, replaced(o, "weight", 0.5), stamps, ids, rate_hz=14.0)
    assert anticipation_messages(a.slice(0, 0), o.slice(0, 0), stamps, ids, rate_hz=14.0) == []


def test_the_replay_chooses_one_method_and_horizon() -> None:
    msgs = [msg for _, msg in messages()]
    assert [(x.method, x.horizon_s) for x in choose_anticipations(msgs)] == [("markov", 3.0)]  # 3 s when present
    assert [x.observed_until_position for x in choose_anticipations(msgs, "markov", 1.0)] == [20]
    assert [x.method for x in choose_anticipations(msgs, "chance/ground_truth")] == ["chance"]  # its only horizon
    with pytest.raises(UsageError, match="no anticipations of 'nn_exemplar': the recording has markov/ground_truth"):
        choose_anticipations(msgs, "nn_exemplar")
    with pytest.raises(UsageError, match="no anticipations of markov/ground_truth at 10 s: it has 1 s, 3 s"):
        choose_anticipations(msgs, "markov", 10.0)
    assert choose_anticipations([]) == []


def test_the_replay_shows_the_top3_beside_the_detections(annotated: Path, tmp_path: Path) -> None:
    from pipeline.commands import replay

    parser = argparse.ArgumentParser(prog="atcrf")
    replay.register(parser.add_subparsers(dest="command"))
    out = tmp_path / "a.rrd"
    args = parser.parse_args(
        ["replay", str(annotated), "--out", str(out), "--anticipation", "chance", "--horizon", "1"]
    )
    assert args.func(args) == 0
    entity = "/labels/anticipated/chance/ground_truth/1s"
    tops = {r: chunks(out, f"{entity}/top{r}") for r in (1, 2, 3)}
    frame = int(SESSION.frames[20])
    assert {r: (column(b, "frame"), column(b, "StateChange:state")) for r, b in tops.items()} == {
        1: ([frame], [["eating"]]),
        2: ([frame], [["opening"]]),
        3: ([frame], [["cleaning"]]),
    }
    (text,) = column(chunks(out, entity), "TextLog:text")
    assert text[0].splitlines() == [
        f"observed until frame {frame}, 1 s ahead:",
        "1. (0.40) eating 1.0 s",
        "2. (0.35) opening 1.0 s",
        "3. (0.25) cleaning 1.0 s",
    ]
    assert chunks(out, "/labels/detected/full/dp")  # beside the detected strip

    args = parser.parse_args(["replay", str(annotated), "--out", str(out), "--horizon", "1"])
    args.func(args)  # markov at 1 s: a hypothesis' text joins its runs of one sub-activity
    (text,) = column(chunks(out, "/labels/anticipated/markov/ground_truth/1s"), "TextLog:text")
    assert text[0].splitlines()[1:] == ["1. (0.60) reaching 0.4 s, moving 0.6 s", "2. (0.30) placing 1.0 s"]
    assert column(chunks(out, "/labels/anticipated/markov/ground_truth/1s/top2"), "StateChange:state") == [["placing"]]


def per_frame(anticipations: pa.Table, object_anticipations: pa.Table) -> dict:
    """(hypothesis keys, position, object index or None) -> label, frame by frame."""
    out = {}
    for table, label in ((anticipations, "sub_activity"), (object_anticipations, "affordance")):
        for r in table.to_pylist():
            key = (
                r["observed_until_frame"],
                r["method"],
                r["horizon_s"],
                r["rank"],
                r["weight"],
                r.get("object_index"),
            )
            for position in range(r["first_frame"], r["last_frame"] + 1):
                assert (key, position) not in out
                out[key, position] = r[label]
    return out


def random_runs(rng: np.random.Generator, future: np.ndarray, labels: tuple[str, ...]) -> list:
    """Runs over positions `future` with random labels, cut at random places (as a truth would
    cut them: neighbours often have the same label)."""
    cuts = np.flatnonzero(rng.random(len(future) - 1) < 0.3) + 1
    bounds = [0, *cuts.tolist(), len(future)]
    return [
        (int(future[a]), int(future[b - 1]), labels[int(rng.integers(len(labels)))], None)
        for a, b in zip(bounds[:-1], bounds[1:])
    ]


def test_random_runs_come_back_frame_for_frame() -> None:
    rng = np.random.default_rng(7)
    hypotheses = []
    for observed in (0, 9, 29):
        for method in ("markov", "nn_exemplar"):
            for rank in (1, 2, 3):
                future = np.arange(observed + 1, observed + 1 + int(rng.integers(1, 40)))
                hypotheses.append(
                    hypothesis(
                        method,
                        observed,
                        1.0,
                        rank,
                        1.0 / rank,
                        random_runs(rng, future, ("reaching", "moving", "placing")),
                        [
                            random_runs(rng, future, ("movable", "stationary")),
                            random_runs(rng, future, ("reachable", "placeable")),
                        ],
                    )
                )
    given = tables(*hypotheses)
    msgs = [msg for _, msg in anticipation_messages(*given, SESSION.stamps_ns, (1, 2), rate_hz=14.0)]
    back = anticipations_from_messages(msgs, SID, SUBJECT)
    assert per_frame(*back) == per_frame(*given)
    runs = [run for msg in msgs for h in msg.hypotheses for run in h.runs]
    assert all(
        (a.sub_activity, a.affordances) != (b.sub_activity, b.affordances)
        for a, b in zip(runs, runs[1:])
        if a.last_position + 1 == b.first_position
    )
    assert len(back[0]) < len(given[0]) and len(back[1]) < len(given[1])  # the truth's cuts are merged away


def test_a_session_without_objects_has_runs_of_sub_activities_only() -> None:
    a, _ = tables(MARKOV_2)
    ((_, msg),) = anticipation_messages(
        a, OBJECT_ANTICIPATIONS_SCHEMA.empty_table(), SESSION.stamps_ns, (), rate_hz=14.0
    )
    assert [(r.first_position, r.last_position, r.sub_activity, r.affordances) for r in msg.hypotheses[0].runs] == [
        (21, 34, "placing", [])
    ]
    back = anticipations_from_messages([msg], SID, SUBJECT)
    assert back[0]["sub_activity"].to_pylist() == ["placing"] and back[1].num_rows == 0
    assert anticipations_from_messages([], SID, SUBJECT) == (
        ANTICIPATIONS_SCHEMA.empty_table(),
        OBJECT_ANTICIPATIONS_SCHEMA.empty_table(),
    )
