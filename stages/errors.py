"""Exception types atcrf reports as one line, and the exit code each gives on the command line.

Bad input names the file, the place in it and what was expected. Stages, the engine and the
command line all raise these, so they live below all of them.
"""

from __future__ import annotations

from pathlib import Path

EXIT_OK = 0
EXIT_INPUT = 1  # bad input or a failed step
EXIT_USAGE = 2  # bad command-line use or configuration


class AtcrfError(Exception):
    """Base of every error atcrf reports to a user as one line, without a traceback.

    str() joins a message of several lines (a YAML or TOML parser's, quoted in it) into one.
    """

    exit_code = EXIT_INPUT

    def __str__(self) -> str:
        return " ".join(line.strip() for line in super().__str__().splitlines() if line.strip())


class UsageError(AtcrfError):
    """Bad command-line use or configuration (a flag, atcrf.toml, a source spec)."""

    exit_code = EXIT_USAGE


class InputError(AtcrfError):
    """A source file is not what it should be.

    `place` is a line number, a message index or a field name; `expected` says what would have
    been valid. str() is the one-line message the command line prints.
    """

    def __init__(self, path: Path | str, place: str | int | None, problem: str, expected: str | None = None):
        self.path = Path(path)
        self.place = place
        self.problem = problem
        self.expected = expected
        where = f"{self.path}" if place is None else f"{self.path}:{place}"
        text = f"{where}: {problem}"
        if expected:
            text += f" (expected {expected})"
        super().__init__(text)


class MissingInputError(AtcrfError):
    """A step needs data the session does not have (e.g. 3D object positions without depth)."""
