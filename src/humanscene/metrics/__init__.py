"""Metrics: pose errors (mm) and physical plausibility against a scene."""

from humanscene.metrics.physical import (
    CollisionScene,
    Penetration,
    contact,
    contact_tolerant,
    floating_height,
    non_collision,
    penetration_depth,
)
from humanscene.metrics.pose import mpjpe, pa_mpjpe, pa_v2v, v2v

__all__ = [
    "CollisionScene",
    "Penetration",
    "contact",
    "contact_tolerant",
    "floating_height",
    "mpjpe",
    "non_collision",
    "pa_mpjpe",
    "pa_v2v",
    "penetration_depth",
    "v2v",
]
