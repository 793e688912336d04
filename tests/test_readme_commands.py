"""Every command block of the README runs as written.

The README's ``` blocks are read afresh each time, so the test follows whatever the README says.
In each block, every line starting with `atcrf ` is a command (a quoted argument may continue
on the next lines; `# ...` comments are dropped). It is run as `python -m pipeline.cli ...`, the
blocks in order in one temporary folder, and must exit 0.

Skipped, and listed by `test_readme_lines_are_classified`:
- lines not starting with `atcrf ` (`make demo`, `make test`): not atcrf commands;
- grammar summaries: lines with an optional part `[--flag N]` or alternatives `A | B`
  (`atcrf simulate cad120 OUT [--subjects ...]`, `atcrf init DIR --simulate | --source ...`),
  which say what may be written rather than one command to run.
- lines that join a Dask cluster (`--scheduler ADDRESS`): the cluster section's `dask scheduler`
  and `dask worker` are not run here; tests/test_engine_cluster.py starts such a cluster.

Substituted (SUBSTITUTIONS, whole arguments only): the placeholders of the lines that run, e.g.
DIR, the workspace a command reads, becomes a small simulated workspace that has run once.
A placeholder missing from the table fails the test, naming it.

By default only the fast part runs: every command line parses (the command line's own parser,
after substitution). Running them is `slow` (a small simulated corpus with depth is run).
"""

from __future__ import annotations

import os
import re
import shlex
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest
from conftest import REPO

from pipeline.cli import build_parser

README = REPO / "README.md"
PLACEHOLDER = re.compile(r"^[A-Z][A-Z0-9_]*(\.[a-z]+)?$")  # DIR, SESSION_ID, FILE.rrd
QUOTED = re.compile(r"\"[^\"]*\"|'[^']*'")


@dataclass(frozen=True)
class Line:
    block: int  # 1-based, over the README's ``` blocks
    number: int  # README line number where the command starts
    text: str  # as written, continuation lines joined, the comment dropped
    tokens: tuple[str, ...]  # as the shell splits it
    skip: str | None  # why it is not run, or None


def grammar_summary(text: str) -> bool:
    unquoted = QUOTED.sub("", text)
    return "[" in unquoted or "|" in unquoted


def readme_lines(readme: Path = README) -> list[Line]:
    lines: list[Line] = []
    block = 0
    inside = False
    pending: tuple[int, str] | None = None
    for number, raw in enumerate(readme.read_text().splitlines(), 1):
        if raw.startswith("```"):
            inside = not inside
            block += inside
            continue
        if not inside:
            continue
        if pending is not None:  # a quoted argument continues
            start, text = pending
            pending = None
            raw_joined = f"{text} {raw.strip()}"
            number, raw = start, raw_joined
        try:
            tokens = shlex.split(raw, comments=True)
        except ValueError:  # an unclosed quote: the command goes on on the next line
            pending = (number, raw)
            continue
        if not tokens:
            continue
        text = comment_free(raw).strip()
        if tokens[0] != "atcrf":
            skip = "not an atcrf command"
        elif grammar_summary(text):
            skip = "grammar summary"
        elif "--scheduler" in tokens:
            skip = "needs a running Dask cluster"
        else:
            skip = None
        lines.append(Line(block, number, text, tuple(tokens), skip))
    return lines


def comment_free(raw: str) -> str:
    """The line without its `# ...` comment (a # inside quotes stays)."""
    unquoted = QUOTED.sub(lambda m: "_" * len(m.group()), raw)
    cut = unquoted.find("#")
    return raw if cut < 0 else raw[:cut]


@dataclass
class Corpus:
    """What the placeholders stand for."""

    workspace: Path

    def substitutions(self) -> dict[str, str]:
        return {"DIR": str(self.workspace)}


def argv_of(line: Line, corpus: Corpus) -> list[str]:
    table = corpus.substitutions()
    argv = line.tokens[1:]
    unknown = [t for t in argv if PLACEHOLDER.match(t) and t not in table]
    assert not unknown, (
        f"README.md:{line.number}: placeholder {', '.join(unknown)} has no substitution "
        "(add it to Corpus.substitutions in tests/test_readme_commands.py)"
    )
    return [table.get(t, t) for t in argv]


def to_run() -> list[Line]:
    return [line for line in readme_lines() if line.skip is None]


def test_readme_lines_are_classified() -> None:
    """The extraction on today's README: what runs and what is skipped, and why."""
    lines = readme_lines()
    assert any(line.skip is None for line in lines)
    for line in lines:
        print(f"README.md:{line.number} block {line.block}: {line.skip or 'runs'}: {line.text}")
    multi = [line for line in lines if line.text.startswith('atcrf sql --workspace DIR "select subject, value')]
    assert multi and multi[0].skip is None and "and metric = 'micro_pr'" in multi[0].text  # joined over two lines
    assert all(line.skip == "grammar summary" for line in lines if line.text.startswith("atcrf simulate cad120 OUT"))


def test_readme_grammar_rules(tmp_path) -> None:
    readme = tmp_path / "README.md"
    readme.write_text(
        "text\n```\nmake demo   # a comment\natcrf run --workspace ws   # [--jobs N]\n"
        "atcrf gc --workspace ws [--dry-run]\natcrf sql --workspace ws \"select 'a|b'\n  from t\"  # 2 lines\n"
        "atcrf init DIR --simulate | --source cad120:PATH\n```\n"
    )
    lines = readme_lines(readme)
    assert [(line.number, line.skip) for line in lines] == [
        (3, "not an atcrf command"),
        (4, None),
        (5, "grammar summary"),
        (6, None),
        (8, "grammar summary"),
    ]
    assert lines[1].tokens == ("atcrf", "run", "--workspace", "ws")
    assert lines[3].tokens == ("atcrf", "sql", "--workspace", "ws", "select 'a|b' from t")


def test_every_readme_command_parses(tmp_path, monkeypatch) -> None:
    """Fast: each command that the slow test runs is accepted by the command line's parser (in a
    folder where the workspaces it names exist, as they do when the blocks run in order)."""
    parser = build_parser()
    corpus = Corpus(tmp_path / "dir-ws")
    for folder in ("ws", "dir-ws"):
        (tmp_path / folder).mkdir()
    monkeypatch.chdir(tmp_path)
    for line in to_run():
        try:
            parser.parse_args(argv_of(line, corpus))
        except SystemExit as exc:
            pytest.fail(f"README.md:{line.number}: `{line.text}` does not parse (exit {exc.code})")


@pytest.fixture(scope="module")
def corpus(tmp_path_factory) -> Corpus:
    """A small simulated workspace with depth, run once (what DIR stands for)."""
    from workspaces import simulated_workspace

    ws = tmp_path_factory.mktemp("readme") / "dir-ws"
    return Corpus(simulated_workspace(ws, "1,3", "arranging_objects", max_iterations=5))


@pytest.mark.slow
@pytest.mark.parametrize("block", sorted({line.block for line in to_run()}))
def test_readme_block_runs(block: int, corpus: Corpus, tmp_path) -> None:
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    for line in (line for line in to_run() if line.block == block):
        argv = [sys.executable, "-m", "pipeline.cli", *argv_of(line, corpus)]
        done = subprocess.run(argv, cwd=tmp_path, env=env, capture_output=True, text=True, timeout=900)
        assert done.returncode == 0, f"README.md:{line.number}: `{line.text}` exited {done.returncode}:\n{done.stderr}"
