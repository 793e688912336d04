"""A spread subset of an ordered collection, for the steps that tune on some training sessions."""

from __future__ import annotations

from collections.abc import Sequence


def evenly_spaced(items: Sequence, count: int) -> list:
    """`count` items spread over `items` (all of them when there are fewer)."""
    if count >= len(items):
        return list(items)
    step = len(items) / count
    return [items[int(i * step)] for i in range(count)]
