"""CAD-120 vocabularies exactly as spelled in the dataset's files, and the joint order.

The label orders are the original implementation's class maps (FEATURES_SPEC.md section 5.1), so
that index k means the same class everywhere (weights, confusion matrices, tables).
"""

from __future__ import annotations

SUBJECTS: tuple[int, ...] = (1, 3, 4, 5)
LEFT_HANDED_SUBJECTS: frozenset[int] = frozenset({3})

ACTIVITIES: tuple[str, ...] = (
    "arranging_objects",
    "cleaning_objects",
    "having_meal",
    "making_cereal",
    "microwaving_food",
    "picking_objects",
    "stacking_objects",
    "taking_food",
    "taking_medicine",
    "unstacking_objects",
)

# activityLabel.txt may use the short token (e.g. "stacking") instead of the folder name.
ACTIVITY_SHORT_NAMES: dict[str, str] = {a.split("_")[0]: a for a in ACTIVITIES}

SUB_ACTIVITIES: tuple[str, ...] = (
    "reaching",
    "moving",
    "pouring",
    "eating",
    "drinking",
    "opening",
    "placing",
    "closing",
    "null",
    "cleaning",
)

AFFORDANCES: tuple[str, ...] = (
    "movable",
    "stationary",
    "reachable",
    "pourable",
    "pourto",
    "containable",
    "drinkable",
    "openable",
    "placeable",
    "closeable",
    "cleanable",
    "cleaner",
)

OBJECT_TYPES: tuple[str, ...] = (
    "cup",
    "microwave",
    "remote",
    "plate",
    "milk",
    "bowl",
    "book",
    "cloth",
    "medcinebox",
    "box",
)

# Affordances each object type can take (CAD120.md); used to restrict affordance labels.
TYPE_AFFORDANCES: dict[str, frozenset[str]] = {
    "cup": frozenset({"reachable", "movable", "stationary", "placeable", "drinkable"}),
    "microwave": frozenset({"cleanable", "reachable", "closeable", "stationary", "containable", "openable"}),
    "remote": frozenset({"reachable", "movable", "stationary"}),
    "plate": frozenset({"reachable", "movable", "stationary", "placeable"}),
    "milk": frozenset({"reachable", "movable", "stationary", "placeable", "pourable"}),
    "bowl": frozenset({"reachable", "movable", "stationary", "pourto", "placeable"}),
    "book": frozenset({"reachable", "movable", "stationary", "placeable"}),
    "cloth": frozenset({"cleaner", "reachable", "movable", "stationary", "placeable"}),
    "medcinebox": frozenset({"reachable", "stationary", "openable"}),
    "box": frozenset({"reachable", "movable", "stationary", "placeable", "pourable"}),
}

JOINTS: tuple[str, ...] = (
    "HEAD",
    "NECK",
    "TORSO",
    "LEFT_SHOULDER",
    "LEFT_ELBOW",
    "RIGHT_SHOULDER",
    "RIGHT_ELBOW",
    "LEFT_HIP",
    "LEFT_KNEE",
    "RIGHT_HIP",
    "RIGHT_KNEE",
    "LEFT_HAND",
    "RIGHT_HAND",
    "LEFT_FOOT",
    "RIGHT_FOOT",
)
N_JOINTS = len(JOINTS)
N_ORIENTED_JOINTS = 11  # joints 0..10 carry an orientation matrix in CAD-120

# The subject of a session whose source does not say it (an mcap: source's): its fold is fold-unknown,
# evaluation only, like the robot logs' fold-robot.
UNKNOWN_SUBJECT = "unknown"
JOINT_INDEX: dict[str, int] = {name: i for i, name in enumerate(JOINTS)}

# Skeleton bones as joint-index pairs, for markers and Rerun.
BONES: tuple[tuple[int, int], ...] = (
    (0, 1),
    (1, 2),
    (1, 3),
    (3, 4),
    (4, 11),
    (1, 5),
    (5, 6),
    (6, 12),
    (2, 7),
    (7, 8),
    (8, 13),
    (2, 9),
    (9, 10),
    (10, 14),
)

SUB_ACTIVITY_INDEX: dict[str, int] = {name: i for i, name in enumerate(SUB_ACTIVITIES)}
AFFORDANCE_INDEX: dict[str, int] = {name: i for i, name in enumerate(AFFORDANCES)}
ACTIVITY_INDEX: dict[str, int] = {name: i for i, name in enumerate(ACTIVITIES)}


def normalise_activity(token: str) -> str | None:
    """The activity folder name for a full or short activity token, or None when unknown."""
    token = token.strip()
    if token in ACTIVITY_INDEX:
        return token
    return ACTIVITY_SHORT_NAMES.get(token)


def subject_folder(subject: int) -> str:
    return f"Subject{subject}"
