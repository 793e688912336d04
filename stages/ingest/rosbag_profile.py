"""The TOML profile of `atcrf convert rosbag`: which topics, frames and types a robot log uses.

Every key is optional; the defaults fit openni_tracker with vision_msgs detections on /objects.
An example (all keys, with their defaults unless noted):

    [session]
    subject = "robot"
    activity = ""                       # used when the log has no ground-truth labels

    [skeleton]
    topics = ["/tf"]
    parent_frames = ["openni_depth_frame", "camera_depth_frame"]
    joint_frame = '^(?P<joint>[a-z_]+)_(?P<user>\\d+)$'   # matched after a leading "/" is removed
    [skeleton.joints]                   # frame joint name -> CAD-120 joint; default openni_tracker's 15
    head = "HEAD"

    [objects]
    topic = "/objects"                  # vision_msgs/Detection3DArray
    tf_frame = '^(?P<type>[a-z]+)_(?P<id>\\d+)$'          # objects as tf frames; default "" (none)
    [objects.class_map]                 # detector class -> CAD-120 object type (default: none)
    mug = "cup"

    [ground_truth]
    topics = ["/atcrf/simulated_ground_truth", "/atcrf/ground_truth"]
    simulated_topics = ["/atcrf/simulated_ground_truth"]

    [timing]
    stamp_tolerance_s = 0.005           # joint transforms this close in time form one frame
    gap_factor = 1.5                    # a step over this many periods is a tracker loss
    clock_jump_s = 1.0                  # stamp against receive time stepping more is a clock jump
    reacquire_s = 5.0                   # a new user id starting this soon after one stops ...
    reacquire_distance_m = 0.5          # ... and this near its last torso is the same person
    max_gap_s = 600.0                   # a longer loss is refused (filling it would be absurd)
"""

from __future__ import annotations

import re
import tomllib
from dataclasses import dataclass, field, fields
from pathlib import Path

from schemas.vocab import JOINT_INDEX, OBJECT_TYPES
from stages.errors import InputError
from stages.ingest.openni_tf import JOINT_FRAME_PATTERN, OPENNI_JOINTS, ROS1_PARENT_FRAME, ROS2_PARENT_FRAME

SIMULATED_GROUND_TRUTH_TOPIC = "/atcrf/simulated_ground_truth"
GROUND_TRUTH_TOPIC = "/atcrf/ground_truth"


@dataclass(frozen=True)
class SessionSection:
    subject: str = "robot"
    activity: str = ""


@dataclass(frozen=True)
class SkeletonSection:
    topics: tuple[str, ...] = ("/tf",)
    parent_frames: tuple[str, ...] = (ROS1_PARENT_FRAME, ROS2_PARENT_FRAME)
    joint_frame: str = JOINT_FRAME_PATTERN
    joints: dict[str, str] = field(default_factory=lambda: dict(OPENNI_JOINTS))


@dataclass(frozen=True)
class ObjectsSection:
    topic: str = "/objects"
    tf_frame: str = ""
    class_map: dict[str, str] = field(default_factory=dict)


@dataclass(frozen=True)
class GroundTruthSection:
    topics: tuple[str, ...] = (SIMULATED_GROUND_TRUTH_TOPIC, GROUND_TRUTH_TOPIC)
    simulated_topics: tuple[str, ...] = (SIMULATED_GROUND_TRUTH_TOPIC,)


@dataclass(frozen=True)
class TimingSection:
    stamp_tolerance_s: float = 0.005
    gap_factor: float = 1.5
    clock_jump_s: float = 1.0
    reacquire_s: float = 5.0
    reacquire_distance_m: float = 0.5
    max_gap_s: float = 600.0


