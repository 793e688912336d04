"""The "Reactive response" section (paper section 8.4): per instruction kind and policy, the
success rate, false negatives (acted on a use that did not happen) and false positives (did not
act although it happened) over all of the kind's decisions, and for the door the share opened
in time and the median lead; the paper's PR2 figures (reports.paper_values ROBOT_EXPERIMENT)
beside our pour row. From the metrics rows of task 'response' (the evaluate_response step)."""

from __future__ import annotations

import math

from reports.catalog_data import DataFacts, has_rows, ordered, query_rows
from reports.comparison import header_lines, markdown_row
from reports.paper_values import ROBOT_EXPERIMENT

POLICIES = ("full", "atcrf", "atcrf_discrete", "markov", "always_pour")
POLICY_NAMES = {
    "full": "ATCRF particles (full)",
    "atcrf": "ATCRF particles",
    "atcrf_discrete": "ATCRF-discrete",
    "markov": "Markov (baseline)",
    "always_pour": "always pour (baseline)",
}
KINDS = ("pour", "door")
COLUMNS = ("decisions", "success", "false negatives", "false positives", "door opened in time", "median lead (s)")
METRICS_SQL = (
    "select target as kind, method as policy, metric, value, n from metrics where task = 'response' order by all"
)


def percent(value: float | None) -> str:
    return "–" if value is None or math.isnan(value) else f"{100 * value:.1f}"


def response_markdown(con, facts: DataFacts) -> str | None:
    """The section's table and what it shows, or None without response metrics."""
    if not has_rows(con, "metrics"):
        return None
    found: dict[tuple[str, str], dict[str, tuple[float, int]]] = {}
    for r in query_rows(con, METRICS_SQL):
        found.setdefault((r["kind"], r["policy"]), {})[r["metric"]] = (r["value"], r["n"])
    if not found:
        return None
    lines = header_lines(["kind", "policy", "figures"], COLUMNS)
    robot = ROBOT_EXPERIMENT
    for kind in ordered({k for k, _ in found}, KINDS):
        for policy in ordered({p for k, p in found if k == kind}, POLICIES):
            got = found[(kind, policy)]
            n = got["success_rate"][1]
            lead = got.get("median_lead_time_s", (math.nan, 0))[0]
            door = [percent(got["opened_in_time_rate"][0]) if "opened_in_time_rate" in got else "–"]
            lines.append(
                markdown_row(
                    [
                        kind,
                        POLICY_NAMES.get(policy, policy),
                        facts.ours_label(),
                        str(n),
                        *(percent(got[m][0]) for m in ("success_rate", "false_negative_rate", "false_positive_rate")),
                        *door,
                        "–" if math.isnan(lead) else f"{lead:.2f}",
                    ]
                )
            )
        if kind == "pour":
            false_positives = robot.failures - robot.false_negatives
            lines.append(
                markdown_row(
                    [
                        kind,
                        "ATCRF on the PR2",
                        "published",
                        str(robot.decisions),
                        f"{robot.success_percent:.1f}",
                        f"{100 * robot.false_negatives / robot.decisions:.1f}",
                        f"{100 * false_positives / robot.decisions:.1f}",
                        "–",
                        "–",
                    ]
                )
            )
    return (
        "\n".join(lines)
        + "\n\nPercent of each kind's decisions. Pour: wait (do not pour) when a top-3 anticipation over the "
        "window after the instruction involves the cup; a false negative waited although the cup was not "
        "touched, a false positive poured while it was in use. Door: open when the anticipated next "
        "sub-activity is opening it while the person holds an object and approaches; opened in time is the "
        "share of the person's arrivals within the window that the robot opened for, the lead the seconds "
        "from the decision to the arrival. The paper's door scenario was shown, not scored; its pour figures: "
        f"{robot.failures} failures of {robot.decisions}, {robot.false_negatives} of them false negatives "
        f"({robot.source}).\n"
    )
