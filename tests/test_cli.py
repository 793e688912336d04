"""The command line's shape: --help and --version everywhere, fast start (no heavy imports), a closed
stdout ends a command quietly."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from pipeline.cli import COMMANDS, EXIT_BROKEN_PIPE, build_parser, main

REPO = Path(__file__).resolve().parents[1]

HEAVY = ("numpy", "scipy", "ortools", "pyarrow", "duckdb", "rerun", "dask", "matplotlib", "rosbags", "mcap")


def test_help_imports_no_heavy_package() -> None:
    code = (
        "import sys, pipeline.cli as c; c.build_parser().format_help(); "
        f"print(','.join(m for m in {HEAVY!r} if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.strip()
    assert out == "", f"atcrf --help imports {out}"


def test_version(capsys) -> None:
    with pytest.raises(SystemExit) as exit_info:
        main(["--version"])
    assert exit_info.value.code == 0
    assert capsys.readouterr().out.startswith("atcrf ")


@pytest.mark.parametrize("command", COMMANDS)
def test_every_command_has_help(command: str, capsys) -> None:
    with pytest.raises(SystemExit) as exit_info:
        main([command, "--help"])
    assert exit_info.value.code == 0
    assert f"atcrf {command}" in capsys.readouterr().out


def test_no_command_prints_help_and_exits_2(capsys) -> None:
    assert main([]) == 2
    assert "COMMAND" in capsys.readouterr().out


def test_every_subcommand_is_registered() -> None:
    parser = build_parser()
    sub = next(a for a in parser._actions if a.dest == "command")
    assert set(sub.choices) == set(COMMANDS)


def tiny_mcap(path: Path) -> Path:
    from mcap.writer import Writer

    with open(path, "wb") as stream:
        writer = Writer(stream)
        writer.start()
        channel = writer.register_channel("/chatter", "json", writer.register_schema("msg", "jsonschema", b"{}"))
        for i in range(3):
            writer.add_message(channel, log_time=i, publish_time=i, data=b'{"i": %d}' % i)
        writer.finish()
    return path


@pytest.mark.parametrize("argv", [("inspect", "{mcap}", "--json"), ("inspect", "{mcap}")])
def test_a_reader_that_closes_early_ends_quietly(tmp_path: Path, argv: tuple[str, ...]) -> None:
    """`atcrf inspect --json | head`: the reader is gone before atcrf writes; no traceback."""
    mcap = tiny_mcap(tmp_path / "t.mcap")
    proc = subprocess.Popen(
        [sys.executable, "-m", "pipeline.cli", *(a.format(mcap=mcap) for a in argv)],
        cwd=REPO,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
    )
    proc.stdout.close()  # before the interpreter has even started: every write meets a closed pipe
    err = proc.stderr.read().decode()
    assert proc.wait(timeout=60) == EXIT_BROKEN_PIPE
    assert err == ""


def test_inspect_into_a_reader_that_reads_one_line(tmp_path: Path) -> None:
    mcap = tiny_mcap(tmp_path / "t.mcap")
    shell = f"{sys.executable} -m pipeline.cli inspect {mcap} --json | head -n 1"
    done = subprocess.run(["bash", "-o", "pipefail", "-c", shell], cwd=REPO, capture_output=True, text=True)
    assert done.stdout == "{\n" and "Traceback" not in done.stderr
    assert done.returncode in (0, EXIT_BROKEN_PIPE)  # 0 when atcrf wrote everything before head left
