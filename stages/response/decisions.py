"""A response decision and what acting on an anticipation means per instruction kind (no heavy imports:
the scoring step reads decisions back without the anticipation machinery)."""

from __future__ import annotations

from dataclasses import dataclass

ACTS = {"pour": ("wait", "pour"), "door": ("open", "keep_closed")}  # kind -> (acting on the anticipation, default)


@dataclass(frozen=True)
class Decision:
    session_id: str
    stamp_ns: int
    kind: str
    policy: str
    decision: str
    object_id: int
    observed_until: int  # -1: the instruction came before the session's first frame
    window_s: float
    anticipations: tuple[str, ...]  # the top-k it rested on, best first (describe_hypothesis)
    truth: bool  # the object was used (pour) / reached (door) within the window
    first_use: int  # the first position it was, -1 when not
    correct: bool

    @property
    def acted(self) -> bool:
        """Waited (pour) or opened (door): acted on an anticipated use."""
        return self.decision == ACTS[self.kind][0]

    def lead_s(self, rate_hz: float) -> float:
        """Seconds from the decision to the use it anticipated (NaN unless acted on a true use)."""
        if not (self.acted and self.truth):
            return float("nan")
        return (self.first_use - self.observed_until) / rate_hz