@dataclass(frozen=True)
class RosbagProfile:
    session: SessionSection = field(default_factory=SessionSection)
    skeleton: SkeletonSection = field(default_factory=SkeletonSection)
    objects: ObjectsSection = field(default_factory=ObjectsSection)
    ground_truth: GroundTruthSection = field(default_factory=GroundTruthSection)
    timing: TimingSection = field(default_factory=TimingSection)

    @classmethod
    def load(cls, path: Path) -> RosbagProfile:
        """Read a profile file; InputError naming the key for anything that does not fit."""
        path = Path(path)
        try:
            data = tomllib.loads(path.read_text())
        except OSError as exc:
            raise InputError(path, None, f"cannot read the profile: {exc.strerror}") from None
        except UnicodeDecodeError as exc:
            raise InputError(path, f"byte {exc.start}", "not UTF-8 text", "a TOML file") from None
        except tomllib.TOMLDecodeError as exc:
            raise InputError(path, None, f"not valid TOML: {exc}") from None
        sections = {f.name: f.type for f in fields(cls)}
        unknown = sorted(set(data) - set(sections))
        if unknown:
            raise InputError(path, unknown[0], "unknown profile section", f"one of {', '.join(sections)}")
        built = {name: _section(path, name, data.get(name, {})) for name in sections}
        profile = cls(**built)
        profile.check(path)
        return profile

    def check(self, path: Path) -> None:
        for key, pattern, groups in (
            ("skeleton.joint_frame", self.skeleton.joint_frame, {"joint", "user"}),
            ("objects.tf_frame", self.objects.tf_frame, {"type", "id"}),
        ):
            if not pattern:
                continue
            try:
                compiled = re.compile(pattern)
            except re.error as exc:
                raise InputError(path, key, f"not a regular expression: {exc}") from None
            if not groups <= set(compiled.groupindex):
                raise InputError(
                    path, key, "pattern lacks named groups", " and ".join(f"(?P<{g}>...)" for g in sorted(groups))
                )
        bad_joints = sorted(set(self.skeleton.joints.values()) - set(JOINT_INDEX))
        if bad_joints:
            raise InputError(
                path, "skeleton.joints", f"unknown joint {bad_joints[0]!r}", f"one of {', '.join(JOINT_INDEX)}"
            )
        missing = sorted(set(JOINT_INDEX) - set(self.skeleton.joints.values()))
        if missing:
            raise InputError(path, "skeleton.joints", f"no frame maps to {', '.join(missing)}", "all 15 CAD-120 joints")
        bad_types = sorted(set(self.objects.class_map.values()) - set(OBJECT_TYPES))
        if bad_types:
            raise InputError(
                path, "objects.class_map", f"unknown object type {bad_types[0]!r}", f"one of {', '.join(OBJECT_TYPES)}"
            )


_SECTION_CLASSES = {
    "session": SessionSection,
    "skeleton": SkeletonSection,
    "objects": ObjectsSection,
    "ground_truth": GroundTruthSection,
    "timing": TimingSection,
}


def _section(path: Path, name: str, values: object):
    cls = _SECTION_CLASSES[name]
    if not isinstance(values, dict):
        raise InputError(path, name, "not a table", f"[{name}]")
    defaults = cls()
    kwargs = {}
    for key, value in values.items():
        if not hasattr(defaults, key):
            known = ", ".join(f.name for f in fields(cls))
            raise InputError(path, f"{name}.{key}", "unknown key", f"one of {known}")
        default = getattr(defaults, key)
        kwargs[key] = _coerce(path, f"{name}.{key}", value, default)
    return cls(**kwargs)


def _coerce(path: Path, key: str, value: object, default: object) -> object:
    """`value` in the type of `default`, or InputError naming the key."""
    if isinstance(default, tuple):
        if isinstance(value, list) and all(isinstance(v, str) for v in value):
            return tuple(value)
        raise InputError(path, key, f"got {value!r}", "a list of strings")
    if isinstance(default, dict):
        if isinstance(value, dict) and all(isinstance(v, str) for v in value.values()):
            return dict(value)
        raise InputError(path, key, f"got {value!r}", "a table of strings")
    if isinstance(default, float):
        if isinstance(value, int | float) and not isinstance(value, bool) and value > 0:
            return float(value)
        raise InputError(path, key, f"got {value!r}", "a positive number")
    if isinstance(value, str):
        return value
    raise InputError(path, key, f"got {value!r}", "a string")
