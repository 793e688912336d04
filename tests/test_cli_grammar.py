"""The one command-line grammar: every subcommand's --help spells the shared options the same,
no subcommand takes a positional output, values are refused at parse time naming the flag, and
the old spellings still work with a deprecation note."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import pytest
from workspaces import atcrf

from pipeline.cli import build_parser, main
from pipeline.commands import options
from pipeline.commands.run import choose_executor
from stages.errors import UsageError

INPUT_POSITIONALS = {"root", "path", "file", "target", "query", "log"}  # what positionals may name: inputs only
PRINTS_RESULTS = {
    "simulate cad120",
    "simulate robot",
    "convert cad120",
    "convert rosbag",
    "inspect",
    "init",
    "run",
    "status",
    "gc",
    "report",
    "replay",
    "anticipate",
    "sessions",
    "sql",
}
PRINTS_A_TABLE = {"sessions", "sql"}


def leaves(parser: argparse.ArgumentParser, path: tuple[str, ...] = ()) -> dict[str, argparse.ArgumentParser]:
    """Every runnable subcommand, nested ones included, by its words ("convert cad120")."""
    subs = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    if not subs:
        return {" ".join(path): parser}
    found = {}
    for name, sub in subs[0].choices.items():
        found |= leaves(sub, (*path, name))
    return found


LEAVES = leaves(build_parser())


def visible(parser: argparse.ArgumentParser) -> list[argparse.Action]:
    return [a for a in parser._actions if a.help is not argparse.SUPPRESS]


def test_every_command_is_walked() -> None:
    assert set(LEAVES) == PRINTS_RESULTS


@pytest.mark.parametrize("words", sorted(LEAVES))
def test_help_spells_the_shared_options_the_same(words: str, capsys) -> None:
    with pytest.raises(SystemExit) as exit_info:
        main([*words.split(), "--help"])
    assert exit_info.value.code == 0
    text = " ".join(capsys.readouterr().out.split())  # argparse wraps help lines
    flags = {}
    for action in visible(LEAVES[words]):
        for flag in action.option_strings:
            flags[flag] = action
    for flag, shared in options.HELP.items():
        if flag not in flags:
            continue
        action = flags[flag]
        assert action.help == shared or action.help.startswith(f"{shared}: "), (words, flag, action.help)
        assert action.metavar == options.METAVAR.get(flag), (words, flag)
        assert f"{flag} {action.metavar}" in text if action.metavar else flag in text
        assert " ".join(action.help.split()) in text
    assert "--json" in flags, f"atcrf {words} prints results but has no --json"
    assert ("--format" in flags) == (words in PRINTS_A_TABLE), words
    if "--format" in flags:
        assert tuple(flags["--format"].choices) == ("table", "csv", "json")
    if "--sessions" in flags:
        assert flags["--sessions"].type is None  # a glob, never a count


@pytest.mark.parametrize("words", sorted(LEAVES))
def test_no_positional_output(words: str) -> None:
    for action in visible(LEAVES[words]):
        if not action.option_strings:
            assert action.dest in INPUT_POSITIONALS, f"atcrf {words} takes a positional {action.dest}"


@pytest.mark.parametrize("words", sorted(LEAVES))
def test_hidden_arguments_are_deprecated_spellings(words: str) -> None:
    hidden = [a for a in LEAVES[words]._actions if a.help is argparse.SUPPRESS and a.dest != "help"]
    assert all(isinstance(a, options.Deprecated) for a in hidden), words


def parse(capsys, *argv) -> tuple[argparse.Namespace, str]:
    args = build_parser().parse_args([str(a) for a in argv])
    options.finish(args)
    return args, capsys.readouterr().err


def test_positional_out_is_deprecated_for_out(capsys) -> None:
    args, err = parse(capsys, "simulate", "cad120", "corpus", "--no-depth")
    assert args.out == Path("corpus")
    assert err.strip() == "atcrf: deprecated: the positional OUT of `atcrf simulate cad120`; use --out OUT"
    args, err = parse(capsys, "simulate", "cad120", "--out", "corpus")
    assert args.out == Path("corpus") and err == ""


def test_robot_count_and_bag_format_keep_their_old_spellings(capsys) -> None:
    args, err = parse(capsys, "simulate", "robot", "logs", "--sessions", "3", "--format", "ros2")
    assert (args.out, args.count, args.bag_format) == (Path("logs"), 3, "ros2")
    assert "use --out OUT" in err and "`atcrf simulate robot --sessions`; use --count" in err
    assert "`atcrf simulate robot --format`; use --bag-format" in err
    args, err = parse(capsys, "simulate", "robot", "--out", "logs")
    assert (args.count, args.bag_format, err) == (1, "ros1", "")


def test_init_dir_is_deprecated_for_workspace(capsys) -> None:
    args, err = parse(capsys, "init", "ws", "--simulate")
    assert args.workspace == Path("ws") and "use --workspace DIR" in err
    args, err = parse(capsys, "init", "--simulate", "--workspace", "ws")
    assert args.workspace == Path("ws") and err == ""


def test_old_and_new_spelling_together_is_a_usage_error(capsys) -> None:
    with pytest.raises(SystemExit) as exit_info:
        parse(capsys, "simulate", "cad120", "--out", "a", "b")
    assert exit_info.value.code == 2
    assert "the positional OUT of `atcrf simulate cad120` and --out name the same thing" in capsys.readouterr().err


def test_out_is_required_by_either_spelling(capsys) -> None:
    code, _, err = atcrf(capsys, "simulate", "cad120", "--no-depth")
    assert code == 2 and "atcrf simulate cad120: the following arguments are required: --out" in err


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (("run", "--workspace", "{tmp}/nowhere"), "argument --workspace: {tmp}/nowhere: no such folder"),
        (("status", "--workspace", "{tmp}/a_file"), "argument --workspace: {tmp}/a_file: not a folder"),
        (("init", "--workspace", "{tmp}/a_file", "--simulate"), "argument --workspace: {tmp}/a_file is a file"),
        (("simulate", "robot", "--out", "{tmp}/a_file"), "argument --out: {tmp}/a_file is a file"),
        (("convert", "cad120", "{tmp}", "--out", "{tmp}/a_file"), "argument --out: {tmp}/a_file is a file"),
        (("replay", "x.mcap", "--out", "{tmp}"), "argument --out: {tmp} is a folder"),
        (("replay", "x.mcap", "--depth", "{tmp}/nowhere"), "argument --depth: {tmp}/nowhere: no such folder"),
        (("replay", "x.mcap", "--depth-scale", "0"), "argument --depth-scale: 0 must be > 0"),
        (("convert", "rosbag", "{tmp}", "--out", "o", "--profile", "{tmp}/p.toml"), "argument --profile"),
        (("run", "--jobs", "0"), "argument --jobs: 0 must be > 0"),
        (("simulate", "cad120", "--out", "o", "--jobs", "two"), "argument --jobs: 'two' is not an integer"),
        (("simulate", "robot", "--out", "o", "--count", "0"), "argument --count: 0 must be >= 1"),
        (("simulate", "robot", "--out", "o", "--untidiness", "0.5"), "argument --untidiness: 0.5 must be in [0, 0.5)"),
        (("sessions", "--format", "xml"), "argument --format: invalid choice: 'xml'"),
    ],
)
def test_bad_values_are_usage_errors_naming_the_flag(tmp_path, capsys, argv, message) -> None:
    (tmp_path / "a_file").write_text("")
    with pytest.raises(SystemExit) as exit_info:
        main([a.format(tmp=tmp_path) for a in argv])
    assert exit_info.value.code == 2
    assert message.format(tmp=tmp_path) in capsys.readouterr().err


@pytest.mark.parametrize(
    ("argv", "name"),
    [
        (("inspect", "{tmp}/missing.mcap"), "FILE"),
        (("convert", "rosbag", "{tmp}/missing.bag", "--out", "{tmp}/o"), "PATH"),
        (("convert", "cad120", "{tmp}/missing", "--out", "{tmp}/o"), "ROOT"),
    ],
)
def test_a_missing_data_input_is_bad_input_naming_the_argument(tmp_path, capsys, argv, name) -> None:
    """Exit 1, after the usage errors (a missing --out still exits 2)."""
    code, _, err = atcrf(capsys, *[a.format(tmp=tmp_path) for a in argv])
    missing = argv[1] if argv[0] == "inspect" else argv[2]
    assert code == 1
    assert err.startswith(f"atcrf: {missing.format(tmp=tmp_path)}: no such file or folder (given as {name})")
    assert not (tmp_path / "o").exists()
    if "--out" in argv:
        with pytest.raises(SystemExit) as exit_info:
            main([a.format(tmp=tmp_path) for a in argv[: argv.index("--out")]])
        assert exit_info.value.code == 2


def test_jobs_choose_the_process_pool_and_contradict_serial() -> None:
    assert choose_executor(None, None) == "serial"
    assert choose_executor(None, 1) == "serial"
    assert choose_executor(None, 2) == "process"
    assert choose_executor("dask", 2) == "dask"
    assert choose_executor("serial", 1) == "serial"
    with pytest.raises(UsageError, match="--executor serial .* --jobs 2"):
        choose_executor("serial", 2)


def test_serial_with_two_jobs_exits_2_naming_both_flags(tmp_path, capsys) -> None:
    code, _, err = atcrf(capsys, "run", "--workspace", tmp_path, "--executor", "serial", "--jobs", "2")
    assert code == 2 and "--executor serial" in err and "--jobs 2" in err


def test_json_of_init_gc_and_status_is_one_document(tmp_path, capsys) -> None:
    ws = tmp_path / "ws"
    code, out, _ = atcrf(capsys, "init", "--workspace", ws, "--simulate", "--subjects", "1", "--no-depth", "--json")
    assert code == 0
    doc = json.loads(out)
    assert doc["workspace"] == str(ws.resolve()) and doc["sources"][0]["kind"] == "simulated"
    code, out, _ = atcrf(capsys, "gc", "--workspace", ws, "--dry-run", "--json")
    assert code == 0 and json.loads(out) == {"dry_run": True, "entries": 0, "bytes": 0, "removed": []}
    code, out, _ = atcrf(capsys, "status", "--workspace", ws, "--json")
    assert code == 0 and json.loads(out)["up_to_date"] is False
