"""The ten activities as grammars of steps over their objects, and the duration models.

A script is a list of `Step`s: a sub-activity label, the action the body performs, the objects it
involves and where a moved object goes. The labels and affordances follow from the step alone, so
the ground truth is exactly what the body did. Durations are log-normal around CAD120.md's
per-sub-activity medians, clipped to its ranges, scaled per activity (so activity lengths come
near CAD120.md's medians) and by the subject's speed. Openings follow CAD120.md's first and last
sub-activity counts (mostly null first; last null, placing or closing). People depart from the
plain scripts as the config's behaviour probabilities say (`vary_cycles`): other orders of
cycles, repeated goes, placings folded into the move, rests within a cycle. Those make the next
sub-activity as hard to guess as in CAD-120 (bench/simulator_realism.py measures it).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from schemas.vocab import TYPE_AFFORDANCES

from .config import SimulationConfig
from .subjects import SubjectStyle


@dataclass(frozen=True)
class DurationModel:
    """Log-normal segment length in frames around `median`, clipped to [low, high]."""

    median: float
    low: int
    high: int

    @property
    def sigma(self) -> float:
        return min(0.55, math.log(self.high / self.low) / 6.0)

    def draw(self, rng: np.random.Generator, scale: float) -> int:
        n = self.median * scale * math.exp(rng.normal(0.0, self.sigma))
        return int(round(min(max(n, self.low), self.high)))


# CAD120.md: segment length in frames, median (min-max).
SUB_ACTIVITY_DURATIONS: dict[str, DurationModel] = {
    "reaching": DurationModel(33, 5, 110),
    "moving": DurationModel(51, 3, 165),
    "placing": DurationModel(37, 8, 96),
    "null": DurationModel(34, 9, 510),
    "opening": DurationModel(81, 39, 198),
    "closing": DurationModel(76, 35, 149),
    "pouring": DurationModel(84, 37, 194),
    "drinking": DurationModel(51, 16, 125),
    "eating": DurationModel(35, 7, 89),
    "cleaning": DurationModel(171, 66, 271),
}

# Per-activity stretch of the reaching, moving and placing steps so that activity lengths come
# near CAD120.md's medians (e.g. arranging: 244 frames in 4 segments, slow careful moves).
ACTIVITY_DURATION_SCALE: dict[str, float] = {
    "arranging_objects": 1.45,
    "making_cereal": 1.25,
    "microwaving_food": 1.2,
    "cleaning_objects": 0.8,
}
SCALED_BY_ACTIVITY = frozenset({"reaching", "moving", "placing"})
# The pooled median of four subjects' log-normals lies above the median at the mean speed (the
# slow subject stretches more than the fast one shrinks); this brings it back to CAD120.md's.
DURATION_CALIBRATION = 0.97

FIRST_NULL_PROBABILITY = 96 / 126
# CAD120.md's last sub-activities: null 49, placing 44, closing 26; the 36 microwave videos
# mostly end with closing. Lower than 49/126 because repeated sips and reordered cycles already
# end some videos with something other than placing.
LAST_NULL_PROBABILITY = 0.33
LAST_NULL_AFTER_CLOSING_PROBABILITY = 0.28
# Of the videos not starting with null, CAD120.md has 18 starting with moving and 12 with reaching.
START_MOVING_GIVEN_ELIGIBLE = 0.95
MIN_SEGMENTS = 3  # CAD120.md: segments per video, min 3
MAX_SEGMENTS = 25  # CAD120.md: segments per video, max 25
MIN_FRAMES = 160  # CAD120.md: video length, min 160

# Where a moved object or an empty hand goes.
DEST_TABLE = "table"  # a free spot on the table
DEST_STACK = "stack"  # on top of the stack
DEST_MICROWAVE = "microwave"  # inside the microwave
DEST_POUR = "pour"  # above the pour target, ready to tilt
DEST_MOUTH = "mouth"  # just in front of the mouth
DEST_HOLD = "hold"  # lifted in front of the chest
DEST_FOOD = "food"  # the (unannotated) food on the table
DEST_BESIDE_DOOR = "beside_door"  # on the table just clear of the microwave door's swing, within a hand's reach of it

# Actions the body performs.
A_NULL, A_REACH, A_REACH_DOOR, A_MOVE, A_MOVE_HAND, A_PLACE = (
    "null",
    "reach",
    "reach_door",
    "move",
    "move_hand",
    "place",
)
A_POUR, A_DRINK, A_EAT, A_OPEN, A_CLOSE, A_CLEAN = "pour", "drink", "eat", "open", "close", "clean"


@dataclass(frozen=True)
class Step:
    sub_activity: str
    action: str
    obj: int | None = None  # index into the video's objects
    other: int | None = None  # pour target, or the cleaned microwave
    dest: str | None = None
    containable: int | None = None  # the microwave, when the step puts into or takes out of it
    release: bool = False  # a move that lets go of its object at the end (no placing follows)

    @property
    def object_index(self) -> int:
        """`obj`, for the actions that act on an object."""
        if self.obj is None:
            raise ValueError(f"step {self.sub_activity!r} ({self.action}) names no object")
        return self.obj

    @property
    def other_index(self) -> int:
        """`other`, for pouring and cleaning."""
        if self.other is None:
            raise ValueError(f"step {self.sub_activity!r} ({self.action}) names no second object")
        return self.other

    def affordances(self, n_objects: int) -> tuple[str, ...]:
        labels = ["stationary"] * n_objects
        if self.action in (A_REACH, A_REACH_DOOR):
            labels[self.object_index] = "reachable"
        elif self.action == A_MOVE:
            labels[self.object_index] = "movable"
        elif self.action == A_PLACE:
            labels[self.object_index] = "placeable"
        elif self.action == A_POUR:
            labels[self.object_index], labels[self.other_index] = "pourable", "pourto"
        elif self.action == A_DRINK:
            labels[self.object_index] = "drinkable"
        elif self.action == A_OPEN:
            labels[self.object_index] = "openable"
        elif self.action == A_CLOSE:
            labels[self.object_index] = "closeable"
        elif self.action == A_CLEAN:
            labels[self.object_index], labels[self.other_index] = "cleaner", "cleanable"
        if self.containable is not None:
            labels[self.containable] = "containable"
        return tuple(labels)


@dataclass(frozen=True)
class Script:
    """An activity instance: its objects, the initial arrangement and the steps."""

    activity: str
    object_types: tuple[str, ...]
    steps: tuple[Step, ...]
    durations: tuple[int, ...]
    stacked: tuple[int, ...] = ()  # objects that start as a stack, bottom first (unstacking)
    in_microwave: tuple[int, ...] = ()  # objects that start inside the microwave
    held_at_start: int | None = None  # object already in the hand at frame 1 (video starts moving)
    far_from_door: tuple[int, ...] = ()  # objects that start on the table's side away from the microwave

    @property
    def has_microwave(self) -> bool:
        return "microwave" in self.object_types


def choose_objects(activity: str, rng: np.random.Generator) -> tuple[str, ...]:
    """CAD120.md's typical object sets (objects per video: 1 in 36, 2 in 52, 3 in 24, 4 in 10, 5 in 4)."""
    if activity == "arranging_objects":
        return (str(rng.choice(["box", "book"])),)
    if activity == "picking_objects":
        return (str(rng.choice(["box", "book", "cup", "bowl", "plate", "remote"])),)
    if activity == "having_meal":
        return ("cup",)
    if activity == "making_cereal":
        return ("bowl", "box", "milk")
    if activity == "taking_medicine":
        return ("medcinebox", "cup")
    if activity == "cleaning_objects":
        return ("microwave", "cloth")
    if activity in ("microwaving_food", "taking_food"):
        return ("microwave", str(rng.choice(["bowl", "box", "cup"])))
    if activity in ("stacking_objects", "unstacking_objects"):
        # Unstacking videos hold the bigger stacks (CAD120.md: 12 segments against stacking's 10).
        p = [0.05, 0.35, 0.40, 0.20] if activity == "unstacking_objects" else [0.10, 0.40, 0.35, 0.15]
        k = int(rng.choice([2, 3, 4, 5], p=p))
        if rng.random() < 0.7:
            return (str(rng.choice(["box", "bowl", "plate"])),) * k
        return tuple(str(t) for t in rng.choice(["box", "bowl", "plate"], size=k))
    raise ValueError(f"unknown activity {activity!r}")


