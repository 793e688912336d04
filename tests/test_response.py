"""Reactive response (stages.response): instructions on /instructions from both bag formats into
the session MCAP,
the scenarios' tasks, truth and scoring by known values, and the online discipline of a policy:
its decision at an instruction is the same when nothing after the instruction's stamp exists."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from mcap.reader import make_reader

from schemas.vocab import AFFORDANCE_INDEX, JOINT_INDEX, SUB_ACTIVITY_INDEX
from stages.anticipation.hypotheses import Hypothesis
from stages.anticipation.observe import truncate_session
from stages.anticipation.truth import frame_truth
from stages.errors import InputError
from stages.ingest.robot_bag_writer import Instruction, Untidiness, write_robot_bag
from stages.ingest.robot_scenarios import POUR_TASKS, door_reach, scenario_instructions, scenario_tasks
from stages.ingest.rosbag import convert_rosbag, read_rosbag
from stages.ingest.simulate import SimulationConfig, simulate_video
from stages.resample import resample_session
from stages.response.decisions import Decision
from stages.response.instructions import instruction_position
from stages.response.policies import (
    ALWAYS_POUR,
    PolicyConfig,
    approaches,
    decide,
    hand_distances,
    holds_object,
    opens_next,
)
from stages.response.scoring import response_metrics
from stages.response.truth import truth_within
from stages.session import Session, empty_object_arrays
from stages.session_mcap import read_session_mcap
from tests.anticipation_data import fold_models, simulated_session
from tests.robot_sessions import session_at
from tests.rosbag_data import START_NS, recording


@pytest.mark.parametrize("fmt", ["ros1", "ros2"])
def test_instructions_carried_from_both_bag_formats_into_the_session_mcap(tmp_path, fmt):
    given = (Instruction(START_NS + 2_000_000_000, "pour", 1), Instruction(START_NS + 5_500_000_000, "door", 0))
    path = tmp_path / ("log.bag" if fmt == "ros1" else "log")
    write_robot_bag(path, replace(recording(), instructions=given), fmt)
    out, session, _ = convert_rosbag(path, tmp_path / "out")
    assert session.instructions == given
    back = read_session_mcap(out)
    assert back.instructions == given and resample_session(back, 14.0).instructions == given
    with open(out, "rb") as stream:  # in time order among the frames, each after the last frame before it
        log_times = [(c.topic, msg.log_time) for _, c, msg in make_reader(stream).iter_messages(log_time_order=False)]
    assert [t for _, t in log_times] == sorted(t for _, t in log_times)
    assert [t for topic, t in log_times if topic == "/instructions"] == [i.stamp_ns for i in given]


def test_an_instruction_after_a_header_clock_jump_is_moved_back_with_the_frames(tmp_path):
    """The skeleton's header clock jumps 2 s three quarters through: the converted instruction
    keeps its place among the frames."""
    rec = recording(n=240)
    late = Instruction(int(rec.stamps_ns[200]) + 1_000, "pour", 1)
    early = Instruction(int(rec.stamps_ns[50]) + 1_000, "pour", 1)
    path = tmp_path / "log.bag"
    write_robot_bag(path, replace(rec, instructions=(early, late)), untidiness=Untidiness(clock_jump_s=2.0))
    session, report = read_rosbag(path)
    assert report.clock_jumps and session.instructions == (early, late)
    assert [instruction_position(session, i.stamp_ns) for i in session.instructions] == [50, 200]


def test_a_log_without_instructions_has_none_and_an_unknown_kind_is_refused(tmp_path):
    path = tmp_path / "log.bag"
    write_robot_bag(path, recording())
    out, session, _ = convert_rosbag(path, tmp_path / "out")
    assert session.instructions == () and read_session_mcap(out).instructions == ()
    with open(out, "rb") as stream:
        assert "/instructions" not in {c.topic for c in make_reader(stream).get_summary().channels.values()}
    write_robot_bag(path, replace(recording(), instructions=(Instruction(START_NS + 10**9, "sing", 0),)))
    with pytest.raises(InputError, match=r"message \d+ on /instructions: unknown kind 'sing'"):
        read_rosbag(path)


def test_scenario_tasks_half_with_the_cup_and_mixed_alternating():
    pour = scenario_tasks("pour", 10)
    assert [k for k, _ in pour] == ["pour"] * 10 and [a for _, a in pour] == list(POUR_TASKS)
    assert sum(a in ("having_meal", "taking_medicine") for _, a in pour) == 5
    assert [k for k, _ in scenario_tasks("mixed", 4)] == ["pour", "door", "pour", "door"]
    with pytest.raises(ValueError, match="unknown scenario 'walk'"):
        scenario_tasks("walk", 1)


def test_pour_instructions_four_per_task_inside_the_log_and_about_the_cup():
    rec = recording(n=300)
    chosen = scenario_instructions(rec, "pour", np.random.default_rng(0))
    assert len(chosen) == 4 and all(i.kind == "pour" and i.object_id == 1 for i in chosen)
    stamps = [i.stamp_ns for i in chosen]
    assert (
        stamps == sorted(stamps) and rec.stamps_ns[0] + 10**9 <= stamps[0] and stamps[-1] <= rec.stamps_ns[-1] - 10**9
    )


def test_truth_within_the_window_and_door_reaches():
    aff = frame_truth(recording().ground_truth, np.arange(1, 241), 2)[1]  # cup reachable 0..119, movable 120..
    assert truth_within(aff, 0, 10, 5, ("movable",)).used is False
    assert truth_within(aff, 0, 115, 10, ("movable",)).first_position == 120
    assert truth_within(aff, None, 115, 10, ("movable",)).used is False
    assert truth_within(aff, 1, 0, 240, ("reachable",)).used is False  # the bowl stays stationary
    assert door_reach(recording().ground_truth, (1, 2), 1) == 0  # the cup "reached" in frame 1
    assert door_reach(recording().ground_truth, (1, 2), 2) is None and door_reach(None, (1, 2), 1) is None


def decision(kind: str, policy: str, decided: str, truth: bool, t: int = 10, first_use: int = -1) -> Decision:
    acted = decided in ("wait", "open")
    return Decision("s", 0, kind, policy, decided, 1, t, 3.0, (), truth, first_use, acted == truth)


def test_scores_by_known_values():
    decisions = [
        decision("pour", "markov", "wait", True),
        decision("pour", "markov", "wait", False),  # a false negative: waited, cup not touched
        decision("pour", "markov", "pour", True),  # a false positive: poured while in use
        decision("pour", "markov", "pour", False),
        decision("door", "markov", "open", True, t=10, first_use=24),
        decision("door", "markov", "open", True, t=10, first_use=52),
        decision("door", "markov", "keep_closed", True),
        decision("door", "markov", "keep_closed", False),
    ]
    got = {(r["target"], r["metric"]): (r["value"], r["n"]) for r in response_metrics(decisions, 14.0)}
    assert got[("pour", "success_rate")] == (0.5, 4)
    assert got[("pour", "false_negative_rate")] == (0.25, 4)
    assert got[("pour", "false_positive_rate")] == (0.25, 4)
    assert got[("door", "success_rate")] == (0.75, 4)
    assert got[("door", "opened_in_time_rate")] == (pytest.approx(2 / 3), 3)
    assert got[("door", "median_lead_time_s")] == (pytest.approx(2.0), 2)  # leads of 1 s and 3 s


def test_the_decision_is_unchanged_when_nothing_after_the_instruction_exists():
    """The session as converted from a log cut at the instruction's stamp decides the same."""
    detection, model = fold_models()
    session = simulated_session(5, "having_meal")
    _, aff = frame_truth(session.ground_truth, session.frames, session.n_objects)
    config = PolicyConfig(segmentation="heuristic")
    decided = []
    for t in (60, 110, 170):
        instruction = Instruction(int(session.stamps_ns[t]) + 1_000, "pour", 1)
        assert instruction_position(session, instruction.stamp_ns) == t
        for policy in ("atcrf_discrete", "markov"):
            whole = decide(session, instruction, policy, detection, model, config, aff)
            cut = decide(truncate_session(session, t + 1), instruction, policy, detection, model, config, aff)
            assert whole == cut and len(whole.anticipations) == 3
            decided.append(whole.decision)
    assert decide(session, instruction, ALWAYS_POUR, None, None, config, aff).decision == "pour"
    assert set(decided) <= {"pour", "wait"}


