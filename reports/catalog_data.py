"""Rows from the workspace catalog (DuckDB), and the facts a report states about its data."""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Any

from catalog.queries import IN_CROSS_VALIDATION


def query_rows(con, sql: str, params: Sequence[Any] = ()) -> list[dict[str, Any]]:
    """The answer of `sql` as one dict per row, keyed by column name."""
    cursor = con.execute(sql, list(params))
    names = [d[0] for d in cursor.description]
    return [dict(zip(names, row)) for row in cursor.fetchall()]


def ordered(values: Iterable[str], preferred: Sequence[str]) -> list[str]:
    """Distinct values, those of `preferred` first in its order, any others after, sorted."""
    present = set(values)
    rank = {v: i for i, v in enumerate(preferred)}
    return sorted(present, key=lambda v: (rank.get(v, len(rank)), v))


@dataclass(frozen=True)
class DataFacts:
    """What the results were computed from: the report's header and its "simulated" labels."""

    sessions: int
    simulated_sessions: int
    folds: tuple[str, ...]  # held-out subjects with detection metrics
    run_id: int | None  # the run that last refreshed the metrics

    @property
    def simulated(self) -> bool:
        return self.sessions > 0 and self.simulated_sessions == self.sessions

    @property
    def partly_simulated(self) -> bool:
        return 0 < self.simulated_sessions < self.sessions

    def figure_note(self) -> str:
        """The line every figure carries under its title about its data ("" for recorded data)."""
        if self.simulated:
            return "simulated data"
        if self.partly_simulated:
            return f"partly simulated data ({self.simulated_sessions} of {self.sessions} sessions)"
        return ""

    def ours_label(self) -> str:
        """How rows of our figures are labelled in the tables."""
        if self.simulated:
            return "ours (simulated)"
        if self.partly_simulated:
            return f"ours (partly simulated: {self.simulated_sessions} of {self.sessions} sessions)"
        return "ours"


def data_facts(con) -> DataFacts:
    sessions = query_rows(con, "select count(*) as n, count(*) filter (where simulated) as simulated from sessions")[0]
    folds = query_rows(
        con, f"select distinct fold from metrics where task = 'detection' and {IN_CROSS_VALIDATION} order by fold"
    )
    run = query_rows(con, "select max(run_id) as run_id from metrics")[0]
    return DataFacts(
        int(sessions["n"]), int(sessions["simulated"]), tuple(str(r["fold"]) for r in folds), run["run_id"]
    )


def has_relation(con, name: str) -> bool:
    """Whether the catalog has a table or view of that name (older catalogs lack the newer ones)."""
    return bool(query_rows(con, "select 1 from information_schema.tables where table_name = ?", (name,)))


def has_rows(con, name: str) -> bool:
    """Whether the catalog has that table or view and it holds a row (views over no files are empty)."""
    return has_relation(con, name) and bool(query_rows(con, f"select 1 from {name} limit 1"))