def _fetch_place(obj: int, dest: str, containable: int | None = None) -> list[Step]:
    return [
        Step("reaching", A_REACH, obj),
        Step("moving", A_MOVE, obj, dest=dest),
        Step("placing", A_PLACE, obj, containable=containable),
    ]


def _door(obj: int, action: str, hinged: bool = True) -> list[Step]:
    """Reach the microwave's door handle (or the medicine box's lid) and open or close it."""
    reach = A_REACH_DOOR if hinged else A_REACH
    return [Step("reaching", reach, obj), Step("opening" if action == A_OPEN else "closing", action, obj)]


def _cycles(
    activity: str,
    types: tuple[str, ...],
    rng: np.random.Generator,
    carry_to_door: bool = False,
    pass_door: bool = False,
) -> tuple[list[list[Step]], dict]:
    """The task cycles of an activity (a rest may come between two cycles) and its initial state.
    `carry_to_door`: microwaving_food fetches the food first and opens the door with it in the
    hand, then puts it in (the robot simulator's door scenario). `pass_door`: build_script."""
    init: dict = {}
    if pass_door:  # arranging_objects, the microwave first
        init["far_from_door"] = (1,)
        cycles = [_fetch_place(1, DEST_BESIDE_DOOR)]
        return cycles + ([_fetch_place(1, DEST_TABLE)] if rng.random() < 0.5 else []), init
    if activity == "arranging_objects":
        return [_fetch_place(0, DEST_TABLE) for _ in range(1 if rng.random() < 0.75 else 2)], init
    if activity == "picking_objects":
        steps = [Step("reaching", A_REACH, 0), Step("moving", A_MOVE, 0, dest=DEST_HOLD)]
        if "placeable" in TYPE_AFFORDANCES[types[0]] and rng.random() < 0.6:
            steps.append(Step("placing", A_PLACE, 0))
        return [steps], init
    if activity == "stacking_objects":
        order = [int(i) for i in rng.permutation(np.arange(1, len(types)))]
        return [_fetch_place(i, DEST_STACK) for i in order], init
    if activity == "unstacking_objects":
        k = len(types)
        init["stacked"] = tuple(range(k))
        moved = list(range(k - 1, -1 if rng.random() < 0.6 else 0, -1))
        return [_fetch_place(i, DEST_TABLE) for i in moved], init
    if activity == "making_cereal":
        bowl, box, milk = 0, 1, 2
        return [
            [
                Step("reaching", A_REACH, src),
                Step("moving", A_MOVE, src, dest=DEST_POUR),
                Step("pouring", A_POUR, src, other=bowl),
                Step("moving", A_MOVE, src, dest=DEST_TABLE),
                Step("placing", A_PLACE, src),
            ]
            for src in (box, milk)
        ], init
    if activity == "taking_medicine":
        med, cup = 0, 1
        cycles = [
            _door(med, A_OPEN, hinged=False),
            [Step("reaching", A_REACH, med), Step("moving", A_MOVE_HAND, dest=DEST_MOUTH), Step("eating", A_EAT)],
            _drink_cycle(cup),
        ]  # a medicine box is never closeable in CAD-120's labels
        return cycles, init
    if activity == "microwaving_food":
        mw, food = 0, 1
        if carry_to_door:
            reach, move, place = _fetch_place(food, DEST_MICROWAVE, containable=mw)
            return [[reach, move, *_door(mw, A_OPEN), place], _door(mw, A_CLOSE)], init
        return [_door(mw, A_OPEN), _fetch_place(food, DEST_MICROWAVE, containable=mw), _door(mw, A_CLOSE)], init
    if activity == "taking_food":
        mw, food = 0, 1
        init["in_microwave"] = (food,)
        return [
            _door(mw, A_OPEN),
            [
                Step("reaching", A_REACH, food),
                Step("moving", A_MOVE, food, dest=DEST_TABLE, containable=mw),
                Step("placing", A_PLACE, food),
            ],
            _door(mw, A_CLOSE),
        ], init
    if activity == "cleaning_objects":
        mw, cloth = 0, 1
        return [
            _door(mw, A_OPEN),
            [
                Step("reaching", A_REACH, cloth),
                Step("moving", A_MOVE, cloth, dest=DEST_MICROWAVE),
                Step("cleaning", A_CLEAN, cloth, other=mw),
                Step("moving", A_MOVE, cloth, dest=DEST_TABLE),
                Step("placing", A_PLACE, cloth),
            ],
            _door(mw, A_CLOSE),
        ], init
    if activity == "having_meal":
        n_eat = int(rng.choice([1, 2, 3], p=[0.35, 0.45, 0.2]))
        n_drink = int(rng.choice([1, 2, 3], p=[0.45, 0.4, 0.15]))
        kinds = list(rng.permutation(["eat"] * n_eat + ["drink"] * n_drink))
        cycles = []
        for i, kind in enumerate(kinds):
            if kind == "drink":
                cycles.append(_drink_cycle(0))
                continue
            # A bite right after a bite starts from the food, where the last one ended (one moving
            # between two bites, not two).
            after_bite = bool(cycles) and cycles[-1][-1].dest == DEST_FOOD
            steps = ([] if after_bite else [Step("moving", A_MOVE_HAND, dest=DEST_MOUTH)]) + [Step("eating", A_EAT)]
            next_is_drink = i + 1 < len(kinds) and kinds[i + 1] == "drink"
            if not (next_is_drink and rng.random() < 0.4):
                steps.append(Step("moving", A_MOVE_HAND, dest=DEST_FOOD))
            cycles.append(steps)
        return cycles, init
    raise ValueError(f"unknown activity {activity!r}")


