"""The one registry of reported quantities: their keys in ``metrics.json``, their
table headings, digits and which way is better. Every table reads it."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Column:
    """A reported quantity.

    Attributes:
        key: its name in metrics dicts and ``metrics.json``.
        title: its table heading.
        digits: decimals shown.
        higher_is_better: True or False; None where neither is (counts, time).
    """

    key: str
    title: str
    digits: int
    higher_is_better: bool | None = None


COLUMNS: dict[str, Column] = {
    c.key: c
    for c in (
        Column("iou3d", "IoU3D", 4, True),
        Column("iou_bev", "IoU2D (BEV)", 4, True),
        Column("iou_2d", "image IoU", 4, True),
        Column("size_error", "size error (m)", 3, False),
        Column("yaw_error", "yaw error (deg)", 1, False),
        Column("center_error", "centre error (m)", 3, False),
        Column("mpjpe", "MPJPE (mm)", 2, False),
        Column("v2v", "V2V (mm)", 2, False),
        Column("pa_mpjpe", "PA-MPJPE (mm)", 2, False),
        Column("pa_v2v", "PA-V2V (mm)", 2, False),
        Column("thigh_error", "thigh angle error (deg)", 1, False),
        Column("pelvis_height_error", "pelvis height error (m)", 3, False),
        Column("non_collision", "non-collision", 4, True),
        Column("contact", "contact", 4, True),
        Column("contact_tolerant", "contact 2 cm", 4, True),
        Column("penetration_max", "penetration max (m)", 3, False),
        Column("penetration_mean", "penetration mean (m)", 4, False),
        Column("floating_height", "floating (m)", 3, False),
        Column("seconds_per_frame", "s/frame", 3, False),
        Column("epochs_run", "epochs", 1),
        Column("count", "count", 0),
    )
}

BOX_COLUMNS = ("iou3d", "iou_bev", "iou_2d", "size_error", "yaw_error", "center_error")
"""Per object (matched by detection)."""
POSE_COLUMNS = ("mpjpe", "v2v", "pa_mpjpe", "pa_v2v")
"""Per person, camera frame, mm."""
POSTURE_COLUMNS = ("thigh_error", "pelvis_height_error")
"""Per person, against gravity (with the true camera pose): the mean absolute
error of the thighs' elevation above the horizontal (degrees) and of the
pelvis's height (metres)."""
PHYSICAL_COLUMNS = (
    "non_collision",
    "contact",
    "contact_tolerant",
    "penetration_max",
    "penetration_mean",
    "floating_height",
)
"""Per person, a body against a scene (docs/spec.md §9)."""
