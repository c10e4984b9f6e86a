"""Implausible copies of real scenes, for the standalone discriminator check.

A scene here is its P boxes (objects first, then the 7 contact segments of the
human). Each corruption has magnitudes the evaluation reports separately:

- ``penetration``: the human moved down by m metres, into its floor, seat or bed;
- ``floating``: the human moved up by m metres, off its support;
- ``overlap``: an object pushed into its nearest neighbour until their floor
  footprints overlap by m metres along the line between them;
- ``yaw``: an object turned by m degrees;
- ``scale``: an object scaled by the factor m about its bottom centre.
"""

from __future__ import annotations

import math

import numpy as np
import torch

from humanscene.geometry.boxes import Box3D
from humanscene.geometry.rotations import rotation_z

CORRUPTIONS: dict[str, tuple[float, ...]] = {
    "penetration": (0.05, 0.1, 0.2, 0.3),
    "floating": (0.05, 0.1, 0.2, 0.3),
    "overlap": (0.1, 0.2, 0.3),
    "yaw": (15.0, 30.0, 90.0),
    "scale": (0.75, 1.25, 1.5),
}
HUMAN_KINDS = ("penetration", "floating")


def _moved(boxes: Box3D, index: slice | int, offset: torch.Tensor) -> Box3D:
    center = boxes.center.clone()
    center[index] = center[index] + offset
    return Box3D(center, boxes.size, boxes.rotation)


def _support_extent(boxes: Box3D, index: int, direction: torch.Tensor) -> torch.Tensor:
    """Half the width of a box's floor footprint along a horizontal direction."""
    axes = boxes.rotation[index, :2, :2]  # columns: the box's x and y in the plane
    half = boxes.size[index, :2] / 2
    return (direction @ axes).abs() @ half


def corrupt(
    boxes: Box3D,
    num_objects: int,
    kind: str,
    magnitude: float,
    rng: np.random.Generator,
) -> Box3D | None:
    """A corrupted copy of a scene's boxes, or None where the kind does not apply
    (object corruptions need objects; overlap needs two).

    Args:
        boxes: batch shape (P,), objects first.
        num_objects: N, the number of object boxes.
    """
    if kind == "penetration":
        return _moved(
            boxes, slice(num_objects, None), boxes.center.new_tensor([0, 0, -magnitude])
        )
    if kind == "floating":
        return _moved(
            boxes, slice(num_objects, None), boxes.center.new_tensor([0, 0, magnitude])
        )
    if num_objects == 0 or (kind == "overlap" and num_objects < 2):
        return None
    i = int(rng.integers(num_objects))
    if kind == "overlap":
        centers = boxes.center[:num_objects, :2]
        gaps = (centers - centers[i]).norm(dim=-1)
        gaps[i] = math.inf
        j = int(gaps.argmin())
        direction = (centers[j] - centers[i]) / gaps[j].clamp_min(1e-6)
        reach = _support_extent(boxes, i, direction) + _support_extent(
            boxes, j, direction
        )
        step = gaps[j] - (reach - magnitude)
        return _moved(boxes, i, torch.cat([direction * step, direction.new_zeros(1)]))
    rotation, size, center = (
        boxes.rotation.clone(),
        boxes.size.clone(),
        boxes.center.clone(),
    )
    if kind == "yaw":
        sign = float(rng.choice([-1.0, 1.0]))
        turn = rotation_z(boxes.center.new_tensor(math.radians(sign * magnitude)))
        rotation[i] = turn @ rotation[i]
    elif kind == "scale":
        bottom = center[i, 2] - size[i, 2] / 2
        size[i] = size[i] * magnitude
        center[i, 2] = bottom + size[i, 2] / 2
    else:
        raise ValueError(f"unknown corruption {kind!r}; one of {list(CORRUPTIONS)}")
    return Box3D(center, size, rotation)


def random_corruption(
    boxes: Box3D, num_objects: int, rng: np.random.Generator
) -> tuple[Box3D, str, float]:
    """A corrupted copy by a random kind and magnitude that applies."""
    kinds = list(CORRUPTIONS)
    while True:
        kind = kinds[rng.integers(len(kinds))]
        magnitude = float(rng.choice(CORRUPTIONS[kind]))
        out = corrupt(boxes, num_objects, kind, magnitude, rng)
        if out is not None:
            return out, kind, magnitude


def random_rigid_motion(
    boxes: Box3D, rng: np.random.Generator, shift: float = 1.0
) -> Box3D:
    """The scene turned about the vertical by a random angle and slid on the
    floor by up to ``shift`` metres: the same scene, as plausible as before."""
    transform = torch.eye(4, dtype=boxes.center.dtype)
    transform[:3, :3] = rotation_z(
        boxes.center.new_tensor(rng.uniform(-math.pi, math.pi))
    )
    transform[:2, 3] = boxes.center.new_tensor(rng.uniform(-shift, shift, 2))
    return boxes.transform(transform)
