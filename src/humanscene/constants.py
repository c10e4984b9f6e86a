"""Names and numbers shared across the package (one place for magic numbers)."""

from __future__ import annotations

# The 7 PROX contact segments (SPEC §3). L_Leg/R_Leg are the foot soles.
CONTACT_SEGMENTS: tuple[str, ...] = (
    "L_Leg",
    "R_Leg",
    "L_Hand",
    "R_Hand",
    "gluteus",
    "back",
    "thighs",
)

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

# Contact metric tolerance (SPEC §9): a vertex within 2 cm of the scene touches it.
CONTACT_TOLERANCE_M = 0.02

# Scene validation tolerances.
ROTATION_ATOL = 1e-3  # max |R^T R - I| and |det R - 1| for a valid rotation
BOX2D_SLACK_PX = 1.0  # how far an image box may stick out of the image
