"""The annotate step and `atcrf replay SESSION_ID` on a tiny simulated workspace with depth:
the annotated MCAP decodes, keeps the session's skeleton, and holds exactly the catalog's
predictions of the session; the replay of a workspace session shows them.

The workspace run (simulate .. fit .. annotate, about 25 s here) makes those tests slow; the
fallback to the session MCAP without an annotated one is a fast test."""

from __future__ import annotations

import subprocess
from pathlib import Path

import pytest
from test_export_rerun import chunks, latest_at, rerun_cli
from workspaces import atcrf, simulated_workspace, sql

from schemas.anticipation_tables import ANTICIPATED_TRAJECTORIES_SCHEMA
from schemas.files import ANTICIPATED_TRAJECTORIES_FILE, ANTICIPATIONS_FILE, OBJECT_ANTICIPATIONS_FILE
from stages.export.annotate import read_anticipations, read_detected_labelings

MODEL_METHODS = ("full", "additive")


@pytest.fixture(scope="module")
def workspace(tmp_path_factory) -> Path:
    ws = simulated_workspace(tmp_path_factory.mktemp("annotate") / "ws", "1,3", "arranging_objects")
    return ws


def session_ids(capsys, ws: Path) -> list[str]:
    return [r["session_id"] for r in sql(capsys, ws, "select session_id from sessions order by 1")]


def raw_messages(path: Path, topic: str) -> list[tuple[int, bytes]]:
    from mcap.reader import make_reader

    with open(path, "rb") as f:
        return [(msg.log_time, bytes(msg.data)) for _, _, msg in make_reader(f).iter_messages(topics=[topic])]


@pytest.mark.slow
def test_every_session_has_an_annotated_mcap_that_decodes(workspace: Path, capsys) -> None:
    from rosbags.highlevel import AnyReader

    for sid in session_ids(capsys, workspace):
        annotated = workspace / "results" / "annotated" / f"{sid}.mcap"
        counts: dict[str, int] = {}
        with AnyReader([annotated]) as reader:
            for conn, _, raw in reader.messages():
                reader.deserialize(raw, conn.msgtype)
                counts[conn.topic] = counts.get(conn.topic, 0) + 1
        assert counts["/labels/detected"] >= len(MODEL_METHODS)
        assert counts["/markers"] == counts["/skeleton"] > 0 and counts["/tf"] > 0
        session_mcap = workspace / "results" / "mcap" / f"{sid}.mcap"
        assert raw_messages(annotated, "/skeleton") == raw_messages(session_mcap, "/skeleton")


@pytest.mark.slow
def test_detected_labels_equal_the_catalog_predictions(workspace: Path, capsys) -> None:
    for sid in session_ids(capsys, workspace):
        columns = "method, segmentation, target, segment, object_id, start_frame, end_frame, predicted"
        rows = sql(
            capsys,
            workspace,
            f"select {columns} from predictions where session_id = '{sid}' and method in ('full', 'additive') "
            f"union all select {columns} from segment_predictions where session_id = '{sid}'",
        )
        labelings = read_detected_labelings(workspace / "results" / "annotated" / f"{sid}.mcap")
        found = [(d.method, d.segmentation) for d in labelings]
        assert {(m, "ground_truth") for m in MODEL_METHODS} <= set(found) and len(set(found)) == len(found)
        assert [m for m, _ in found] == sorted(
            (m for m, _ in found), key=MODEL_METHODS.index
        )  # full first: it colours the boxes
        for d in labelings:
            mine = [r for r in rows if (r["method"], r["segmentation"]) == (d.method, d.segmentation)]
            assert mine, f"{d.method}/{d.segmentation} is not in the catalog"
            subs = sorted((r for r in mine if r["target"] == "sub_activity"), key=lambda r: r["segment"])
            assert len(subs) == len(d.segments) > 0
            for t, (row, seg) in enumerate(zip(subs, d.segments)):
                assert (seg.start_frame, seg.end_frame, seg.sub_activity) == (
                    row["start_frame"],
                    row["end_frame"],
                    row["predicted"],
                )
                affordance = {
                    r["object_id"]: r["predicted"] for r in mine if r["target"] == "affordance" and r["segment"] == t
                }
                assert seg.affordances == tuple(affordance[o] for o in d.object_ids)
            (activity,) = [r["predicted"] for r in mine if r["target"] == "activity"]
            assert d.activity == activity


@pytest.mark.slow
def test_a_workspace_session_replays_with_its_detections(workspace: Path, capsys, tmp_path: Path) -> None:
    sid = session_ids(capsys, workspace)[0]
    code, out, err = atcrf(capsys, "replay", sid, "--workspace", workspace, "--out", tmp_path / "r.rrd")
    assert code == 0, err
    assert "0 detected labelings" not in out and "no annotated MCAP" not in err
    done = subprocess.run(
        [rerun_cli(), "rrd", "verify", str(tmp_path / "r.rrd")], capture_output=True, text=True, timeout=60
    )
    assert done.returncode == 0, done.stderr[-2000:]
    (segment,) = sql(
        capsys,
        workspace,
        f"select start_frame, end_frame, predicted from predictions where session_id = '{sid}' "
        "and method = 'full' and segmentation = 'ground_truth' and target = 'sub_activity' and segment = 1",
    )
    frame = (segment["start_frame"] + segment["end_frame"]) // 2
    strip = chunks(tmp_path / "r.rrd", "/labels/detected/full/ground_truth")
    assert latest_at(strip, "StateChange:state", frame) == [segment["predicted"]]
    # the depth layer of the simulated video is there too
    assert chunks(tmp_path / "r.rrd", "/world/camera/depth")


