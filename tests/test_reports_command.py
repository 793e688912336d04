"""`atcrf report`: report.md and its PNGs in DIR/reports, atomically and byte for byte the same
from the same catalog; exit 1 with a clear message when there are no metrics yet."""

from __future__ import annotations

import shutil

from reports_data import build_fake_catalog

from pipeline.cli import main


def init_workspace(path) -> None:
    assert (
        main(
            [
                "init",
                "--workspace",
                str(path),
                "--simulate",
                "--subjects",
                "1",
                "--activities",
                "arranging_objects",
                "--videos-per-activity",
                "1",
            ]
        )
        == 0
    )


def test_report_writes_markdown_and_figures_the_same_bytes_twice(tmp_path, capsys):
    ws = tmp_path / "ws"
    init_workspace(ws)
    build_fake_catalog(ws)
    assert main(["report", "--workspace", str(ws)]) == 0
    report = ws / "reports" / "report.md"
    assert capsys.readouterr().out.splitlines()[-1] == str(report)
    first = {p.relative_to(ws): p.read_bytes() for p in sorted((ws / "reports").rglob("*")) if p.is_file()}
    names = sorted(str(p) for p in first)
    assert names == sorted(
        ["reports/report.md"]
        + [f"reports/figures/confusion_{t}.png" for t in ("affordance", "sub_activity", "activity")]
        + [f"reports/figures/timeline_{s}.png" for s in ("1000000001", "1000000002")]
    )
    text = report.read_text()
    assert "**simulated**" in text and "Sessions: 3; folds: 2" in text and "run 1" in text
    assert "](figures/confusion_affordance.png)" in text and "](figures/timeline_1000000002.png)" in text
    assert f'atcrf sql --workspace {ws} "select segmentation, method, target, metric' in text

    assert main(["report", "--workspace", str(ws)]) == 0
    again = {p.relative_to(ws): p.read_bytes() for p in sorted((ws / "reports").rglob("*")) if p.is_file()}
    assert again == first
    assert [p.name for p in ws.iterdir() if p.name.startswith(".reports")] == []

    assert main(["report", "--workspace", str(ws), "--sessions", "3*"]) == 0
    assert sorted(p.name for p in (ws / "reports" / "figures").glob("timeline_*")) == ["timeline_3000000001.png"]


def test_no_metrics_exits_1_with_a_message_and_keeps_the_earlier_report(tmp_path, capsys):
    ws = tmp_path / "ws"
    init_workspace(ws)
    assert main(["report", "--workspace", str(ws)]) == 1
    err = capsys.readouterr().err
    assert "no detection metrics yet" in err and "atcrf run --workspace" in err and "Traceback" not in err
    assert not (ws / "reports").exists()

    build_fake_catalog(ws)
    assert main(["report", "--workspace", str(ws)]) == 0
    before = (ws / "reports" / "report.md").read_bytes()
    shutil.rmtree(ws / "results" / "metrics")
    build_fake_catalog(ws, metrics=False)
    assert main(["report", "--workspace", str(ws)]) == 1
    assert (ws / "reports" / "report.md").read_bytes() == before
    assert [p.name for p in ws.iterdir() if p.name.startswith(".reports")] == []


def test_a_broken_catalog_is_one_line_naming_it(tmp_path, capsys):
    ws = tmp_path / "ws"
    init_workspace(ws)
    (ws / "catalog.duckdb").write_bytes(b"not a database")
    assert main(["report", "--workspace", str(ws)]) == 1
    err = capsys.readouterr().err
    assert (
        err.startswith(f"atcrf: {ws / 'catalog.duckdb'}: ")
        and len(err.strip().splitlines()) == 1
        and "atcrf run" in err
    )
    assert not (ws / "reports").exists() and [p.name for p in ws.iterdir() if p.name.startswith(".reports")] == []
