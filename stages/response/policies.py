"""Response policies (paper section 8.4): an instruction and the anticipations of the past -> a decision.

- pour (pour or wait): wait when any of the top-k anticipations over `window_s` after the
  instruction involves the cup (its affordance one of `cup_affordances`: reached, moved, drunk
  from, poured into); else pour.
- door (open or keep closed): open when any of the top-k anticipations over `window_s` has the
  door's object reached or opened (`door_affordances`); else keep it closed.
An anticipation method (stages.anticipation.methods: 'atcrf_discrete' as the best available,
'markov' as the baseline) makes the anticipations, online: it sees positions 0..t of the
session, t the last frame stamped at or before the instruction, nothing later. ALWAYS_POUR is the
baseline that ignores anticipation. Before every object has been seen in 3D (nothing to
anticipate from) a policy takes its default: pour, keep closed.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from schemas.vocab import AFFORDANCES, SUB_ACTIVITIES
from stages.anticipation.hypotheses import Hypothesis, horizon_frames
from stages.anticipation.models import AnticipationModel
from stages.anticipation.online import all_objects_placed, anticipate_session
from stages.detection.model import DetectionModel
from stages.response.decisions import ACTS, Decision
from stages.response.instructions import instruction_position
from stages.response.truth import CUP_AFFORDANCES, DOOR_AFFORDANCES, affordance_indices, truth_within
from stages.session import Instruction, Session

ALWAYS_POUR = "always_pour"


@dataclass(frozen=True)
class PolicyConfig:
    window_s: float = 3.0
    cup_affordances: tuple[str, ...] = CUP_AFFORDANCES
    door_affordances: tuple[str, ...] = DOOR_AFFORDANCES
    top_k: int = 3
    segmentation: str = "heuristic"  # how the past is segmented: a robot has no ground truth
    n_hypotheses: int = 10
    seed: int = 0
    rate_hz: float = 14.0

    def affordances(self, kind: str) -> tuple[str, ...]:
        return self.cup_affordances if kind == "pour" else self.door_affordances


def value_runs(values: np.ndarray) -> list[tuple[int, int]]:
    """(value, length) of each maximal run of equal values."""
    starts = np.flatnonzero(np.concatenate([[True], values[1:] != values[:-1]]))
    lengths = np.diff(np.append(starts, len(values)))
    return [(int(values[a]), int(n)) for a, n in zip(starts, lengths)]


def describe_hypothesis(h: Hypothesis, column: int | None, object_type: str) -> str:
    """e.g. '0.412 reaching(14)>moving(28); cup: reachable(14)>movable(28)'."""
    subs = ">".join(f"{SUB_ACTIVITIES[v]}({n})" for v, n in value_runs(h.sub_activity))
    if column is None:
        return f"{h.weight:.3f} {subs}"
    affs = ">".join(f"{AFFORDANCES[v]}({n})" for v, n in value_runs(h.affordance[:, column]))
    return f"{h.weight:.3f} {subs}; {object_type}: {affs}"


def decide(
    session: Session,
    instruction: Instruction,
    policy: str,
    detection: DetectionModel | None,
    model: AnticipationModel | None,
    config: PolicyConfig,
    truth_aff: np.ndarray,
) -> Decision:
    """The decision of `policy` (an anticipation method or ALWAYS_POUR) at `instruction`, with its
    truth from the per-frame affordances `truth_aff` (N, K; stages.anticipation.truth.frame_truth)."""
    kind = instruction.kind
    act, default = ACTS[kind]
    if policy == ALWAYS_POUR and kind != "pour":
        raise ValueError(f"policy {ALWAYS_POUR} decides pour instructions only, not {kind!r}")
    t = instruction_position(session, instruction.stamp_ns)
    ids = list(session.info.object_ids)
    column = ids.index(instruction.object_id) if instruction.object_id in ids else None
    object_type = session.info.object_types[column] if column is not None else ""
    n_future = horizon_frames(config.window_s, config.rate_hz)
    decision = default
    rested_on: tuple[str, ...] = ()
    if policy != ALWAYS_POUR and column is not None and t >= max(all_objects_placed(session), 1):
        if detection is None or model is None:
            raise ValueError(f"policy {policy} needs the fold's detection and anticipation models")
        (anticipation,) = anticipate_session(
            session,
            detection,
            model,
            policy,
            config.segmentation,
            horizons_s=(config.window_s,),
            rate_hz=config.rate_hz,
            seed=config.seed,
            at=[t],
            n_hypotheses=config.n_hypotheses,
        )
        top = anticipation.top(config.top_k)
        involving = affordance_indices(config.affordances(kind))
        if any(np.isin(h.affordance[:, column], involving).any() for h in top):
            decision = act
        rested_on = tuple(describe_hypothesis(h, column, object_type) for h in top)
    truth = truth_within(truth_aff, column, t, n_future, config.affordances(kind)) if t >= 0 else None
    used = truth is not None and truth.used
    return Decision(
        session_id=session.info.session_id,
        stamp_ns=instruction.stamp_ns,
        kind=kind,
        policy=policy,
        decision=decision,
        object_id=instruction.object_id,
        observed_until=t,
        window_s=config.window_s,
        anticipations=rested_on,
        truth=used,
        first_use=truth.first_position if truth is not None else -1,
        correct=(decision == act) == used,
    )
