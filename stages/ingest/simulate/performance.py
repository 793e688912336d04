"""The performer: turns a script's steps into per-frame hand targets, object poses and the door.

A step fills its frames with what the body does: a reach ends with the hand at the object, a
move carries the held object (it rides with the hand at a small grasp offset), a place lowers it
and lets go, a pour holds the source above the target tilted with a small oscillation, a drink
brings the cup to the mouth, eating brings the empty hand to the mouth, opening and closing make
the hand follow the door's arc, cleaning scrubs in small circles inside the microwave. The idle
hand goes to its rest (hanging, or on the table edge for some subjects). Held objects are placed
exactly on the hand after the skeleton is solved (see `attach_held_objects`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import scripts as S
from .motion import bezier_path, timed_progress
from .scene import OBJECT_SIZES_MM, Microwave, Scene
from .subjects import LEFT, RIGHT, BodyDims, SubjectStyle

GRASP_OFFSET_MM = 12.0  # spread of the centroid-minus-hand offset of a grasp, per axis (|offset| <= 25 mm)
APPROACH_MM = 60.0  # a move ends this far above where the following place puts the object
MAX_MEAN_HAND_SPEED_MM_S = 750.0  # point-to-point hand motions are slower than this on average
STACK_NESTING = {"bowl": 0.4, "plate": 1.0, "box": 1.0}  # fraction of the height a stacked object adds
STACKED_BOX_SCALE = 0.65  # the boxes of stacking and unstacking are small ones (a stack of five stays below the chin)
ELONGATED = frozenset({"book", "remote", "cloth"})  # lie in any direction; the others face the person


@dataclass
class Performance:
    """Per-frame plan in room millimetres (N frames, K objects)."""

    hand_targets: np.ndarray  # (N, 2, 3)
    active_hand: np.ndarray  # (N,) int
    object_centroids: np.ndarray  # (N, K, 3) where unheld objects rest
    held_by: np.ndarray  # (N, K) int8, -1 none, 0 left, 1 right
    grasp_offsets: np.ndarray  # (N, K, 3) centroid minus hand while held
    tilt_x: np.ndarray  # (N, K) radians, top toward +z (drinking)
    tilt_z: np.ndarray  # (N, K) radians, top toward -x (pouring)
    door_angle: np.ndarray  # (N,) radians, 0 closed
    rest_weight: np.ndarray  # (N, 2) how much each hand hangs at rest (its target then follows the shoulder)
    rest_points: np.ndarray  # (2, 3) the hanging rest of the upright body, as in hand_targets
    object_yaw: np.ndarray  # (K,)
    object_sizes: np.ndarray  # (K, 3)
    segment_bounds: list[tuple[int, int]]  # per step: first frame index, frame count


class _Performer:
    def __init__(self, scene: Scene, style: SubjectStyle, script: S.Script, rng: np.random.Generator, rate_hz: float):
        self.scene, self.style, self.script, self.rng, self.rate = scene, style, script, rng, rate_hz
        self.body = BodyDims(style.height_mm)
        b = self.body
        base = scene.person_base
        self.base = base
        self.shoulder_y = base[1] + b.neck_above_hip - b.shoulder_below_neck
        self.head0 = base + np.array([0.0, b.neck_above_hip + b.head_above_neck, 0.0])
        self.mouth = self.head0 + np.array([0.0, -0.045 * b.height, -0.05 * b.height])
        self.near_mouth = self.mouth + np.array([0.0, -110.0, -130.0])
        self.rest = np.array([self._rest_point(LEFT), self._rest_point(RIGHT)])
        k = len(script.object_types)
        scale = STACKED_BOX_SCALE if script.activity in ("stacking_objects", "unstacking_objects") else 1.0
        self.sizes = np.array(
            [
                self._microwave.size
                if t == "microwave"
                else np.array(OBJECT_SIZES_MM[t]) * rng.uniform(0.88, 1.12, 3) * (scale if t == "box" else 1.0)
                for t in script.object_types
            ]
        )
        self.yaw = np.array(
            [
                0.0
                if t == "microwave"
                else rng.uniform(-np.pi / 2, np.pi / 2)
                if t in ELONGATED
                else rng.normal(0.0, 0.25)
                for t in script.object_types
            ]
        )
        self.pos = np.zeros((k, 3))
        self.held = np.full(k, -1, dtype=np.int8)
        self.offset = np.zeros((k, 3))
        self.pour_moves = np.zeros(k, dtype=np.int64)  # moves to a pouring spot so far, per object
        self.pending: dict[int, np.ndarray] = {}  # where the next place puts an object
        self.stack: list[int] = []
        self.door = 0.0
        self.hands = self.rest.copy()
        self.rest_w = np.ones(2)  # 1 while a hand hangs at rest
        self.active = style.dominant_hand
        self.food = np.array([base[0] + rng.normal(0, 40), scene.table_top + 40.0, scene.table_z[1] - 200.0])
        self._place_initial_objects()
        self.chunks: list[dict] = []

    @property
    def _microwave(self) -> Microwave:
        """The scene's microwave, for the steps that use it."""
        mw = self.scene.microwave
        if mw is None:
            raise ValueError(f"a {self.script.activity} script uses a microwave, but its scene has none")
        return mw

    # --- geometry helpers -------------------------------------------------------------------
    def _rest_point(self, hand: int) -> np.ndarray:
        b, base = self.body, self.base
        side = 1.0 if hand == LEFT else -1.0  # the person's left is +x
        if self.style.rest_on_table:
            return np.array(
                [base[0] + side * 0.09 * b.height, self.scene.table_top + 35.0, self.scene.table_z[1] - 70.0]
            )
        return np.array(
            [base[0] + side * (b.shoulder_half_width + 40.0), self.shoulder_y - 0.9 * b.reach, base[2] - 60.0]
        )

    def _footprint(self, i: int) -> float:
        return 0.5 * float(np.hypot(self.sizes[i, 0], self.sizes[i, 2]))

    def _free_spot(self, i: int, near: np.ndarray | None = None) -> np.ndarray:
        """A table position for object i clear of the other objects and of the microwave."""
        (x0, x1), (z0, z1) = self.scene.reach_zone(self.style)
        others = [
            j
            for j in range(len(self.pos))
            if j != i and self.script.object_types[j] != "microwave" and not np.isnan(self.pos[j, 0])
        ]
        mw = self.scene.microwave
        best: np.ndarray | None = None
        best_gap = -np.inf
        for _ in range(40):
            if near is not None:
                xz = near[[0, 2]] + self.rng.normal(0.0, 70.0, 2)
                xz = np.clip(xz, [x0, z0], [x1, z1])
            else:
                xz = np.array([self.rng.uniform(x0, x1), self.rng.uniform(z0, z1)])
            gap = min(
                [np.hypot(*(xz - self.pos[j, [0, 2]])) - self._footprint(i) - self._footprint(j) for j in others],
                default=1e9,
            )
            if mw is not None:
                dx = max(abs(xz[0] - mw.centre[0]) - mw.size[0] / 2 - 150.0, 0.0)  # keep the door's swing clear
                dz = max(abs(xz[1] - mw.centre[2]) - mw.size[2] / 2, 0.0)
                gap = min(gap, np.hypot(dx, dz) - self._footprint(i))
            if gap > 20.0:
                return self.scene.resting_centroid(xz, self.sizes[i])
            if gap > best_gap:
                best, best_gap = xz, gap
        if best is None:  # every gap was NaN
            raise ValueError(
                f"no table spot for the {self.script.object_types[i]} (object {i}) of a {self.script.activity} script"
            )
        return self.scene.resting_centroid(best, self.sizes[i])

    def _beside_door(self, i: int) -> np.ndarray:
        """Where object i is set down beside the microwave: just clear of its door's swing, at
        the middle of the door (`_free_spot` keeps it off the microwave)."""
        mw = self._microwave
        return np.array([mw.door_x - mw.side * (150.0 + self._footprint(i) + 40.0), 0.0, mw.centre[2]])

    def _far_from_door(self) -> np.ndarray:
        """The middle of the reach zone's far end from the microwave."""
        (x0, x1), (z0, z1) = self.scene.reach_zone(self.style)
        return np.array([x0 if self._microwave.side > 0 else x1, 0.0, (z0 + z1) / 2])

    def _stack_top(self) -> float:
        top = self.scene.table_top
        for j, idx in enumerate(self.stack):
            t = self.script.object_types[idx]
            top += self.sizes[idx, 1] * (1.0 if j == 0 else STACK_NESTING.get(t, 1.0))
        return top

    def _place_initial_objects(self) -> None:
        script = self.script
        for i in range(len(script.object_types)):
            self.pos[i] = np.nan
        for i, t in enumerate(script.object_types):
            if t == "microwave":
                self.pos[i] = self._microwave.centre
            elif i in script.in_microwave:
                self.pos[i] = self._microwave.inside_spot(self.sizes[i, 1])
        if script.stacked:
            bottom = script.stacked[0]
            self.pos[bottom] = self._free_spot(bottom)
            self.stack = [bottom]
            for i in script.stacked[1:]:
                self.pos[i] = self._stack_position(i, self.pos[bottom])
                self.stack.append(i)
        for i in range(len(self.pos)):
            if np.isnan(self.pos[i, 0]):
                self.pos[i] = self._free_spot(i, self._far_from_door() if i in script.far_from_door else None)
        if script.activity == "stacking_objects":
            self.stack = [
                next(i for i in range(len(self.pos)) if i not in [s.obj for s in script.steps if s.action == S.A_MOVE])
            ]
        if script.held_at_start is not None:
            i = script.held_at_start
            self.active = self._choose_hand(i)
            self.offset[i] = self._grasp_offset()
            self.held[i] = self.active
            self.hands[self.active] = self.pos[i] - self.offset[i]
            self.rest_w[self.active] = 0.0

    def _stack_position(self, i: int, bottom: np.ndarray) -> np.ndarray:
        t = self.script.object_types[i]
        sink = (1.0 - STACK_NESTING.get(t, 1.0)) * self.sizes[i, 1] if self.stack else 0.0
        y = self._stack_top() - sink + self.sizes[i, 1] / 2
        return np.array([bottom[0], y, bottom[2]]) + np.r_[self.rng.normal(0, 6, 1), 0.0, self.rng.normal(0, 6, 1)]

    def _grasp_offset(self) -> np.ndarray:
        return np.clip(self.rng.normal(0.0, GRASP_OFFSET_MM, 3), -14.0, 14.0)

    def _choose_hand(self, i: int) -> int:
        dominant = self.style.dominant_hand
        other = 1 - dominant
        side = 1.0 if other == LEFT else -1.0
        if side * (self.pos[i, 0] - self.base[0]) > 100.0 and self.rng.random() < self.style.other_hand_probability:
            return other
        return dominant

    def _doorway(self, point: np.ndarray) -> np.ndarray:
        """A point just outside the open microwave, in front of `point` inside it."""
        mw = self._microwave
        return np.array([mw.door_x - mw.side * 130.0, point[1] + 40.0, point[2]])

    def _inside_microwave(self, p: np.ndarray) -> bool:
        mw = self.scene.microwave
        return mw is not None and bool(np.all(np.abs(p - mw.centre) < mw.size / 2 + 5.0))

    # --- frame chunks -----------------------------------------------------------------------
    def _chunk(self, n: int) -> dict:
        k = len(self.pos)
        return {
            "hands": np.repeat(self.hands[None], n, 0),
            "active": np.full(n, self.active),
            "pos": np.repeat(self.pos[None], n, 0),
            "held": np.repeat(self.held[None], n, 0),
            "offset": np.repeat(self.offset[None], n, 0),
            "tilt_x": np.zeros((n, k)),
            "tilt_z": np.zeros((n, k)),
            "door": np.full(n, self.door),
            "rest_w": np.repeat(self.rest_w[None], n, 0),
        }

    def _move_hand(
        self,
        c: dict,
        hand: int,
        goal: np.ndarray,
        start: float,
        end: float,
        lift: float,
        via: np.ndarray | None = None,
        may_lengthen: bool = True,
    ) -> None:
        """Fill the segment with a hand motion to `goal` between fractions start and end of it.

        A segment too short for the task hand's distance at MAX_MEAN_HAND_SPEED_MM_S is lengthened
        (the labels follow, the motion starts after a pause), since a hand cannot cross the table
        in a third of a second."""
        p0 = self.hands[hand]
        distance = (
            float(np.linalg.norm(goal - p0))
            if via is None
            else float(np.linalg.norm(via - p0) + np.linalg.norm(goal - via))
        )
        if may_lengthen:
            self._lengthen(c, distance, end - start)
        n = len(c["active"])
        progress = timed_progress(n, start, end)
        to_rest = 1.0 if np.array_equal(goal, self.rest[hand]) else 0.0
        c["rest_w"][:, hand] = self.rest_w[hand] + (to_rest - self.rest_w[hand]) * progress
        self.rest_w[hand] = to_rest
        if via is None:
            c["hands"][:, hand] = bezier_path(p0, goal, progress, lift)
        else:
            mid = start + 0.55 * (end - start)
            first = bezier_path(p0, via, timed_progress(n, start, mid), lift)
            second = bezier_path(via, goal, timed_progress(n, mid, end), 0.0)
            t = np.linspace(0, 1, n) if n > 1 else np.ones(1)
            c["hands"][:, hand] = np.where((t <= mid)[:, None], first, second)
        self.hands[hand] = goal

    def _lengthen(self, c: dict, distance: float, share: float) -> None:
        """Lengthen the chunk (a pause first) so that `distance` takes `share` of it at most
        MAX_MEAN_HAND_SPEED_MM_S."""
        needed = int(np.ceil(distance / (MAX_MEAN_HAND_SPEED_MM_S / self.rate) / max(share, 1e-6)))
        if needed > len(c["active"]):
            extra = needed - len(c["active"])
            for key, value in c.items():
                c[key] = np.concatenate([np.repeat(value[:1], extra, 0), value])

    def _idle_other_hands(self, c: dict, busy: int | None) -> None:
        for h in (LEFT, RIGHT):
            if h == busy or np.any(self.held == h):
                continue
            distance = float(np.linalg.norm(self.hands[h] - self.rest[h]))
            if distance > 5.0:  # back to rest at a relaxed pace, over the whole segment if need be
                slowest = distance / (MAX_MEAN_HAND_SPEED_MM_S / self.rate) / len(c["active"])
                end = float(np.clip(self.rng.uniform(0.4, 0.7), slowest, 1.0))
                self._move_hand(c, h, self.rest[h], 0.0, end, 20.0, may_lengthen=False)

    def _lift(self, p0: np.ndarray, p1: np.ndarray, fraction: float) -> float:
        return fraction * float(np.linalg.norm(p1 - p0)) + 20.0

    def perform(self) -> Performance:
        bounds = []
        frame = 0
        for step, n in zip(self.script.steps, self.script.durations):
            c = self._chunk(n)
            getattr(self, f"_do_{step.action}")(c, step)  # may lengthen the chunk
            n = len(c["active"])
            self.chunks.append(c)
            bounds.append((frame, n))
            frame += n
        cat = {key: np.concatenate([c[key] for c in self.chunks]) for key in self.chunks[0]}
        return Performance(
            hand_targets=cat["hands"],
            active_hand=cat["active"],
            object_centroids=cat["pos"],
            held_by=cat["held"].astype(np.int8),
            grasp_offsets=cat["offset"],
            tilt_x=cat["tilt_x"],
            tilt_z=cat["tilt_z"],
            door_angle=cat["door"],
            object_yaw=self.yaw,
            object_sizes=self.sizes,
            segment_bounds=bounds,
            rest_weight=cat["rest_w"] * (0.0 if self.style.rest_on_table else 1.0),  # a table rest stays put
            rest_points=self.rest,
        )

    # --- actions ----------------------------------------------------------------------------
    def _do_null(self, c: dict, step: S.Step) -> None:
        # A short rest after a step that ended far from the body lasts long enough for the hands to
        # get back at a relaxed pace.
        free_hands = [h for h in (LEFT, RIGHT) if not np.any(self.held == h)]
        way_back = max((float(np.linalg.norm(self.hands[h] - self.rest[h])) for h in free_hands), default=0.0)
        self._lengthen(c, way_back, 0.7)
        n = len(c["active"])
        h = RIGHT if self.style.dominant_hand == LEFT else LEFT  # the watch is on the other wrist
        free = not np.any(self.held >= 0) and np.linalg.norm(self.hands[h] - self.rest[h]) < 5.0
        self._idle_other_hands(c, None)
        if n > 30 and free and self.rng.random() < self.style.check_time_probability:
            side = 1.0 if h == LEFT else -1.0
            wrist = np.array([self.base[0] + side * 60.0, self.base[1] + 0.2 * self.body.height, self.base[2] - 300.0])
            t = np.linspace(0, 1, n)
            up = timed_progress(n, 0.2, 0.45) * (1 - timed_progress(n, 0.65, 0.9))
            c["hands"][:, h] = self.rest[h] + up[:, None] * (wrist - self.rest[h])
            c["rest_w"][:, h] = 1.0 - up
            c["active"][:] = np.where((t > 0.2) & (t < 0.9), h, self.active)

    def _do_reach(self, c: dict, step: S.Step) -> None:
        i = step.object_index
        self.active = self._choose_hand(i)
        c["active"][:] = self.active
        self.offset[i] = self._grasp_offset()
        goal = self.pos[i] - self.offset[i]
        if self.script.object_types[i] == "medcinebox":  # the hand goes to the lid, on top
            goal = goal + np.array([0.0, self.sizes[i, 1] / 2 + 15.0, 0.0])
        via = self._doorway(goal) if self._inside_microwave(goal) else None
        self._move_hand(
            c,
            self.active,
            goal,
            0.0,
            float(self.rng.uniform(0.75, 0.97)),
            self._lift(self.hands[self.active], goal, 0.15),
            via,
        )
        self._idle_other_hands(c, self.active)

    def _do_reach_door(self, c: dict, step: S.Step) -> None:
        self.active = self.style.dominant_hand
        c["active"][:] = self.active
        goal = self._microwave.handle(np.array([self.door]))[0]
        self._move_hand(
            c,
            self.active,
            goal,
            0.0,
            float(self.rng.uniform(0.75, 0.97)),
            self._lift(self.hands[self.active], goal, 0.12),
        )
        self._idle_other_hands(c, self.active)

    def _grab(self, c: dict, i: int) -> int:
        if self.held[i] < 0:
            self.held[i] = self.active
            c["held"][:, i] = self.active
            c["offset"][:, i] = self.offset[i]
        hand = int(self.held[i])
        self.active = hand
        c["active"][:] = hand
        return hand

    def _do_move(self, c: dict, step: S.Step) -> None:
        i = step.object_index
        hand = self._grab(c, i)
        types = self.script.object_types
        dest = step.dest
        if dest == S.DEST_TABLE:
            near = self.pos[i] if self.script.activity == "having_meal" else None
            final = self._free_spot(i, near)
        elif dest == S.DEST_BESIDE_DOOR:
            final = self._free_spot(i, self._beside_door(i))
        elif dest == S.DEST_STACK:
            bottom = self.pos[self.stack[0]]
            final = self._stack_position(i, bottom)
        elif dest == S.DEST_MICROWAVE:
            final = self._microwave.inside_spot(self.sizes[i, 1])
        elif dest == S.DEST_POUR:
            bowl = types.index("bowl")
            target = self.pos[bowl]
            # a pour done again is poured from the bowl's other side, so its move goes somewhere
            side = (1.0 if hand == LEFT else -1.0) * (-1.0) ** self.pour_moves[i]
            self.pour_moves[i] += 1
            final = target + np.array([side * 70.0, self.sizes[bowl, 1] / 2 + self.sizes[i, 1] / 2 + 60.0, 0.0])
        elif dest == S.DEST_MOUTH:
            final = self.near_mouth + self.offset[i]
        elif dest == S.DEST_HOLD:
            side = 1.0 if hand == LEFT else -1.0
            final = np.array([self.base[0] + side * 80.0, self.base[1] + 0.17 * self.body.height, self.base[2] - 300.0])
        else:
            raise ValueError(f"unknown destination {dest!r}")
        hand_goal = final - self.offset[i]
        if dest in (S.DEST_TABLE, S.DEST_BESIDE_DOOR, S.DEST_STACK, S.DEST_MICROWAVE) and not step.release:
            self.pending[i] = final
            hand_goal = hand_goal + np.array([0.0, APPROACH_MM, 0.0])
            if dest == S.DEST_MICROWAVE:
                hand_goal = self._doorway(final - self.offset[i])
        via = self._doorway(self.hands[hand]) if self._inside_microwave(self.hands[hand] + self.offset[i]) else None
        self._move_hand(
            c,
            hand,
            hand_goal,
            0.0,
            float(self.rng.uniform(0.85, 1.0)),
            self._lift(self.hands[hand], hand_goal, 0.25),
            via,
        )
        if step.release:  # set down at the end of the move, no placing of its own
            self._let_go(c, i, final)
        self._idle_other_hands(c, hand)

    def _do_place(self, c: dict, step: S.Step) -> None:
        i = step.object_index
        hand = self._grab(c, i)
        final = self.pending.pop(i, None)
        if final is None:
            final = self._free_spot(i)
        goal = final - self.offset[i]
        self._move_hand(c, hand, goal, 0.0, float(self.rng.uniform(0.7, 0.95)), self._lift(self.hands[hand], goal, 0.1))
        self._let_go(c, i, final)
        self._idle_other_hands(c, hand)

    def _let_go(self, c: dict, i: int, final: np.ndarray) -> None:
        """Object i rests at `final` from the chunk's last frame on."""
        self.pos[i] = final
        self.held[i] = -1
        c["held"][-1, i] = -1  # released on the last frame
        c["pos"][:, i] = final
        if self.script.activity == "stacking_objects":
            self.stack.append(i)
        elif i in self.stack:
            self.stack.remove(i)

    def _do_pour(self, c: dict, step: S.Step) -> None:
        i = step.object_index
        hand = self._grab(c, i)
        n = len(c["active"])
        t = np.arange(n) / self.rate
        side = 1.0 if hand == LEFT else -1.0
        angle = np.radians(self.rng.uniform(95.0, 125.0))
        tilt = angle * timed_progress(n, 0.0, 0.3) * (1 - timed_progress(n, 0.75, 1.0))
        c["tilt_z"][:, i] = side * tilt
        wobble = 8.0 * np.sin(2 * np.pi * self.rng.uniform(1.0, 1.6) * t) * (tilt / angle)
        c["hands"][:, hand] = (
            self.hands[hand] + np.outer(wobble, [0.0, 1.0, 0.0]) + np.outer(tilt / angle * 25.0, [-side, 0.0, 0.0])
        )
        self._idle_other_hands(c, hand)

    def _do_drink(self, c: dict, step: S.Step) -> None:
        i = step.object_index
        hand = self._grab(c, i)
        n = len(c["active"])
        at_mouth = self.mouth + np.array([0.0, -20.0, -(self.sizes[i, 2] / 2 + 15.0)]) - self.offset[i]
        start = self.hands[hand].copy()
        there = timed_progress(n, 0.0, 0.3) * (1 - timed_progress(n, 0.75, 1.0))
        c["hands"][:, hand] = start + there[:, None] * (at_mouth - start)
        c["tilt_x"][:, i] = np.radians(self.rng.uniform(45.0, 70.0)) * there
        self._idle_other_hands(c, hand)

    def _do_move_hand(self, c: dict, step: S.Step) -> None:
        self.active = self.style.dominant_hand
        c["active"][:] = self.active
        goal = self.near_mouth if step.dest == S.DEST_MOUTH else self.food + self.rng.normal(0.0, 20.0, 3)
        self._move_hand(
            c,
            self.active,
            goal,
            0.0,
            float(self.rng.uniform(0.8, 1.0)),
            self._lift(self.hands[self.active], goal, 0.15),
        )
        self._idle_other_hands(c, self.active)

    def _do_eat(self, c: dict, step: S.Step) -> None:
        hand = self.active
        start = self.hands[hand].copy()
        bite = self.mouth + np.array([0.0, -25.0, -45.0])
        self._lengthen(c, float(np.linalg.norm(bite - start)), 0.3)  # a bite from the plate, not from near the mouth
        n = len(c["active"])
        up, down = timed_progress(n, 0.0, 0.35), timed_progress(n, 0.7, 1.0)
        chew = 6.0 * np.sin(2 * np.pi * 1.8 * np.arange(n) / self.rate)[:, None] * np.array([0.0, 1.0, 0.0])
        # The bite ends in front of the mouth, wherever it started: taking the hand back to the
        # food is the next moving's job, which would otherwise have nowhere to go.
        c["hands"][:, hand] = (
            start
            + up[:, None] * (bite - start)
            + down[:, None] * (self.near_mouth - bite)
            + chew * (up * (1 - down))[:, None]
        )
        self.hands[hand] = c["hands"][-1, hand].copy()
        self._idle_other_hands(c, hand)

    def _door_motion(self, c: dict, step: S.Step, opening: bool) -> None:
        n = len(c["active"])
        hand = self.active
        if self.script.object_types[step.object_index] == "microwave":
            mw = self._microwave
            s = timed_progress(n, 0.05, float(self.rng.uniform(0.75, 0.95)))
            angle = mw.open_angle * (s if opening else 1 - s)
            c["door"][:] = angle
            c["hands"][:, hand] = mw.handle(angle)
            self.door = float(angle[-1])
            self.hands[hand] = c["hands"][-1, hand]
        else:  # medicine box lid: a small twisting arc of the hand over the box
            t = np.linspace(0, 1, n)
            arc = np.stack(
                [30.0 * np.sin(2 * np.pi * t), 40.0 * np.sin(np.pi * t), 30.0 * (1 - np.cos(2 * np.pi * t))], -1
            )
            c["hands"][:, hand] = self.hands[hand] + arc * (1.0 if opening else 0.5)
            if opening:  # the lid comes off and is set down beside the box; the next reach goes back in
                aside = np.array([(1.0 if hand == LEFT else -1.0) * 110.0, -20.0, 0.0])
                c["hands"][:, hand] += timed_progress(n, 0.6, 1.0)[:, None] * aside
                self.hands[hand] = c["hands"][-1, hand].copy()
        self._idle_other_hands(c, hand)

    def _do_open(self, c: dict, step: S.Step) -> None:
        self._door_motion(c, step, True)

    def _do_close(self, c: dict, step: S.Step) -> None:
        self._door_motion(c, step, False)

    def _do_clean(self, c: dict, step: S.Step) -> None:
        i = step.object_index
        hand = self._grab(c, i)
        n = len(c["active"])
        t = np.arange(n) / self.rate
        inside = self.pending.pop(i, None)
        centre = (inside if inside is not None else self._microwave.inside_spot(self.sizes[i, 1])) - self.offset[i]
        radius = self.rng.uniform(35.0, 55.0)
        w = 2 * np.pi * self.rng.uniform(0.9, 1.4)
        drift = np.stack([40.0 * np.sin(0.31 * t), np.zeros(n), 60.0 * np.sin(0.23 * t + 1.0)], -1)
        circle = np.stack([radius * np.cos(w * t), np.zeros(n), radius * np.sin(w * t)], -1)
        ramp = timed_progress(n, 0.0, 0.15) * (1 - timed_progress(n, 0.85, 1.0))
        c["hands"][:, hand] = self.hands[hand] + ramp[:, None] * (centre - self.hands[hand] + circle + drift)
        self._idle_other_hands(c, hand)


def perform(
    scene: Scene, style: SubjectStyle, script: S.Script, rng: np.random.Generator, rate_hz: float
) -> Performance:
    """The per-frame plan of a script in a scene."""
    return _Performer(scene, style, script, rng, rate_hz).perform()


def attach_held_objects(plan: Performance, true_hands: np.ndarray) -> np.ndarray:
    """(N, K, 3) object centroids: held objects ride on the solved hand; once let go an object
    stays where the hand left it."""
    n, k = plan.held_by.shape
    pos = plan.object_centroids.copy()
    held = plan.held_by >= 0
    hand_idx = np.clip(plan.held_by, 0, 1).astype(int)
    on_hand = true_hands[np.arange(n)[:, None], hand_idx] + plan.grasp_offsets
    pos = np.where(held[..., None], on_hand, pos)
    # After a release the object keeps the position of its last held frame.
    idx = np.where(held, np.arange(n)[:, None], -1)
    last = np.maximum.accumulate(idx, axis=0)
    # An object lying untouched since its release: frames after the last held frame, before the next hold.
    after_release = (~held) & (last >= 0)
    src = pos[np.clip(last, 0, None), np.arange(k)[None, :]]
    pos = np.where(after_release[..., None], src, pos)
    return pos
