"""A workspace without depth images stops before `features` with one message saying why and
what to do, after converting what it can; `--until frames` then runs clean."""

from __future__ import annotations

from workspaces import atcrf


def test_no_depth_workspace_stops_before_features_with_one_message(tmp_path, capsys) -> None:
    ws = tmp_path / "ws"
    code, _, err = atcrf(
        capsys,
        "init",
        ws,
        "--simulate",
        "--subjects",
        "1,3",
        "--activities",
        "stacking_objects",
        "--videos-per-activity",
        "1",
        "--no-depth",
    )
    assert code == 0, err
    code, out, err = atcrf(capsys, "run", "--workspace", ws, "--quiet")
    assert code == 1
    failed = [line for line in err.splitlines() if line.startswith("failed:")]
    assert len(failed) == 1, err
    assert failed[0].startswith("failed: features (2 instances): features need every object's 3D position")
    assert "2 of 2 sessions have objects without one" in failed[0]
    assert "without --no-depth" in failed[0] and "--until frames" in failed[0]
    assert not list(ws.glob(".atcrf/cache/features/*"))  # refused before any features instance ran
    assert len(list(ws.glob(".atcrf/cache/frames/*"))) == 2  # what does not need depth ran
    code, out, err = atcrf(capsys, "run", "--workspace", ws, "--until", "frames", "--quiet")
    assert code == 0, err
    assert out.strip().endswith("0 failed")