def _drink_cycle(cup: int) -> list[Step]:
    return [
        Step("reaching", A_REACH, cup),
        Step("moving", A_MOVE, cup, dest=DEST_MOUTH),
        Step("drinking", A_DRINK, cup),
        Step("moving", A_MOVE, cup, dest=DEST_TABLE),
        Step("placing", A_PLACE, cup),
    ]


# Scrubbing is not repeated: CAD120.md counts about one cleaning segment per cleaning video.
REPEATABLE = frozenset({A_POUR, A_DRINK, A_EAT})
ONCE = frozenset({("taking_medicine", A_EAT)})  # a pill is taken once, however often one sips
REORDERED = {"taking_medicine": (2, 0, 1), "making_cereal": (1, 0)}  # cycle order when reordered


def _again(step: Step, before: Step) -> list[Step]:
    """One more go at a pour, drink or bite: the hand moves back (as `before` did), then repeats."""
    if step.action == A_EAT:
        return [Step("moving", A_MOVE_HAND, dest=DEST_FOOD), step]
    return [replace(before, release=False), step]


def vary_cycles(cycles: list[list[Step]], activity: str, p: float, config: SimulationConfig, rng) -> list[list[Step]]:
    """The cycles as this person does them; `p` is the subject's variability times each probability."""
    if activity in REORDERED and rng.random() < p * config.cycle_order_probability:
        cycles = [cycles[i] for i in REORDERED[activity]]
    varied = []
    for c, cycle in enumerate(cycles):
        steps: list[Step] = []
        for j, step in enumerate(cycle):
            if steps and steps[-1].action not in (A_REACH, A_REACH_DOOR):
                if rng.random() < p * config.pause_within_probability:
                    steps.append(Step("null", A_NULL))
            if (
                step.action == A_PLACE
                and steps[-1].action == A_MOVE
                and steps[-1].dest == DEST_TABLE
                and j == len(cycle) - 1
                and c < len(cycles) - 1
                and rng.random() < p * config.skip_placing_probability
            ):
                steps[-1] = replace(steps[-1], release=True)
                continue
            steps.append(step)
            if step.action in REPEATABLE and j > 0 and (activity, step.action) not in ONCE:
                chance = config.pour_repeat_probability if step.action == A_POUR else config.repeat_probability
                for _ in range(config.max_repeats):
                    if rng.random() >= p * chance:
                        break
                    steps.extend(_again(step, cycle[j - 1]))
        varied.append(steps)
    return varied