def door_session(hand_speed_m_s: float, carried: bool) -> Session:
    """14 Hz, 4 s: the right hand moves towards a microwave 1 m ahead at `hand_speed_m_s`, a
    bowl in it (`carried`) or left 0.5 m away on the table."""
    session = session_at(14.0, duration_s=4.0)
    n = session.n_frames
    hand = np.array([2.0, 0.0, 1.0]) + np.arange(n)[:, None] / 14.0 * [hand_speed_m_s, 0.0, 0.0]
    session.joint_positions[:, JOINT_INDEX["RIGHT_HAND"]] = hand
    session.joint_positions[:, JOINT_INDEX["LEFT_HAND"]] = [2.2, 0.6, 0.7]  # at rest, away from everything
    objects = empty_object_arrays(n, 2)
    objects["object_centroids"][:, 0] = hand + [0.05, 0.0, 0.0] if carried else [2.0, 0.5, 1.0]
    objects["object_centroids"][:, 1] = [3.0, 0.0, 1.0]
    info = replace(session.info, object_ids=(1, 2), object_types=("bowl", "microwave"))
    arrays = {k: v for k, v in session.frame_arrays(np.arange(n)).items() if not k.startswith("object_")}
    return Session(
        info=info, frames=session.frames, stamps_ns=session.stamps_ns, ground_truth=None, **arrays, **objects
    )


