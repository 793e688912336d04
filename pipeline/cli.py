"""The `atcrf` command line.

Each command lives in pipeline/commands/<name>.py with `register(subparsers)`, which adds its
parser and sets `func`, spelling the shared options through pipeline/commands/options.py; modules
import their heavy dependencies inside `func`, so that `atcrf --help` starts fast. Exit codes: 0
success, 1 bad input or a failed step, 2 usage or configuration errors, 141 when the reader of
stdout closed it early.
"""

from __future__ import annotations

import argparse
import importlib
import logging
import os
import signal
import sys

from pipeline.commands.options import finish
from stages.errors import EXIT_USAGE, AtcrfError

COMMANDS = (
    "simulate",
    "convert",
    "inspect",
    "replay",
    "anticipate",
    "init",
    "run",
    "status",
    "sessions",
    "sql",
    "gc",
    "report",
)
EXIT_BROKEN_PIPE = 128 + signal.SIGPIPE  # what a shell reports for a writer killed by SIGPIPE


def version() -> str:
    from importlib.metadata import PackageNotFoundError
    from importlib.metadata import version as dist_version

    try:
        return dist_version("atcrf")
    except PackageNotFoundError:
        return "0+unknown"


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="atcrf",
        description="Detect and anticipate human activities in recorded Kinect and robot logs (ATCRF).",
    )
    parser.add_argument("--version", action="version", version=f"atcrf {version()}")
    parser.add_argument("-v", "--verbose", action="store_true", help="log debugging detail to stderr")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMANDS:
        importlib.import_module(f"pipeline.commands.{name}").register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
        finish(args)  # usage errors first, then data inputs that do not exist
        logging.basicConfig(
            level=logging.DEBUG if args.verbose else logging.WARNING, format="%(levelname)s %(name)s: %(message)s"
        )
        if not getattr(args, "func", None):
            parser.print_help()
            return EXIT_USAGE
        code = int(args.func(args) or 0)
        sys.stdout.flush()  # a closed pipe shows here, not at interpreter exit
        return code
    except AtcrfError as exc:
        print(f"atcrf: {exc}", file=sys.stderr)
        return exc.exit_code
    except KeyboardInterrupt:
        print("atcrf: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # the reader closed stdout (`atcrf inspect --json | head`): stop quietly
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())  # the final flush then goes nowhere
        return EXIT_BROKEN_PIPE


if __name__ == "__main__":
    sys.exit(main())