def build_script(
    activity: str,
    style: SubjectStyle,
    rng: np.random.Generator,
    config: SimulationConfig,
    carry_to_door: bool = False,
    pass_door: bool = False,
) -> Script:
    """One instance of an activity for a subject: objects, steps and their durations
    (`carry_to_door`: see _cycles). `pass_door`: arranging_objects beside a microwave, never
    opened: the object starts on the table's far side from it, is carried to the microwave's
    door and set down there, and half the time fetched back (the door scenario's distractor)."""
    types = choose_objects(activity, rng)
    if pass_door:
        if activity != "arranging_objects":
            raise ValueError(f"pass_door is a variant of arranging_objects, not of {activity!r}")
        types = ("microwave", *types)
    cycles, init = _cycles(activity, types, rng, carry_to_door, pass_door)
    cycles = vary_cycles(cycles, activity, style.variability, config, rng)
    # Room for a rest between every two cycles and a null at either end within MAX_SEGMENTS: a
    # long meal ends earlier (its last cycle kept, so it still ends as it would).
    while len(cycles) > 2 and sum(len(c) for c in cycles) + len(cycles) + 1 > MAX_SEGMENTS:
        del cycles[-2]
    steps: list[Step] = []
    for i, cycle in enumerate(cycles):
        if i > 0 and rng.random() < style.null_between_probability:
            steps.append(Step("null", A_NULL))
        steps.extend(cycle)
    held_at_start = None
    if rng.random() < FIRST_NULL_PROBABILITY:
        steps.insert(0, Step("null", A_NULL))
    else:
        first, second = steps[0], steps[1]
        eligible = first.action == A_REACH and second.action == A_MOVE and not init.get("in_microwave")
        if first.action == A_MOVE_HAND or (eligible and rng.random() < START_MOVING_GIVEN_ELIGIBLE):
            if first.action == A_REACH:
                held_at_start = first.obj
                steps.pop(0)
    p_last_null = LAST_NULL_AFTER_CLOSING_PROBABILITY if steps[-1].sub_activity == "closing" else LAST_NULL_PROBABILITY
    if rng.random() < p_last_null or len(steps) < MIN_SEGMENTS:
        steps.append(Step("null", A_NULL))
    if len(steps) < MIN_SEGMENTS:
        steps.insert(0, Step("null", A_NULL))
    durations = []
    for step in steps:
        s = DURATION_CALIBRATION / style.speed
        if step.sub_activity in SCALED_BY_ACTIVITY:
            s *= ACTIVITY_DURATION_SCALE.get(activity, 1.0)
        if step.action == A_POUR:
            s *= style.pour_scale
        durations.append(SUB_ACTIVITY_DURATIONS[step.sub_activity].draw(rng, s))
    if sum(durations) < MIN_FRAMES:  # stretch a too-short video evenly
        stretch = MIN_FRAMES / sum(durations)
        durations = [int(np.ceil(d * stretch)) for d in durations]
    return Script(
        activity,
        types,
        tuple(steps),
        tuple(durations),
        stacked=init.get("stacked", ()),
        in_microwave=init.get("in_microwave", ()),
        held_at_start=held_at_start,
        far_from_door=init.get("far_from_door", ()),
    )
