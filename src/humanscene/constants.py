"""Names and numbers shared across the package (one place for magic numbers)."""

from __future__ import annotations

# The 7 PROX contact segments (docs/spec.md §3). L_Leg/R_Leg are the foot soles.
CONTACT_SEGMENTS: tuple[str, ...] = (
    "L_Leg",
    "R_Leg",
    "L_Hand",
    "R_Hand",
    "gluteus",
    "back",
    "thighs",
)

# The body models a Scene's people may use: their pose joints, and their
# number of shape parameters where it is fixed (SMPL's and SMPL-X's betas vary).
BODY_MODELS: dict[str, tuple[int, int | None]] = {
    "anny": (24, 6),
    "smpl": (24, None),
    "smplx": (22, None),
}

BLAZEPOSE_LANDMARKS = 33
"""Landmarks of mediapipe's BlazePose (the person finder's keypoints)."""

# The 24 SMPL joints, in SMPL's order; every body model returns its joints so.
SMPL_JOINT_NAMES: tuple[str, ...] = (
    "pelvis",
    "left_hip",
    "right_hip",
    "spine1",
    "left_knee",
    "right_knee",
    "spine2",
    "left_ankle",
    "right_ankle",
    "spine3",
    "left_foot",
    "right_foot",
    "neck",
    "left_collar",
    "right_collar",
    "head",
    "left_shoulder",
    "right_shoulder",
    "left_elbow",
    "right_elbow",
    "left_wrist",
    "right_wrist",
    "left_hand",
    "right_hand",
)

# SMPL's kinematic tree: the parent of each joint (the root's is -1).
SMPL_PARENTS: tuple[int, ...] = (-1, 0, 0, 0, 1, 2, 3, 4, 5, 6, 7, 8)
SMPL_PARENTS += (9, 9, 9, 12, 13, 14, 16, 17, 18, 19, 20, 21)

INTERACTION_KINDS: tuple[str, ...] = ("stand", "sit", "lie", "touch")
"""The coarse interaction kinds of the per-interaction tables."""

INTERACTIONS: dict[str, str] = {
    "stand": "stand",
    "walk": "stand",
    "sit_chair": "sit",
    "sit_sofa": "sit",
    "sit_bed": "sit",
    "lie_bed": "lie",
    "lie_sofa": "lie",
    "touch_table": "touch",
    "lean_table": "touch",
}
"""The interaction labels of the synthetic people and their coarse kind."""


def interaction_kind(label: str | None) -> str:
    """The coarse kind of an interaction label (``INTERACTIONS``): a known
    label's kind, any other label itself, ``"other"`` when there is none."""
    if label is None:
        return "other"
    return INTERACTIONS.get(label, label)


# Contact tolerance (docs/spec.md §9): a vertex within 2 cm of the scene touches it.
CONTACT_TOLERANCE_M = 0.02

# Scene validation tolerances.
ROTATION_ATOL = 1e-3  # max |R^T R - I| and |det R - 1| for a valid rotation
BOX2D_SLACK_PX = 1.0  # how far an image box may stick out of the image
WALL_HEIGHT = 2.6  # metres, the synthetic rooms' walls (their layout boxes' height)
MAX_IMAGE_SIDE = 100_000  # pixels: a camera's width or height at most
MIN_BOX_PX = 2.0  # the least width and height of a detection inside the image

# Object categories and their size priors: mean full extents (width along the
# object's x, depth along y, height along z) in metres and the relative spread
# the synthetic data draws from. ObjectNet regresses sizes against these means
# (docs/spec.md §6). Object frame: the front faces -y, like a body in its rest pose.
OBJECT_CATEGORIES: tuple[str, ...] = (
    "chair",
    "sofa",
    "table",
    "desk",
    "bed",
    "cabinet",
    "shelf",
)
SIZE_PRIORS: dict[str, tuple[float, float, float]] = {
    "chair": (0.50, 0.52, 0.88),
    "sofa": (1.90, 0.90, 0.85),
    "table": (1.20, 0.80, 0.75),
    "desk": (1.30, 0.65, 0.75),
    "bed": (1.50, 2.05, 0.95),
    "cabinet": (0.80, 0.45, 1.00),
    "shelf": (0.90, 0.35, 1.80),
}
SIZE_SPREAD: dict[str, float] = {
    "chair": 0.08,
    "sofa": 0.12,
    "table": 0.15,
    "desk": 0.10,
    "bed": 0.10,
    "cabinet": 0.18,
    "shelf": 0.15,
}

# Total3D's and Implicit3DUnderstanding's NYU-40 class names (their
# detections.json) onto ours; "person" gives a person, other classes are left out.
NYU40_CATEGORIES: dict[str, str] = {
    "chair": "chair",
    "sofa": "sofa",
    "table": "table",
    "desk": "desk",
    "bed": "bed",
    "cabinet": "cabinet",
    "dresser": "cabinet",
    "night_stand": "cabinet",
    "bookshelf": "shelf",
    "shelves": "shelf",
}

# Scene-graph node types for the optional one-hot (docs/spec.md §4 option node_type):
# the object categories, then the contact segments, then anything else.
NODE_TYPES: tuple[str, ...] = (*OBJECT_CATEGORIES, *CONTACT_SEGMENTS, "other")
