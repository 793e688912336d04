"""A full disk: recognising it, and saying where and how much space a write needed.

A write that fails for want of space (ENOSPC, or EDQUOT: over a quota) becomes a NoSpaceError
that names the path being written, the bytes it needed (exactly, or at least what had been
written when the disk filled) and the space left on that filesystem, so that a user knows what
to free. Libraries that do not keep the errno (DuckDB says it in its message) are recognised by
the system's text for it. Whoever raises it has already removed its partial output.
"""

from __future__ import annotations

import contextlib
import errno
import os
from collections.abc import Iterator
from pathlib import Path

from stages.errors import AtcrfError

NO_SPACE_ERRNOS = frozenset({errno.ENOSPC, errno.EDQUOT})
NO_SPACE_TEXTS = tuple(os.strerror(e) for e in sorted(NO_SPACE_ERRNOS))


def exception_chain(exc: BaseException | None) -> Iterator[BaseException]:
    """`exc` and the exceptions it was raised from or during."""
    seen: set[int] = set()
    while exc is not None and id(exc) not in seen:
        seen.add(id(exc))
        yield exc
        exc = exc.__cause__ or exc.__context__


def is_no_space(exc: BaseException | None) -> bool:
    """Whether `exc`, or an exception it was raised from or during, is a full disk or quota."""
    return any(
        (isinstance(e, OSError) and e.errno in NO_SPACE_ERRNOS) or any(t in str(e) for t in NO_SPACE_TEXTS)
        for e in exception_chain(exc)
    )


def existing_ancestor(path: Path) -> Path:
    path = Path(path).absolute()
    while not path.exists() and path != path.parent:
        path = path.parent
    return path


def mount_point(path: Path) -> Path:
    """The root of the filesystem `path` (or its nearest existing folder) lives on."""
    path = existing_ancestor(path)
    device = path.stat().st_dev
    while path != path.parent and path.parent.stat().st_dev == device:
        path = path.parent
    return path


def free_bytes(path: Path) -> int:
    """Bytes an unprivileged writer may still use on the filesystem of `path`."""
    st = os.statvfs(existing_ancestor(path))
    return st.f_bavail * st.f_frsize


def size_text(n: int) -> str:
    return f"{n} bytes" if n < 1_000_000 else f"{n} bytes ({n / 1e6:.1f} MB)"


def tree_bytes(root: Path) -> int:
    """Bytes in the regular files below `root` (a file counts itself)."""
    root = Path(root)
    if root.is_file():
        return root.stat().st_size
    total = 0
    for p in root.rglob("*"):
        with contextlib.suppress(OSError):
            total += p.stat().st_size if p.is_file() else 0
    return total


class NoSpaceError(AtcrfError):
    """Writing `path` failed for want of space: it needed `needed` bytes (more, when `at_least`:
    what had been written when the disk filled); `free` bytes were left on `mount`."""

    def __init__(self, path: Path, needed: int, at_least: bool, free: int, mount: Path):
        self.path, self.needed, self.at_least, self.free, self.mount = Path(path), needed, at_least, free, mount
        need = (
            f"more than {size_text(needed)}, what it had written when the disk filled"
            if at_least
            else size_text(needed)
        )
        super().__init__(
            f"no space left on device writing {path}: it needs {need}; {size_text(free)} free on {mount}. "
            "Free some space and run again: what finished is kept"
        )

    @classmethod
    def measured(cls, path: Path, needed: int, at_least: bool = False) -> NoSpaceError:
        """The error for `path`, with the free space of its filesystem as it is now."""
        return cls(path, needed, at_least, free_bytes(path), mount_point(path))


@contextlib.contextmanager
def writing(path: Path, needed: int | None = None, partial: Path | None = None) -> Iterator[None]:
    """Turn a full disk while writing `path` into a NoSpaceError, after removing `partial` (the
    temporary file being written). `needed`: the exact size if known, else what `partial` held."""
    try:
        yield
    except Exception as exc:
        if not is_no_space(exc):
            raise
        written = tree_bytes(partial) if partial is not None and partial.exists() else 0
        error = NoSpaceError.measured(path, written if needed is None else needed, at_least=needed is None)
        if partial is not None:
            Path(partial).unlink(missing_ok=True)
        raise error from exc


def step_output_error(temp: Path, final: Path, exc: BaseException) -> NoSpaceError:
    """The error of a step that filled the disk writing its outputs into `temp` (to become the
    entry `final`): the file it was writing (the one the error names, else the newest), named
    as it would be in the entry, and all it had written as the least it needs (its outputs in
    `temp`, and a partial file already removed)."""
    chain = list(exception_chain(exc))
    inner = next((e for e in chain if isinstance(e, NoSpaceError)), None)
    named = inner.path if inner is not None else None
    named = named or next((Path(e.filename) for e in chain if isinstance(e, OSError) and e.filename), None)
    files = [p for p in temp.rglob("*") if p.is_file()]
    if named is None and files:
        named = max(files, key=lambda p: p.stat().st_mtime_ns)
    path = final / named.relative_to(temp) if named is not None and named.is_relative_to(temp) else named or final
    if inner is None:
        return NoSpaceError.measured(path, tree_bytes(temp), at_least=True)
    return NoSpaceError(path, tree_bytes(temp) + inner.needed, True, inner.free, inner.mount)
