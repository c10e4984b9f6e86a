"""Physical plausibility of a body in a scene (docs/spec.md §9; PSI, POSA, MOVER).

The scene is a :class:`CollisionScene`: oriented boxes, closed triangle meshes
and a floor plane, all in the world frame (z up). Signed distances are positive
outside. As in PSI, a vertex is free where its distance is > 0 and touches or
collides where it is <= 0.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import torch
from torch import Tensor

from humanscene.constants import CONTACT_TOLERANCE_M
from humanscene.geometry.boxes import Box3D
from humanscene.geometry.sdf import (
    box_distance_below,
    box_signed_distance,
    mesh_distance_below,
    mesh_signed_distance,
)


@dataclass
class CollisionScene:
    """What a body can collide with and rest on.

    Attributes:
        boxes: solid boxes, batch shape (M,), or None.
        meshes: closed meshes as ``(vertices (V, 3), faces (F, 3))`` pairs.
        floor_z: height of the floor plane (solid below), or None for no floor.
    """

    boxes: Box3D | None = None
    meshes: Sequence[tuple[Tensor, Tensor]] = field(default_factory=list)
    floor_z: float | None = 0.0

    def signed_distance(self, points: Tensor) -> Tensor:
        """Signed distance to the union of everything: (N, 3) -> (N,) float64."""
        points = points.detach().double()
        distance = torch.full((len(points),), float("inf"), dtype=torch.float64)
        if self.floor_z is not None:
            distance = torch.minimum(distance, points[:, 2] - self.floor_z)
        if self.boxes is not None and self.boxes.batch_shape[0] > 0:
            to_boxes = box_signed_distance(points, self.boxes.to(torch.float64))
            distance = torch.minimum(distance, to_boxes.amin(dim=-1))
        for vertices, faces in self.meshes:
            distance = torch.minimum(
                distance, mesh_signed_distance(points, vertices, faces)
            )
        return distance

    def distance_below(self, points: Tensor) -> Tensor:
        """Distance straight down to the nearest surface: (N, 3) -> (N,) float64."""
        points = points.detach().double()
        distance = torch.full((len(points),), float("inf"), dtype=torch.float64)
        if self.floor_z is not None:
            distance = torch.minimum(
                distance, (points[:, 2] - self.floor_z).clamp_min(0)
            )
        if self.boxes is not None and self.boxes.batch_shape[0] > 0:
            below = box_distance_below(points, self.boxes.to(torch.float64))
            distance = torch.minimum(distance, below.amin(dim=-1))
        for vertices, faces in self.meshes:
            distance = torch.minimum(
                distance, mesh_distance_below(points, vertices, faces)
            )
        return distance


def _batched(vertices: Tensor) -> Tensor:
    if vertices.dim() == 2:
        vertices = vertices[None]
    if vertices.dim() != 3 or vertices.shape[-1] != 3:
        raise ValueError(
            f"vertices must be (B, V, 3) or (V, 3); got {tuple(vertices.shape)}"
        )
    return vertices


def _distances(vertices: Tensor, scene: CollisionScene) -> Tensor:
    """(B, V, 3) -> (B, V) signed distances."""
    return torch.stack([scene.signed_distance(v) for v in _batched(vertices)])


def non_collision(vertices: Tensor, scene: CollisionScene) -> Tensor:
    """PSI's non-collision per body, as POSA's ``eval_physical_metric``
    scores it: 1.0 when no vertex is inside the scene (distance < 0), else
    the fraction of vertices outside it (distance > 0).

    Args:
        vertices: (B, V, 3) or (V, 3) body vertices, world frame.

    Returns:
        (B,) float64.
    """
    distance = _distances(vertices, scene)
    share = (distance > 0).double().mean(dim=-1)
    return torch.where((distance < 0).any(dim=-1), share, torch.ones_like(share))


def contact(
    vertices: Tensor, scene: CollisionScene, tolerance: float | None = None
) -> Tensor:
    """1 where a body touches the scene, per body.

    Without ``tolerance``, PSI's and POSA's strict contact: some vertex inside
    (distance < 0), so a body resting exactly on a surface is not in contact.
    With it, some vertex within ``tolerance`` (distance <= tolerance;
    ``constants.CONTACT_TOLERANCE_M``, 2 cm, for the tolerant variant).

    Returns:
        (B,) float64 of 0 or 1.
    """
    distance = _distances(vertices, scene)
    touching = distance < 0 if tolerance is None else distance <= tolerance
    return touching.any(dim=-1).double()


def contact_tolerant(vertices: Tensor, scene: CollisionScene) -> Tensor:
    """:func:`contact` with the 2 cm tolerance of docs/spec.md §9."""
    return contact(vertices, scene, CONTACT_TOLERANCE_M)


@dataclass
class Penetration:
    """Penetration depths in metres, per body.

    Attributes:
        max: (B,) deepest vertex (0 when none penetrates).
        mean: (B,) mean depth over the penetrating vertices (0 when none).
    """

    max: Tensor
    mean: Tensor


def penetration_depth(vertices: Tensor, scene: CollisionScene) -> Penetration:
    """How deep the body sinks into the scene: (B, V, 3) or (V, 3) -> Penetration."""
    depth = (-_distances(vertices, scene)).clamp_min(0)
    inside = depth > 0
    count = inside.sum(dim=-1)
    mean = torch.where(count > 0, depth.sum(dim=-1) / count.clamp_min(1), 0.0)
    return Penetration(max=depth.amax(dim=-1), mean=mean)


def floating_height(vertices: Tensor, scene: CollisionScene) -> Tensor:
    """Height of the lowest body vertex above the support straight below it.

    The support is the first surface (floor, box or mesh) under that vertex;
    0 when the lowest vertex touches or penetrates the scene, ``inf`` when
    nothing is below it.

    Returns:
        (B,) float64 metres.
    """
    vertices = _batched(vertices)
    lowest = vertices[torch.arange(len(vertices)), vertices[..., 2].argmin(dim=-1)]
    inside = scene.signed_distance(lowest) <= 0
    below = scene.distance_below(lowest)
    return torch.where(inside, torch.zeros_like(below), below)


def objects_collision_scene(objects: Sequence, floor_z: float | None = 0.0):
    """A :class:`CollisionScene` of scene objects and the floor: synthetic
    furniture as the union of its part boxes (exact and fast), other objects
    as their mesh when they have one, else their box."""
    boxes, meshes = [], []
    for obj in objects:
        parts = obj.part_boxes()
        if parts is not None:
            boxes.append(parts)
        elif obj.mesh_vertices is not None:
            meshes.append((obj.mesh_vertices, obj.mesh_faces))
        else:
            boxes.append(obj.box.to(torch.float64)[None])
    solid = Box3D.cat(boxes) if boxes else None
    return CollisionScene(solid, meshes, floor_z)
