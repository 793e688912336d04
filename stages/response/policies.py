"""Response policies (paper section 8.4): an instruction and the anticipations of the past -> a decision.

- pour (pour or wait): wait when any of the top-k anticipations over `window_s` after the
  instruction involves the cup (its affordance one of `cup_affordances`: reached, moved, drunk
  from, poured into); else pour.
- door (open or keep closed, the paper's fridge): open when the anticipated next sub-activity
  is opening that object (a top-k anticipation over `door_horizon_s` whose next sub-activity is
  `opening` with the door's object `openable`: its first run, the current segment's rest, or the
  one after it, however far ahead that starts) while the person holds an object (a hand within
  the model's contact distance of another object's centroid at the last frame seen) and
  approaches the door (the nearer hand came at least `approach_m` closer to it over the last
  `approach_s`); else keep it closed.
An anticipation method (stages.anticipation.methods: 'atcrf_discrete' as the best available,
'markov' as the baseline) makes the anticipations, online: it sees positions 0..t of the
session, t the last frame stamped at or before the instruction, nothing later. ALWAYS_POUR is the
baseline that ignores anticipation. Before every object has been seen in 3D (nothing to
anticipate from) a policy takes its default: pour, keep closed.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from schemas.vocab import AFFORDANCE_INDEX, AFFORDANCES, JOINT_INDEX, SUB_ACTIVITIES, SUB_ACTIVITY_INDEX
from stages.anticipation.hypotheses import Hypothesis, horizon_frames
from stages.anticipation.models import AnticipationModel
from stages.anticipation.motion import MotionModel
from stages.anticipation.online import all_objects_placed, anticipate_session
from stages.detection.model import DetectionModel
from stages.response.decisions import ACTS, Decision
from stages.response.instructions import instruction_position
from stages.response.truth import CUP_AFFORDANCES, DOOR_AFFORDANCES, affordance_indices, truth_within
from stages.session import Instruction, Session

ALWAYS_POUR = "always_pour"
OPENING, OPENABLE = SUB_ACTIVITY_INDEX["opening"], AFFORDANCE_INDEX["openable"]
HANDS = [JOINT_INDEX["LEFT_HAND"], JOINT_INDEX["RIGHT_HAND"]]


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
    approach_s: float = 1.0  # door: how far back the person's approach is judged
    approach_m: float = 0.05  # door: how much closer the nearer hand must have come over approach_s
    door_horizon_s: float = 10.0  # door: how far ahead the next sub-activity is anticipated

    def affordances(self, kind: str) -> tuple[str, ...]:
        return self.cup_affordances if kind == "pour" else self.door_affordances


def value_runs(values: np.ndarray) -> list[tuple[int, int]]:
    """(value, length) of each maximal run of equal values."""
    starts = np.flatnonzero(np.concatenate([[True], values[1:] != values[:-1]]))
    lengths = np.diff(np.append(starts, len(values)))
    return [(int(values[a]), int(n)) for a, n in zip(starts, lengths)]


def opens_next(h: Hypothesis, column: int) -> bool:
    """Whether the hypothesis' next sub-activity (its first run, the current segment's rest, or
    the one after it) is opening the object in `column`."""
    starts = np.flatnonzero(np.concatenate([[True], h.sub_activity[1:] != h.sub_activity[:-1]]))
    return any(h.sub_activity[a] == OPENING and h.affordance[a, column] == OPENABLE for a in starts[:2])


def hand_distances(session: Session, t: int, column: int) -> np.ndarray:
    """(t + 1,) the nearer hand's distance (metres) to object `column`'s centroid at positions 0..t
    (NaN where either is unknown)."""
    hands = session.joint_positions[: t + 1, HANDS]  # (t + 1, 2, 3)
    target = session.object_centroids[: t + 1, column]  # (t + 1, 3)
    nearer = np.nan_to_num(np.linalg.norm(hands - target[:, None], axis=-1), nan=np.inf).min(axis=1)
    return np.where(np.isfinite(nearer), nearer, np.nan)


def holds_object(session: Session, t: int, door: int, contact_m: float) -> bool:
    """A hand within `contact_m` of some object other than `door` at the last position up to t
    where that distance is known."""
    for column in range(session.n_objects):
        if column == door:
            continue
        d = hand_distances(session, t, column)
        known = np.flatnonzero(np.isfinite(d))
        if len(known) and d[known[-1]] <= contact_m:
            return True
    return False


def approaches(session: Session, t: int, door: int, config: PolicyConfig) -> bool:
    """The nearer hand came at least config.approach_m closer to the door's object from
    config.approach_s before position t to t (the last known distances at or before each)."""
    d = hand_distances(session, t, door)
    known = np.flatnonzero(np.isfinite(d))
    before = known[known <= t - round(config.approach_s * config.rate_hz)]
    return bool(len(before)) and d[before[-1]] - d[known[-1]] >= config.approach_m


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
    motion: MotionModel | None = None,
) -> Decision:
    """The decision of `policy` (an anticipation method or ALWAYS_POUR) at `instruction`, with its
    truth from the per-frame affordances `truth_aff` (N, K; stages.anticipation.truth.frame_truth).
    `motion`: the fold's motion model, which the particle methods (atcrf, full) need."""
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
            horizons_s=(config.window_s if kind == "pour" else config.door_horizon_s,),
            rate_hz=config.rate_hz,
            seed=config.seed,
            at=[t],
            n_hypotheses=config.n_hypotheses,
            motion=motion,
        )
        top = anticipation.top(config.top_k)
        if kind == "pour":
            involving = affordance_indices(config.cup_affordances)
            acts = any(np.isin(h.affordance[:, column], involving).any() for h in top)
        else:
            acts = (
                any(opens_next(h, column) for h in top)
                and holds_object(session, t, column, model.contact_m)
                and approaches(session, t, column, config)
            )
        if acts:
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