def test_the_door_rule_needs_an_object_in_the_hand_and_an_approach():
    config = PolicyConfig()  # approach: 5 cm over the last 1 s
    carrying = door_session(0.2, carried=True)
    assert holds_object(carrying, 40, 1, 0.15) and approaches(carrying, 40, 1, config)
    assert not approaches(carrying, 10, 1, config)  # less than 1 s seen: no approach judged yet
    empty = door_session(0.2, carried=False)
    assert not holds_object(empty, 40, 1, 0.15) and approaches(empty, 40, 1, config)
    standing = door_session(0.03, carried=True)  # 3 cm in the last second: not approaching
    assert holds_object(standing, 40, 1, 0.15) and not approaches(standing, 40, 1, config)
    assert hand_distances(carrying, 40, 1)[-1] == pytest.approx(1.0 - 40 / 14.0 * 0.2)


def hypothesis(subs: list[tuple[str, int]], door_affordance: dict[str, str]) -> Hypothesis:
    sub = np.concatenate([[SUB_ACTIVITY_INDEX[s]] * n for s, n in subs])
    door = np.concatenate([[AFFORDANCE_INDEX[door_affordance.get(s, "stationary")]] * n for s, n in subs])
    return Hypothesis(1.0, sub, np.stack([np.zeros_like(door), door], axis=1))


def test_the_next_sub_activity_opening_the_door():
    opening = {"opening": "openable", "reaching": "reachable"}
    assert opens_next(hypothesis([("reaching", 10), ("opening", 20)], opening), 1)  # after the current segment
    assert opens_next(hypothesis([("opening", 30)], opening), 1)
    assert not opens_next(hypothesis([("moving", 10), ("reaching", 10), ("opening", 10)], opening), 1)  # later
    assert not opens_next(hypothesis([("reaching", 10), ("opening", 20)], {"reaching": "reachable"}), 1)  # another


def test_the_door_scenario_carries_the_food_to_the_microwave_and_opens_it_holding_it():
    video = simulate_video(SimulationConfig(seed=0, depth=False), 1, "microwaving_food", 5, carry_to_door=True)
    mw, food = video.object_types.index("microwave"), 1 - video.object_types.index("microwave")
    opening = next(s for s in video.segments if s.sub_activity == "opening")
    reach = next(s for s in video.segments if s.affordances[mw] == "reachable")
    assert reach.end_frame + 1 == opening.start_frame  # the first time at the door: reach it, then open it
    assert (video.held_by[reach.start_frame - 1 : opening.end_frame, food] >= 0).all()  # the food in a hand
    plain = simulate_video(SimulationConfig(seed=0, depth=False), 1, "microwaving_food", 5)
    first = next(s for s in plain.segments if s.affordances[mw] == "reachable")
    assert (plain.held_by[first.start_frame - 1 : first.end_frame, food] < 0).all()  # CAD-120's: empty-handed


def test_a_door_decision_is_unchanged_when_nothing_after_the_instruction_exists():
    detection, model = fold_models()
    session = door_session(0.2, carried=True)
    aff = np.full((session.n_frames, 2), AFFORDANCE_INDEX["stationary"])
    for t in (20, 45):
        instruction = Instruction(int(session.stamps_ns[t]), "door", 2)
        whole = decide(session, instruction, "markov", detection, model, PolicyConfig(), aff)
        cut = decide(truncate_session(session, t + 1), instruction, "markov", detection, model, PolicyConfig(), aff)
        assert whole == cut and whole.observed_until == t and len(whole.anticipations) == 3
