"""`atcrf sessions`: the workspace's sessions before and after conversion, filtered by a glob, as a
table, CSV or JSON; `atcrf replay` points at it for an unknown session."""

from __future__ import annotations

import json

import pytest
from workspaces import atcrf

from pipeline import workflow, workspace
from pipeline.steps.convert import SESSION_MCAP
from stages.session_mcap import read_session_mcap

SMALL = ["--subjects", "1,3", "--activities", "making_cereal,stacking_objects", "--videos-per-activity", "1"]


@pytest.fixture
def ws(tmp_path, capsys):
    root = tmp_path / "ws"
    assert atcrf(capsys, "init", "--workspace", root, "--simulate", *SMALL, "--no-depth")[0] == 0
    return root


def listing(capsys, ws, *argv) -> list[dict]:
    code, out, err = atcrf(capsys, "sessions", "--workspace", ws, "--json", *argv)
    assert code == 0, err
    return json.loads(out)


def test_sessions_before_and_after_conversion(ws, capsys):
    rows = listing(capsys, ws)
    assert [(r["subject"], r["activity"], r["kind"], r["source"], r["frames"]) for r in rows] == [
        ("Subject1", "making_cereal", "simulated", "simulated", None),
        ("Subject1", "stacking_objects", "simulated", "simulated", None),
        ("Subject3", "making_cereal", "simulated", "simulated", None),
        ("Subject3", "stacking_objects", "simulated", "simulated", None),
    ]
    assert (
        atcrf(capsys, "run", "--workspace", ws, "--until", "convert", "--sessions", rows[0]["session"], "--quiet")[0]
        == 0
    )
    ours = workspace.load(ws)
    entries = workflow.current_entries(ours, workflow.build_graph(ours, until="convert"))
    converted = read_session_mcap(entries[("convert", rows[0]["session"])].path / SESSION_MCAP)
    after = listing(capsys, ws)
    assert after[0]["frames"] == converted.n_frames > 0
    assert [r["frames"] for r in after[1:]] == [None, None, None]


def test_glob_and_formats(ws, capsys):
    everyone = listing(capsys, ws)
    first = everyone[0]["session"]
    assert [r["session"] for r in listing(capsys, ws, "--sessions", first[:4] + "*")] == [
        r["session"] for r in everyone if r["session"].startswith(first[:4])
    ]
    code, out, _ = atcrf(capsys, "sessions", "--workspace", ws, "--format", "csv")
    lines = out.splitlines()
    assert lines[0] == "session,subject,activity,kind,source,frames"
    assert lines[1] == f"{first},Subject1,making_cereal,simulated,simulated,"
    code, out, _ = atcrf(capsys, "sessions", "--workspace", ws)
    assert out.splitlines()[0].split() == ["session", "subject", "activity", "kind", "source", "frames"]
    assert out.splitlines()[-1] == "(4 rows)"
    assert json.loads(atcrf(capsys, "sessions", "--workspace", ws, "--format", "json")[1]) == everyone


def test_cad120_sessions_name_their_skeleton_file(tmp_path, capsys):
    corpus = tmp_path / "corpus"
    code, _, err = atcrf(
        capsys, "simulate", "cad120", "--out", corpus, "--subjects", "1", "--activities", "making_cereal",
        "--videos-per-activity", "1", "--no-depth",
    )  # fmt: skip
    assert code == 0, err
    assert atcrf(capsys, "init", "--workspace", tmp_path / "ws", "--source", f"cad120:{corpus}")[0] == 0
    (row,) = listing(capsys, tmp_path / "ws")
    assert row["kind"] == "cad120" and row["source"] == str(next(corpus.rglob(f"{row['session']}.txt")))


def test_replay_of_an_unknown_session_points_at_sessions(ws, capsys):
    code, _, err = atcrf(capsys, "replay", "0000000000", "--workspace", ws)
    assert code == 2 and f"`atcrf sessions --workspace {ws}` lists them" in err
