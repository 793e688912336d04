"""`atcrf replay`: from a session MCAP or an annotated MCAP to a .rrd, and its usage errors."""

from __future__ import annotations

import argparse
from pathlib import Path

import pytest
from export_data import detected, synthetic_session

from pipeline.commands import replay
from stages.errors import InputError, MissingInputError, UsageError
from stages.export.annotate import write_annotated_mcap
from stages.session_mcap import write_session_mcap


def parse(*argv: str) -> argparse.Namespace:
    parser = argparse.ArgumentParser(prog="atcrf")
    replay.register(parser.add_subparsers(dest="command"))
    return parser.parse_args(["replay", *argv])


def entities(path: Path) -> set[str]:
    from rerun.chunk import RrdReader

    return {c.entity_path for c in RrdReader(path).stream().to_chunks()}


def test_annotated_mcap_replays_with_its_detections(tmp_path: Path, capsys) -> None:
    session = synthetic_session(n=25, k=2)
    write_annotated_mcap(tmp_path / "a.mcap", session, [detected(session, "full", "dp")])
    args = parse(str(tmp_path / "a.mcap"), "--out", str(tmp_path / "a.rrd"))
    assert args.func(args) == 0
    assert "/labels/detected/full/dp" in entities(tmp_path / "a.rrd")
    assert "1 detected labelings" in capsys.readouterr().out


def test_session_mcap_replays_without_detections_with_a_note(tmp_path: Path, capsys, monkeypatch) -> None:
    write_session_mcap(tmp_path / "s.mcap", synthetic_session(n=10, k=1))
    monkeypatch.chdir(tmp_path)
    args = parse(str(tmp_path / "s.mcap"))
    assert args.func(args) == 0
    assert (tmp_path / "s.rrd").is_file()  # default name: the target's stem, here
    err = capsys.readouterr().err
    assert "note: no detected labelings" in err and "note: no depth source" in err


def test_bad_targets_are_clear_errors(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="missing.mcap: no such file"):
        replay.run(parse(str(tmp_path / "missing.mcap")))
    (tmp_path / "bad.mcap").write_bytes(b"nope")
    with pytest.raises(InputError, match="bad.mcap"):
        replay.run(parse(str(tmp_path / "bad.mcap")))
    with pytest.raises(UsageError, match="is not a workspace"):
        replay.run(parse("0510175411", "--workspace", str(tmp_path)))
    with pytest.raises(InputError, match="holds no Depth_"):
        replay.run(parse(str(tmp_path / "bad.mcap"), "--depth", str(tmp_path)))


def test_spawn_without_a_display_says_so(monkeypatch) -> None:
    monkeypatch.setattr(replay, "has_display", lambda: False)
    with pytest.raises(UsageError, match="needs a display"):
        replay.run(parse("x.mcap", "--spawn"))
    with pytest.raises(SystemExit):
        parse("x.mcap", "--spawn", "--out", "x.rrd")  # one or the other


def test_a_session_id_is_found_through_the_workspace(tmp_path: Path) -> None:
    from pipeline import sources, workflow, workspace

    logs = tmp_path / "logs"
    write_session_mcap(logs / "0510175411.mcap", synthetic_session(n=12, k=1))
    ws = workspace.init(tmp_path / "ws", [sources.SourceSpec("mcap", logs)])
    args = parse("0510175411", "--workspace", str(ws.root), "--out", str(tmp_path / "r.rrd"))
    with pytest.raises(MissingInputError, match="not converted yet"):
        replay.run(args)
    workflow.run(ws, workflow.RunOptions(until="convert", quiet=True))
    assert replay.run(args) == 0
    assert "/world/skeleton" in entities(tmp_path / "r.rrd")
    with pytest.raises(UsageError, match="has no session '0000000000'"):
        replay.run(parse("0000000000", "--workspace", str(ws.root)))


@pytest.mark.slow
def test_a_simulated_session_of_a_workspace_replays_with_its_depth(tmp_path: Path) -> None:
    from pipeline import sources, workflow, workspace

    spec = sources.SourceSpec(
        "simulated", None, {"subjects": [1], "activities": ["picking_objects"], "videos_per_activity": 1}
    )
    ws = workspace.init(tmp_path / "ws", [spec])
    workflow.run(ws, workflow.RunOptions(until="convert", quiet=True))
    (session_id,) = [i.target for i in workflow.build_graph(ws, until="convert").of_step("convert")]
    args = parse(session_id, "--workspace", str(ws.root), "--out", str(tmp_path / "r.rrd"))
    assert replay.run(args) == 0
    from rerun.chunk import RrdReader

    depth_rows = sum(
        c.num_rows for c in RrdReader(tmp_path / "r.rrd").stream().filter(content="/world/camera/depth").to_chunks()
    )
    frames = sum(
        c.num_rows
        for c in RrdReader(tmp_path / "r.rrd").stream().filter(content="/world/skeleton").to_chunks()
        if not c.is_static
    )
    assert depth_rows == frames > 0
