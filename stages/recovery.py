"""What reading a damaged recording kept and lost, and the refusal `--strict` gives instead.

A recorder that dies mid-write leaves a file without its index or summary, or with a last chunk
cut short; the readers of stages.salvage read such a file as far as it is valid and say
so with a Recovery. The Recovery travels with the session: its notes, SessionInfo's recovered,
dropped_messages and lost_seconds, the session MCAP's `atcrf` metadata record and the catalog's
`sessions` table.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from stages.errors import InputError


class DamagedInput(InputError):
    """A recording that is damaged, refused because the caller asked for complete input only."""

    def __init__(self, path: Path | str, damage: str):
        super().__init__(
            path, None, f"damaged: {damage}", "a complete recording; without --strict its intact part is read"
        )


RECOVERED = "recovered from damage"  # in every Recovery line, so a session's notes show which one it is


def recovery_notes(notes: tuple[str, ...] | list[str]) -> list[str]:
    """The Recovery lines among a session's notes."""
    return [n for n in notes if f": {RECOVERED} (" in n]


@dataclass(frozen=True)
class Recovery:
    """A damaged recording read as far as valid: what was found, kept and lost.

    dropped_messages and lost_seconds are exact when an intact index or metadata says what the
    whole recording held; otherwise (estimated) they are scaled from the bytes lost at the rate
    of what was read, or None when nothing was read to scale from.
    """

    path: str
    damage: str
    messages_read: int
    dropped_messages: int | None
    dropped_bytes: int
    lost_seconds: float | None
    estimated: bool = False

    def line(self) -> str:
        """The one line printed on stderr and kept in the session's notes."""
        about = "about " if self.estimated else ""
        dropped = "an unknown number of" if self.dropped_messages is None else f"{about}{self.dropped_messages}"
        lost = "an unknown time" if self.lost_seconds is None else f"{about}{self.lost_seconds:.3f} s"
        return (
            f"{self.path}: {RECOVERED} ({self.damage}): read {self.messages_read} messages, "
            f"dropped {dropped} messages ({self.dropped_bytes} bytes), lost {lost} at the end"
        )


def estimate(path: Path, damage: str, read: int, span_ns: int, kept_bytes: int, dropped_bytes: int) -> Recovery:
    """A Recovery whose losses are scaled from the bytes lost (no index says what was there)."""
    if read == 0 or kept_bytes <= 0:
        return Recovery(str(path), damage, read, None, dropped_bytes, None)
    share = dropped_bytes / kept_bytes
    return Recovery(
        str(path), damage, read, int(round(read * share)), dropped_bytes, span_ns / 1e9 * share, estimated=True
    )
