"""The command-line grammar shared by every command, written once.

Shared options (each spelled, with its metavar and help, only here): `--workspace DIR` wherever
a workspace is read or made, `--out PATH` for every output, `--json` wherever results are
printed, `--format table|csv|json` where a table is, `--sessions GLOB` wherever sessions are
chosen, `--jobs N` wherever work runs in parallel. A command may add a clause after the shared
help (what its output is, its default), never change the shared part.

Values are checked at parse time, naming the flag: numbers by their argparse type, output paths
and the workspace as usage errors (exit 2); then (`finish`, once argparse is content) a data
input that does not exist as bad input (exit 1, as a file that cannot be read is). Old spellings
stay for one release as hidden aliases that print "deprecated: ..." on stderr.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable
from pathlib import Path

from stages.errors import InputError, UsageError

FORMATS = ("table", "csv", "json")

HELP = {
    "--workspace": "the workspace folder (default: the current folder)",
    "--out": "where to write the output",
    "--json": "print the results as one JSON document on stdout",
    "--format": "how to print the table: table, csv or json (default table)",
    "--sessions": "only the sessions whose id matches GLOB (shell-style, e.g. '05*')",
    "--jobs": "worker processes",
}
METAVAR = {"--workspace": "DIR", "--out": "PATH", "--sessions": "GLOB", "--jobs": "N"}


def shared_help(flag: str, clause: str | None) -> str:
    return f"{HELP[flag]}: {clause}" if clause else HELP[flag]


# --------------------------------------------------------------------------------------------
# Value types: each refuses a bad value with what was expected (argparse names the flag, exit 2)


def int_list(text: str) -> tuple[int, ...]:
    """'1,3,4' -> (1, 3, 4)."""
    try:
        values = tuple(int(t) for t in text.split(",") if t.strip())
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a comma-separated list of integers, e.g. 1,3") from None
    if not values:
        raise argparse.ArgumentTypeError("the list is empty")
    return values


def name_list(text: str) -> tuple[str, ...]:
    """'a, b' -> ('a', 'b')."""
    values = tuple(t.strip() for t in text.split(",") if t.strip())
    if not values:
        raise argparse.ArgumentTypeError("the list is empty")
    return values


def number(kind: type, text: str):
    try:
        return kind(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not {'an integer' if kind is int else 'a number'}") from None


def at_least(kind: type, minimum: float) -> Callable[[str], float]:
    """A number of `kind` (int or float) >= minimum."""

    def parse(text: str):
        value = number(kind, text)
        if value < minimum:
            raise argparse.ArgumentTypeError(f"{text} must be >= {minimum}")
        return value

    return parse


def positive(kind: type) -> Callable[[str], float]:
    """A number of `kind` (int or float) > 0."""

    def parse(text: str):
        value = number(kind, text)
        if not value > 0:
            raise argparse.ArgumentTypeError(f"{text} must be > 0")
        return value

    return parse


def in_range(low: float, high: float) -> Callable[[str], float]:
    """A number in [low, high)."""

    def parse(text: str) -> float:
        value = number(float, text)
        if not low <= value < high:
            raise argparse.ArgumentTypeError(f"{text} must be in [{low:g}, {high:g})")
        return value

    return parse


def folder_to_write(text: str) -> Path:
    """An output folder: created if missing, refused when a file is there."""
    path = Path(text)
    if path.exists() and not path.is_dir():
        raise argparse.ArgumentTypeError(f"{path} is a file (expected a folder to write into)")
    return path


def file_to_write(text: str) -> Path:
    """An output file: refused when a folder is there."""
    path = Path(text)
    if path.is_dir():
        raise argparse.ArgumentTypeError(f"{path} is a folder (expected a file name)")
    return path


def existing_folder(text: str) -> Path:
    path = Path(text)
    if not path.is_dir():
        raise argparse.ArgumentTypeError(f"{path}: {'not a folder' if path.exists() else 'no such folder'}")
    return path


def existing_file(text: str) -> Path:
    path = Path(text)
    if not path.is_file():
        raise argparse.ArgumentTypeError(f"{path}: {'not a file' if path.exists() else 'no such file'}")
    return path


# --------------------------------------------------------------------------------------------
# Shared options


def add_workspace(p: argparse.ArgumentParser, create: bool = False) -> None:
    """`--workspace DIR`: one to read (an existing folder) or, with create, one to make."""
    p.add_argument(
        "--workspace",
        type=folder_to_write if create else existing_folder,
        default=Path("."),
        metavar=METAVAR["--workspace"],
        help=HELP["--workspace"],
    )


def add_out(
    p: argparse.ArgumentParser,
    clause: str,
    folder: bool = True,
    required: bool = True,
    deprecated_positional: str | None = None,
    group=None,
) -> None:
    """`--out PATH`: an output folder (created) or file. `deprecated_positional` names the old
    positional spelling (e.g. OUT), accepted with a note; --out is then checked after parsing."""
    kind = folder_to_write if folder else file_to_write
    (group or p).add_argument(
        "--out",
        type=kind,
        required=required and deprecated_positional is None,
        metavar=METAVAR["--out"],
        help=shared_help("--out", clause),
    )
    if deprecated_positional:
        p.add_argument(
            "deprecated_out",
            nargs="?",
            type=kind,
            action=Deprecated,
            replaces="out",
            spelling=f"the positional {deprecated_positional} of `{p.prog}`",
            replacement=f"--out {deprecated_positional}",
            metavar=deprecated_positional,
        )
        if required:
            require(p, "out", "--out")


def add_data_input(p: argparse.ArgumentParser, name: str, expected: str, help: str) -> None:
    """The positional NAME: a recording or dataset to read. One that does not exist is bad input
    (exit 1, like one that cannot be read), checked by `finish` once usage errors had their say."""
    dest = name.lower()
    p.add_argument(dest, type=Path, metavar=name, help=help)
    p.set_defaults(data_inputs=(*(p.get_default("data_inputs") or ()), (dest, name, expected)))


def add_json(p: argparse.ArgumentParser) -> None:
    p.add_argument("--json", action="store_true", help=HELP["--json"])


def add_format(p: argparse.ArgumentParser) -> None:
    """`--format table|csv|json` and `--json` (the same as --format json)."""
    p.add_argument("--format", choices=FORMATS, default="table", help=HELP["--format"])
    add_json(p)


def table_format(args: argparse.Namespace) -> str:
    return "json" if args.json else args.format


def add_sessions(p: argparse.ArgumentParser, clause: str | None = None) -> None:
    p.add_argument("--sessions", metavar=METAVAR["--sessions"], help=shared_help("--sessions", clause))


def add_jobs(p: argparse.ArgumentParser, clause: str, default: int | None = 1) -> None:
    p.add_argument(
        "--jobs", type=positive(int), default=default, metavar=METAVAR["--jobs"], help=shared_help("--jobs", clause)
    )


# --------------------------------------------------------------------------------------------
# Old spellings


class Deprecated(argparse.Action):
    """An old spelling kept for one release: stores into `replaces` with a note on stderr, and
    refuses to stand beside the new spelling."""

    def __init__(self, option_strings, dest, replaces: str, spelling: str, replacement: str, **kwargs):
        super().__init__(option_strings, dest, help=argparse.SUPPRESS, **kwargs)
        self.replaces = replaces
        self.spelling = spelling
        self.replacement = replacement

    def __call__(self, parser, namespace, values, option_string=None):
        if values is None:  # an optional positional that was not given
            return
        current = getattr(namespace, self.replaces, None)
        if current is not None and current != parser.get_default(self.replaces):
            parser.error(f"{self.spelling} and {self.replacement.split()[0]} name the same thing: give only the latter")
        print(f"atcrf: deprecated: {self.spelling}; use {self.replacement}", file=sys.stderr)
        setattr(namespace, self.replaces, values)


def deprecated_option(p: argparse.ArgumentParser, old: str, new: str, dest: str, **kwargs) -> None:
    """Accept `old` (a hidden flag) for `new`."""
    p.add_argument(
        old,
        dest=f"deprecated_{dest}",
        action=Deprecated,
        replaces=dest,
        spelling=f"`{p.prog} {old}`",
        replacement=new,
        **kwargs,
    )


def require(p: argparse.ArgumentParser, dest: str, flag: str) -> None:
    """`flag` must be given (by its own or a deprecated spelling); checked by `finish`."""
    p.set_defaults(required_options=(*(p.get_default("required_options") or ()), (dest, flag, p.prog)))


def finish(args: argparse.Namespace) -> None:
    """After parsing: the options that a deprecated spelling may stand in for must be there (a
    usage error), then the data inputs must exist (bad input)."""
    for dest, flag, prog in getattr(args, "required_options", None) or ():
        if getattr(args, dest) is None:
            raise UsageError(f"{prog}: the following arguments are required: {flag}")
    for dest, name, expected in getattr(args, "data_inputs", None) or ():
        path = getattr(args, dest)
        if not path.exists():
            raise InputError(path, None, f"no such file or folder (given as {name})", expected)