def anticipation_tables_of(session, session_ids):
    """One markov anticipation at position 9 (1 s ahead, all reaching) per session id, as the
    anticipate step writes them."""
    import numpy as np
    import pyarrow as pa

    from stages.anticipation.hypotheses import Anticipation, Hypothesis
    from stages.anticipation.scoring import anticipation_tables

    k = session.n_objects
    future = Hypothesis(1.0, np.zeros(14, dtype=np.int64), np.zeros((14, k), dtype=np.int64))
    parts = [
        anticipation_tables(
            [Anticipation(sid, "markov", "ground_truth", 9, 1.0, (future,))],
            np.zeros(session.n_frames, dtype=np.int64),
            np.zeros((session.n_frames, k), dtype=np.int64),
            "1",
            session.info.subject,
            session.info.object_ids,
        )
        for sid in session_ids
    ]
    return pa.concat_tables([a for a, _ in parts]), pa.concat_tables([o for _, o in parts])


def test_the_step_takes_the_model_methods_of_its_session(tmp_path: Path) -> None:
    """The step function alone, on a synthetic session and a predictions table of two sessions."""
    import pyarrow.parquet as pq
    from export_data import detected, synthetic_session
    from predictions_data import prediction_rows_of, predictions_table

    from pipeline.engine.step import StepContext
    from pipeline.steps import annotate
    from stages.errors import InputError
    from stages.session_mcap import write_session_mcap

    session = synthetic_session(n=40, k=2)
    sid = session.info.session_id
    write_session_mcap(tmp_path / "convert" / "session.mcap", session)
    made = {m: detected(session, m, "ground_truth", seed=i) for i, m in enumerate(("chance", "additive", "full"))}
    rows = [r for d in made.values() for r in prediction_rows_of(sid, d)] + prediction_rows_of("other", made["full"])
    (tmp_path / "label").mkdir()
    pq.write_table(predictions_table(rows), tmp_path / "label" / "predictions.parquet")
    segmented = detected(session, "full", "dp", seed=5)  # the segment step's labels over detected segments
    (tmp_path / "segment").mkdir()
    pq.write_table(predictions_table(prediction_rows_of(sid, segmented)), tmp_path / "segment" / "predictions.parquet")
    (tmp_path / "anticipate").mkdir()
    for name, table in zip(
        (ANTICIPATIONS_FILE, OBJECT_ANTICIPATIONS_FILE), anticipation_tables_of(session, (sid, "other"))
    ):
        pq.write_table(table, tmp_path / "anticipate" / name)
    pq.write_table(
        ANTICIPATED_TRAJECTORIES_SCHEMA.empty_table(), tmp_path / "anticipate" / ANTICIPATED_TRAJECTORIES_FILE
    )
    inputs = {
        "session": tmp_path / "convert",
        "predictions": tmp_path / "label",
        "segmented": tmp_path / "segment",
        "anticipations": tmp_path / "anticipate",
    }

    def run(methods: list[str], out: str):
        ctx = StepContext("annotate", sid, {**annotate.STEP.params, "methods": methods}, inputs, tmp_path / out)
        return annotate.run(ctx)

    facts = run(annotate.STEP.params["methods"], "a")
    assert facts["detected"] == ["full/ground_truth", "full/dp", "additive/ground_truth"]
    assert facts["anticipation_rows"] == 1  # this session's, not the other's
    (message,) = read_anticipations(tmp_path / "a" / annotate.ANNOTATED_MCAP)
    assert (message.method, message.observed_until_position, message.horizon_s) == ("markov", 9, 1.0)
    got = read_detected_labelings(tmp_path / "a" / annotate.ANNOTATED_MCAP)
    expected = [made["full"], segmented, made["additive"]]
    assert [[s.sub_activity for s in d.segments] for d in got] == [
        [s.sub_activity for s in e.segments] for e in expected
    ]
    with pytest.raises(InputError, match=f"no predictions of methods max_class for session {sid}"):
        run(["max_class"], "b")


def test_without_an_annotated_mcap_replay_uses_the_session_mcap_with_a_note(tmp_path: Path, capsys) -> None:
    from export_data import synthetic_session

    from pipeline import sources, workflow, workspace
    from stages.session_mcap import write_session_mcap

    write_session_mcap(tmp_path / "logs" / "0510175411.mcap", synthetic_session(n=12, k=1))
    ws = workspace.init(tmp_path / "ws", [sources.SourceSpec("mcap", tmp_path / "logs")])
    workflow.run(ws, workflow.RunOptions(until="convert", quiet=True))
    code, out, err = atcrf(capsys, "replay", "0510175411", "--workspace", ws.root, "--out", tmp_path / "r.rrd")
    assert code == 0, err
    assert "note: session 0510175411 has no annotated MCAP yet" in err and "0 detected labelings" in out
