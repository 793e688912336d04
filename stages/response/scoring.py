"""Scoring decisions the way the paper scored its PR2 (section 8.4), per instruction kind and policy.

- success_rate: decisions that were right (waited while the cup was used, poured while it was
  not; opened when the person came to the door, kept it closed when not);
- false_negative_rate: acted on a use that did not happen (waited, but the cup was not touched;
  opened, but nobody came), the paper's "false negatives";
- false_positive_rate: did not act although the use happened (poured while the cup was in use;
  kept the door closed as the person came);
each over all of the kind's decisions. For the door also opened_in_time_rate (of the
instructions the person reached the door after, within the window: the share opened) and
median_lead_time_s (over those opened: seconds from the decision to the person's arrival).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from stages.response.decisions import Decision

TASK = "response"


def response_metrics(decisions: Sequence[Decision], rate_hz: float) -> list[dict]:
    """One row per (kind, policy, metric): method = policy, target = kind, value and n."""
    rows: list[dict] = []
    groups: dict[tuple[str, str], list[Decision]] = {}
    for d in decisions:
        groups.setdefault((d.kind, d.policy), []).append(d)
    for (kind, policy), group in sorted(groups.items()):
        n = len(group)
        acted = np.array([d.acted for d in group])
        truth = np.array([d.truth for d in group])
        correct = np.array([d.correct for d in group])
        values = {
            "success_rate": (correct.mean(), n),
            "false_negative_rate": ((acted & ~truth).mean(), n),
            "false_positive_rate": ((~acted & truth).mean(), n),
        }
        if kind == "door":
            came = int(truth.sum())
            leads = [d.lead_s(rate_hz) for d in group if d.acted and d.truth]
            values["opened_in_time_rate"] = ((acted & truth).sum() / came if came else float("nan"), came)
            values["median_lead_time_s"] = (float(np.median(leads)) if leads else float("nan"), len(leads))
        for metric, (value, count) in values.items():
            rows.append({"method": policy, "target": kind, "metric": metric, "value": float(value), "n": int(count)})
    return rows
